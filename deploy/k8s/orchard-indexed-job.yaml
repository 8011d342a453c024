# `orchard batch` as a Kubernetes Indexed Job: one shard per completion index
# (README "Running at scale"). Pod I runs
#   orchard batch /data/flights --out /data/out --shard I/N
# with I = JOB_COMPLETION_INDEX (set by Kubernetes for completionMode: Indexed)
# and N = ORCHARD_SHARDS, which must equal `completions`.
#
#   kubectl apply -f orchard-pvc.yaml            # once; copy the flights into /data/flights
#   kubectl apply -f orchard-indexed-job.yaml
#   kubectl wait --for=condition=Complete --timeout=24h job/orchard-batch
#   kubectl apply -f orchard-merge-job.yaml      # summary.json, report.csv; exit 3 names failed/missing flights
#
# Re-applying the Job after `kubectl delete job orchard-batch` resumes: complete
# flights in /data/out are skipped. Validated against the Kubernetes 1.33 and
# 1.37 schemas by scripts/test-k8s.sh; not run on a real cluster here.
apiVersion: batch/v1
kind: Job
metadata:
  name: orchard-batch
  labels:
    app.kubernetes.io/name: orchard
    app.kubernetes.io/component: batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # A crashed or evicted shard is retried on its own (its complete flights are skipped).
  backoffLimitPerIndex: 2
  podFailurePolicy:
    rules:
      # A node drained or lost is not the shard's fault: do not count it.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    metadata:
      labels:
        app.kubernetes.io/name: orchard
        app.kubernetes.io/component: batch
    spec:
      restartPolicy: Never
      containers:
        - name: orchard
          # Built from the repository's Containerfile; push it to your registry.
          image: registry.example.com/orchard:0.1.0
          env:
            - name: ORCHARD_SHARDS
              value: "4"
          command: ["/bin/sh", "-c"]
          # Exit 3 (some flight failed; its reason is in its status.json) is the
          # shard's normal end: the merge Job reports it. Other codes fail the pod.
          args:
            - >-
              orchard batch /data/flights --out /data/out
              --shard "${JOB_COMPLETION_INDEX}/${ORCHARD_SHARDS}";
              rc=$?; if [ "$rc" -eq 3 ]; then exit 0; fi; exit "$rc"
          resources:
            # BENCHMARKS.md, "Batch at scale": 2 cores busy, peak RSS under 1 GiB per 300 ft row.
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: orchard-data
