# The shared volume of an `orchard batch` on Kubernetes (README "Running at scale").
# Every shard pod mounts it at /data: inputs in /data/flights, outputs in /data/out.
# ReadWriteMany, because the shard pods may run on different nodes at once; pick
# a storage class that offers it (NFS, CephFS, EFS, Filestore, Azure Files...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: orchard-data
  labels:
    app.kubernetes.io/name: orchard
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client
  resources:
    requests:
      # Inputs (a 300 ft row's videos are a few MB) plus ~6 MB of outputs per
      # 300 ft row (BENCHMARKS.md, "Batch at scale").
      storage: 50Gi
