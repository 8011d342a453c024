#!/usr/bin/env bash
# Overhead of sharding (issue 15 target: 3 shards <= 1.2x one process, on the
# 2-core machine). Renders FLIGHTS flights of LENGTH_FT feet once (into
# target/bench-data/shards-*), then times, each with a fresh output folder:
#   single      orchard batch FLIGHTS --out A                      (includes the merge)
#   3 parallel  orchard batch --shard I/3 for I = 0,1,2 at once, then batch merge
#   3 in turn   the same shards one after another, then batch merge
# and prints the wall times and the ratios to the single process.
#
#   ORCHARD_BIN=target/release/orchard scripts/slurm/bench-shards.sh
#   FLIGHTS=6 LENGTH_FT=100 REPEATS=3 scripts/slurm/bench-shards.sh
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
orchard=$(realpath "${ORCHARD_BIN:-$repo/target/release/orchard}")
flights=${FLIGHTS:-6}
length_ft=${LENGTH_FT:-100}
repeats=${REPEATS:-3}
data=$repo/target/bench-data/shards-$flights-$length_ft
if [ ! -d "$data" ]; then
  mkdir -p "$data.part"
  scenarios=(hadar-hot spinner-cold hadar-cold spinner-hot clean mixed-long)
  for i in $(seq 1 "$flights"); do
    sc=${scenarios[$(( (i - 1) % ${#scenarios[@]} ))]}
    "$orchard" dataset render --scenario "$sc" --seed $((100 + i)) --length-ft "$length_ft" \
      --out "$data.part/$sc-$((100 + i))" >/dev/null
  done
  mv "$data.part" "$data"
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

now() { date +%s.%N; }
since() { awk -v a="$(now)" -v b="$1" 'BEGIN { printf "%.2f", a - b }'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", a / b }'; }
best() { # the smallest of the numbers on stdin
  sort -g | head -n 1
}

single=()
parallel=()
inturn=()
for r in $(seq 1 "$repeats"); do
  t0=$(now)
  "$orchard" batch "$data" --out "$out/single-$r" >/dev/null
  single+=("$(since "$t0")")

  t0=$(now)
  pids=()
  for i in 0 1 2; do
    "$orchard" batch "$data" --out "$out/par-$r" --shard "$i/3" >/dev/null 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p"; done
  "$orchard" batch merge "$out/par-$r" >/dev/null
  parallel+=("$(since "$t0")")

  t0=$(now)
  for i in 0 1 2; do
    "$orchard" batch "$data" --out "$out/seq-$r" --shard "$i/3" >/dev/null 2>&1
  done
  "$orchard" batch merge "$out/seq-$r" >/dev/null
  inturn+=("$(since "$t0")")

  cmp -s "$out/single-$r/report.csv" "$out/par-$r/report.csv" || { echo "report.csv differs (parallel)" >&2; exit 1; }
  cmp -s "$out/single-$r/report.csv" "$out/seq-$r/report.csv" || { echo "report.csv differs (in turn)" >&2; exit 1; }
done
s=$(printf '%s\n' "${single[@]}" | best)
p=$(printf '%s\n' "${parallel[@]}" | best)
q=$(printf '%s\n' "${inturn[@]}" | best)
echo "flights: $flights x $length_ft ft, $(nproc) cores, best of $repeats"
echo "single process : ${single[*]} s (best $s)"
echo "3 shards at once: ${parallel[*]} s (best $p, $(ratio "$p" "$s")x)"
echo "3 shards in turn: ${inturn[*]} s (best $q, $(ratio "$q" "$s")x)"
