#!/usr/bin/env bash
# One shard of `orchard batch` per Slurm array task (README "Running at scale").
#
#   ORCHARD_SHARDS=4 sbatch --array=0-3 orchard-array.sbatch --out /shared/run /shared/flights
#   sbatch --dependency=afterany:<array job id> orchard-merge.sbatch /shared/run
#
# scripts/slurm/submit.sh does both. Task I of the array runs
#   orchard batch ARGS... --shard I/N
# with I = SLURM_ARRAY_TASK_ID and N = ORCHARD_SHARDS (default: SLURM_ARRAY_TASK_COUNT).
# Array ids must be 0..N-1. To re-run one task, keep N: `ORCHARD_SHARDS=4 sbatch
# --array=2 ...` (its complete flights are skipped, unfinished ones redone).
#
# The inputs and --out must be on a file system every node sees (NFS, Lustre,
# BeeGFS...): each flight's folder is renamed into place inside --out, and the
# merge job reads them all.
#
# Requests (BENCHMARKS.md, "Batch at scale"): inspecting one 300 ft row keeps
# 2 cores busy for ~10 s and peaks under 1 GiB of memory; a shard does its
# flights one after another, so 2 CPUs and 2 GiB fit any shard. Raise --time
# with the number of rows per shard (~10 s per 300 ft row on 2 cores).
#SBATCH --job-name=orchard-batch
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=orchard-batch-%A_%a.out
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?run this with sbatch --array=0-(N-1)}"
shards=${ORCHARD_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}
index=$SLURM_ARRAY_TASK_ID
if [ "$index" -ge "$shards" ]; then
  echo "orchard-array: task $index is outside the $shards shards (array ids must be 0..$((shards - 1)))" >&2
  exit 1
fi
orchard=${ORCHARD_BIN:-orchard}
echo "orchard-array: job ${SLURM_ARRAY_JOB_ID:-?} task $index of $shards on $(hostname)" >&2
exec "$orchard" batch "$@" --shard "$index/$shards"
