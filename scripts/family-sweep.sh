#!/usr/bin/env bash
# Leave-one-family-out sweep of `orchard inspect` over the scene families
# (issue 12, pipeline/README.md "Transfer across scene families").
#
# For every family x scenario x seed: render a short flight with
# `orchard dataset render --family F`, inspect it, score it with
# `orchard eval --json`, then print the family x scenario table and the
# leave-one-family-out reliability table (datasets/examples/family_table.rs).
#
# The inspections run with ORCHARD_RAW_SCORES=1, so report.json holds the
# classifier's raw (uncalibrated) scores: family_table fits the score
# calibration (pipeline/src/classify/calibrate.rs) on the other families'
# folders and applies it to the left-out family's calls, and the `calibrate`
# example fits the shipped table on all of them. The `orchard` family is the
# in-sample reference (the classifier's rules were designed on it).
#
# Each seed's position in SEEDS picks the flight options, the same for every
# family and scenario (so the family is the only systematic difference):
#   1st: defaults (white-hot, linear AGC, 336x256, forward, clear run)
#   2nd: --palette black-hot --agc-kind plateau
#   3rd: --no-clear
#   4th: --reverse
#   5th: --resolution 640x512        (only in HEAVY_SCENARIOS; 4x the pixels)
#   6th: --rows 2 (row B flown back) (only in HEAVY_SCENARIOS; 2x the video)
# and again from the 1st for further seeds (a 7th seed is defaults again).
#
# Renders do not depend on the classifier: with RENDERS=DIR the flights are
# kept in DIR (keyed by family, scenario, seed, options, length and a hash of
# the renderer's sources) and reused by later sweeps, which then only
# inspect. RENDER_ONLY=1 renders and stops (to prepare a sweep ahead);
# NO_RENDER=1 inspects only what is already rendered.
#
# Usage: scripts/family-sweep.sh            (defaults below; resumable: finished
#                                            seeds with an eval.json are kept)
#   OUT=DIR RENDERS=DIR SEEDS="801 802" FAMILIES="trellis" SCENARIOS="clean" \
#   LENGTH_FT=36 HEAVY_SCENARIOS="hadar-hot" ORCHARD=target/debug/orchard \
#   TABLE=1 scripts/family-sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."

ORCHARD=${ORCHARD:-target/debug/orchard}
OUT=${OUT:-/tmp/family-sweep}
RENDERS=${RENDERS:-${OUT%/}.renders}
SEEDS=${SEEDS:-"801 802 803 804 805 806"}
FAMILIES=${FAMILIES:-"orchard trellis drift"}
SCENARIOS=${SCENARIOS:-"clean hadar-hot hadar-cold spinner-cold"}
HEAVY_SCENARIOS=${HEAVY_SCENARIOS:-"hadar-hot spinner-cold"}
LENGTH_FT=${LENGTH_FT:-36}
RENDER_ONLY=${RENDER_ONLY:-0}
# 1: inspect only the flights already rendered (skip the others).
NO_RENDER=${NO_RENDER:-0}
# The position of the first seed of SEEDS (to run one seed of a longer list: SEEDS=803 FIRST_POSITION=2).
FIRST_POSITION=${FIRST_POSITION:-0}
TABLE=${TABLE:-1}

[ -x "$ORCHARD" ] || { echo "no $ORCHARD: run cargo build --workspace first" >&2; exit 1; }

# What the renders depend on: the renderer's sources (not the scorer, eval.rs).
# RENDER_HASH=... reuses renders of another source state (check that they match).
render_hash=${RENDER_HASH:-$(git ls-files datasets/src | grep -v '^datasets/src/eval.rs$' \
    | sort | xargs cat | sha256sum | cut -c1-16)}

# options POSITION SCENARIO: the render options, or "skip".
options() {
    case $(($1 % 6)) in
        0) echo "" ;;
        1) echo "--palette black-hot --agc-kind plateau" ;;
        2) echo "--no-clear" ;;
        3) echo "--reverse" ;;
        4|5)
            case " $HEAVY_SCENARIOS " in
                *" $2 "*) if [ $(($1 % 6)) = 4 ]; then echo "--resolution 640x512"; else echo "--rows 2"; fi ;;
                *) echo "skip" ;;
            esac ;;
    esac
}

for family in $FAMILIES; do
    for scenario in $SCENARIOS; do
        i=$FIRST_POSITION
        for seed in $SEEDS; do
            opts=$(options $i "$scenario")
            i=$((i + 1))
            [ "$opts" = skip ] && continue
            key="$family $scenario $seed $LENGTH_FT [$opts] $render_hash"
            flight="$RENDERS/$family/$scenario/seed-$seed"
            if [ "$(cat "$flight/render.key" 2>/dev/null)" != "$key" ]; then
                [ "$NO_RENDER" = 1 ] && continue
                rm -rf "$flight"
                mkdir -p "$flight"
                echo "== render $family $scenario seed $seed $opts" >&2
                # shellcheck disable=SC2086
                "$ORCHARD" dataset render --family "$family" --scenario "$scenario" \
                    --seed "$seed" --length-ft "$LENGTH_FT" --out "$flight/flight" $opts \
                    > "$flight/render.txt"
                echo "$key" > "$flight/render.key"
            fi
            [ "$RENDER_ONLY" = 1 ] && continue
            dir="$OUT/$family/$scenario/seed-$seed"
            if [ -s "$dir/eval.json" ] && [ "$(cat "$dir/render.key" 2>/dev/null)" = "$key" ]; then
                continue
            fi
            rm -rf "$dir"
            mkdir -p "$dir"
            echo "$opts" > "$dir/options.txt"
            cp "$flight/render.key" "$dir/render.key"
            ln -s "$(realpath "$flight/flight")" "$dir/flight"
            echo "== inspect $family $scenario seed $seed $opts" >&2
            # Exit 3 (a row failed) still writes a report to score.
            rc=0
            start=$(date +%s.%N)
            ORCHARD_RAW_SCORES=1 "$ORCHARD" inspect "$dir/flight/flight.toml" --out "$dir/out" \
                > "$dir/inspect.txt" 2> "$dir/inspect.err" || rc=$?
            echo "$start $(date +%s.%N)" | awk '{printf "%.1f\n", $2 - $1}' > "$dir/inspect.seconds"
            echo "$rc" > "$dir/inspect.rc"
            if [ -s "$dir/out/report.json" ]; then
                "$ORCHARD" eval --truth "$dir/flight/truth.json" --report "$dir/out/report.json" \
                    --json > "$dir/eval.json"
            else
                echo "   inspect failed (exit $rc): $(tail -n 1 "$dir/inspect.err")" >&2
            fi
            # The videos stay in RENDERS; the mosaics are not needed for the tables.
            find "$dir/out" -name '*.png' -delete 2>/dev/null || true
        done
    done
done

if [ "$TABLE" = 1 ] && [ "$RENDER_ONLY" != 1 ]; then
    cargo run --quiet -p orchard-datasets --example family_table -- "$OUT"
fi
