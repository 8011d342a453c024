#!/usr/bin/env bash
# Submits an `orchard batch` to the current Slurm cluster: an array job with one
# shard per task and a merge job that depends on it (afterany).
#
#   scripts/slurm/submit.sh [--shards N] [--wait] [--sbatch OPT]... INPUTS... --out DIR
#
#   --shards N     array tasks (default 4)
#   --wait         return when the merge job has ended, with its exit code
#                  (0 all flights ok, 2 some failed or missing, 1 error)
#   --sbatch OPT   an extra sbatch option for both jobs (repeatable), e.g.
#                  --sbatch --partition=gpu --sbatch --cpus-per-task=4
#
# Prints "array job ID" and "merge job ID". Works from any folder: INPUTS and
# DIR may be relative (to the current folder) or absolute; they must be on a
# file system the compute nodes see. The orchard binary is $ORCHARD_BIN, else
# `orchard` on PATH, else this repository's target/release or target/debug build.
# Logs go to DIR/.slurm/. Re-submitting the same command resumes: complete
# flights are skipped.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)

usage() {
  sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 1
}

shards=4
wait_merge=0
out=""
inputs=()
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) [ $# -ge 2 ] || usage; shards=$2; shift 2 ;;
    --shards=*) shards=${1#--shards=}; shift ;;
    --wait) wait_merge=1; shift ;;
    --out) [ $# -ge 2 ] || usage; out=$2; shift 2 ;;
    --out=*) out=${1#--out=}; shift ;;
    --sbatch) [ $# -ge 2 ] || usage; extra+=("$2"); shift 2 ;;
    -h|--help) usage ;;
    --) shift; inputs+=("$@"); break ;;
    -*) echo "submit.sh: unknown option $1" >&2; usage ;;
    *) inputs+=("$1"); shift ;;
  esac
done
[ -n "$out" ] && [ "${#inputs[@]}" -gt 0 ] || usage
case "$shards" in ''|*[!0-9]*) echo "submit.sh: --shards needs a whole number" >&2; exit 1 ;; esac
[ "$shards" -ge 1 ] || { echo "submit.sh: --shards must be at least 1" >&2; exit 1; }

abs_inputs=()
for i in "${inputs[@]}"; do
  [ -e "$i" ] || { echo "submit.sh: $i: no such file or folder" >&2; exit 1; }
  abs_inputs+=("$(realpath -- "$i")")
done
out=$(realpath -m -- "$out")

if [ -n "${ORCHARD_BIN:-}" ]; then
  orchard=$ORCHARD_BIN
  case "$orchard" in */*) orchard=$(realpath -- "$orchard") ;; esac
elif command -v orchard >/dev/null 2>&1; then
  orchard=$(command -v orchard)
elif [ -x "$repo/target/release/orchard" ]; then
  orchard=$repo/target/release/orchard
elif [ -x "$repo/target/debug/orchard" ]; then
  orchard=$repo/target/debug/orchard
else
  echo "submit.sh: no orchard binary (set ORCHARD_BIN, put orchard on PATH, or cargo build --release)" >&2
  exit 1
fi

# Fail here, not in every task, when the inputs name no flight.
"$orchard" batch --list "${abs_inputs[@]}" --out "$out" >/dev/null

mkdir -p "$out/.slurm"
export ORCHARD_BIN=$orchard ORCHARD_SHARDS=$shards

array=$(sbatch --parsable --array="0-$((shards - 1))" --chdir="$out" \
  --output="$out/.slurm/array-%A_%a.out" "${extra[@]}" \
  "$here/orchard-array.sbatch" --out "$out" "${abs_inputs[@]}")
array=${array%%;*}
echo "array job $array"

merge_args=(--parsable --dependency="afterany:$array" --chdir="$out"
  --output="$out/.slurm/merge-%j.out" "${extra[@]}" "$here/orchard-merge.sbatch" "$out")
if [ "$wait_merge" = 0 ]; then
  merge=$(sbatch "${merge_args[@]}")
  echo "merge job ${merge%%;*}"
  exit 0
fi

# sbatch --wait prints the id at once and exits with the job's exit code.
idfile=$(mktemp)
trap 'rm -f "$idfile"' EXIT
sbatch --wait "${merge_args[@]}" >"$idfile" &
waiter=$!
for _ in $(seq 1 600); do
  [ -s "$idfile" ] && break
  kill -0 "$waiter" 2>/dev/null || break
  sleep 0.1
done
merge=$(head -n 1 "$idfile")
echo "merge job ${merge%%;*}"
rc=0
wait "$waiter" || rc=$?
echo "merge job ${merge%%;*} ended with exit code $rc (log: $out/.slurm/merge-${merge%%;*}.out)"
exit "$rc"
