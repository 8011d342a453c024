#!/usr/bin/env bash
# Leave-one-family-out sweep of `orchard inspect` over the scene families
# (issue 12, pipeline/README.md "Transfer across scene families").
#
# For every family x scenario x seed: render a short flight with
# `orchard dataset render --family F`, inspect it, score it with
# `orchard eval --json`, then print the family x scenario table and the
# reliability table (datasets/examples/family_table.rs).
#
# Nothing is fitted here: the classifier's constants were set on the
# `orchard` family, so `trellis` and `drift` are left-out families (the
# `orchard` rows are in-sample). A future fitted rule must be fitted on the
# other families' folders and scored on the left-out one's.
#
# Each seed's position in SEEDS picks the flight options, the same for every
# family and scenario (so the family is the only systematic difference):
#   1st: defaults (white-hot, linear AGC, 336x256, forward, clear run)
#   2nd: --palette black-hot --agc-kind plateau
#   3rd: --resolution 640x512 --no-clear
#   4th: --reverse --agc strong
#   5th: --rows 2 --agc-kind plateau --palette black-hot (row B flown in reverse)
# and again from the 1st for further seeds.
#
# Usage: scripts/family-sweep.sh            (defaults below; resumable: finished
#                                            seeds with an eval.json are kept)
#   OUT=DIR SEEDS="601 602" FAMILIES="trellis" SCENARIOS="clean" LENGTH_FT=42 WITH_640=0 \
#   ORCHARD=target/debug/orchard scripts/family-sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."

ORCHARD=${ORCHARD:-target/release/orchard}
OUT=${OUT:-/tmp/family-sweep}
SEEDS=${SEEDS:-"601 602 603 604 605"}
FAMILIES=${FAMILIES:-"orchard trellis drift"}
SCENARIOS=${SCENARIOS:-"hadar-hot hadar-cold spinner-cold clean"}
LENGTH_FT=${LENGTH_FT:-42}
# 0: the 3rd seed's 640x512 flight is rendered at 336x256 (4x faster).
WITH_640=${WITH_640:-1}

[ -x "$ORCHARD" ] || { echo "no $ORCHARD: run cargo build --release --workspace first" >&2; exit 1; }

options() {
    case $(($1 % 5)) in
        0) echo "" ;;
        1) echo "--palette black-hot --agc-kind plateau" ;;
        2) if [ "$WITH_640" = 1 ]; then echo "--resolution 640x512 --no-clear"; else echo "--no-clear"; fi ;;
        3) echo "--reverse --agc strong" ;;
        4) echo "--rows 2 --agc-kind plateau --palette black-hot" ;;
    esac
}

for family in $FAMILIES; do
    for scenario in $SCENARIOS; do
        i=0
        for seed in $SEEDS; do
            dir="$OUT/$family/$scenario/seed-$seed"
            opts=$(options $i)
            i=$((i + 1))
            if [ -s "$dir/eval.json" ]; then
                continue
            fi
            rm -rf "$dir"
            mkdir -p "$dir"
            echo "$opts" > "$dir/options.txt"
            echo "== $family $scenario seed $seed $opts" >&2
            # shellcheck disable=SC2086
            "$ORCHARD" dataset render --family "$family" --scenario "$scenario" --seed "$seed" \
                --length-ft "$LENGTH_FT" --out "$dir/flight" $opts > "$dir/render.txt"
            # Exit 2 (a row failed) still writes a report to score.
            rc=0
            "$ORCHARD" inspect "$dir/flight/flight.toml" --out "$dir/out" \
                > "$dir/inspect.txt" 2> "$dir/inspect.err" || rc=$?
            echo "$rc" > "$dir/inspect.rc"
            if [ -s "$dir/out/report.json" ]; then
                "$ORCHARD" eval --truth "$dir/flight/truth.json" --report "$dir/out/report.json" \
                    --json > "$dir/eval.json"
            else
                echo "   inspect failed (exit $rc): $(tail -n 1 "$dir/inspect.err")" >&2
            fi
        done
    done
done

cargo run --quiet -p orchard-datasets --example family_table -- "$OUT"
