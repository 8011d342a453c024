#!/usr/bin/env bash
# The merge job of an `orchard batch` array (README "Running at scale"):
#
#   sbatch --dependency=afterany:<array job id> orchard-merge.sbatch /shared/run
#
# `afterany` runs it when every array task has ended, however it ended, so a
# failed or cancelled shard is reported (exit 3, naming the missing flights in
# this job's log and in summary.json) instead of leaving the merge pending.
#SBATCH --job-name=orchard-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=512M
#SBATCH --time=00:30:00
#SBATCH --output=orchard-merge-%j.out
set -euo pipefail

: "${1:?usage: orchard-merge.sbatch OUT_DIR}"
orchard=${ORCHARD_BIN:-orchard}
exec "$orchard" batch merge "$1"
