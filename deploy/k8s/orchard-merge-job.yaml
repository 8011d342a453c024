# The merge of an `orchard batch` Indexed Job (README "Running at scale"):
# apply it once job/orchard-batch is Complete. It writes /data/out/summary.json
# and /data/out/report.csv; the pod exits 3 (and the Job fails, without retry)
# when a flight failed or is missing, naming it in the pod's log.
apiVersion: batch/v1
kind: Job
metadata:
  name: orchard-merge
  labels:
    app.kubernetes.io/name: orchard
    app.kubernetes.io/component: merge
spec:
  completions: 1
  backoffLimit: 2
  podFailurePolicy:
    rules:
      # Exit 2 is an answer (failed or missing flights), not a crash: do not retry.
      - action: FailJob
        onExitCodes:
          containerName: merge
          operator: In
          values: [2]
  template:
    metadata:
      labels:
        app.kubernetes.io/name: orchard
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/orchard:0.1.0
          command: ["orchard", "batch", "merge", "/data/out"]
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
            limits:
              memory: 512Mi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: orchard-data
