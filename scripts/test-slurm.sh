#!/usr/bin/env bash
# End-to-end test of `orchard batch` on a REAL single-node Slurm (issue 15).
#
# Starts munged, slurmctld and slurmd of its own (a generated slurm.conf for
# localhost with 2 CPUs; key, state, spool, logs and sockets in a temporary
# folder; free ports), renders 6 short flights, and checks that:
#   1. scripts/slurm/submit.sh --shards 3 --wait (array + dependent merge job)
#      gives a merged report.csv byte-identical to a single-process
#      `orchard batch` of the same flights;
#   2. cancelling one array task half-way (scancel) makes the merge exit 3
#      naming the missing flights; resubmitting the same command skips the
#      complete flights, redoes the rest, and gives the same report.csv again
#      (nothing lost, nothing duplicated).
# The daemons are stopped by the pids in their pid files when the test ends,
# never by name. Needs root (the daemons run as root) and the Debian packages
# slurm-wlm and munge (scripts/install-deps.sh installs them).
#
#   scripts/test-slurm.sh            # uses target/debug/orchard ($CARGO_TARGET_DIR/debug/orchard; built if absent)
#   ORCHARD_BIN=/path/orchard scripts/test-slurm.sh
#   KEEP=1 scripts/test-slurm.sh     # keep the temporary folder for a look
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
t_start=$(date +%s)
say() { echo "test-slurm: $*" >&2; }

for tool in munged munge unmunge slurmctld slurmd sbatch squeue sinfo scancel python3; do
  command -v "$tool" >/dev/null 2>&1 || { say "$tool not found (run scripts/install-deps.sh)"; exit 1; }
done
if [ "$(id -u)" -ne 0 ]; then
  say "needs root: the test runs its own slurmctld/slurmd as root (ORCHARD_SKIP_SLURM=1 scripts/test.sh skips it)"
  exit 1
fi

# Cargo's own target dir, as `cargo build` below puts it (CARGO_TARGET_DIR honoured).
orchard=${ORCHARD_BIN:-${CARGO_TARGET_DIR:-$repo/target}/debug/orchard}
if [ ! -x "$orchard" ]; then
  say "building $orchard"
  (cd "$repo" && cargo build --workspace --locked)
fi
orchard=$(realpath "$orchard")
export ORCHARD_BIN=$orchard

work=$(mktemp -d /tmp/orchard-slurm.XXXXXX)
chmod 700 "$work"
mkdir -p "$work"/{munge,etc,state,spool,log,flights}

pidfiles=("$work/slurmd.pid" "$work/slurmctld.pid" "$work/munge/munged.pid")
stop_daemons() {
  set +e
  if [ -n "${SLURM_CONF:-}" ] && [ -s "$work/slurmctld.pid" ]; then
    # Our private cluster: cancel whatever is left, so no slurmstepd outlives it.
    jobs_left=$(squeue -h -o %A 2>/dev/null | sort -u)
    if [ -n "$jobs_left" ]; then
      # shellcheck disable=SC2086
      scancel $jobs_left 2>/dev/null
      for _ in $(seq 1 50); do
        [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
        sleep 0.2
      done
    fi
  fi
  for pf in "${pidfiles[@]}"; do
    [ -s "$pf" ] || continue
    pid=$(cat "$pf")
    kill -TERM "$pid" 2>/dev/null || continue
    for _ in $(seq 1 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.2
    done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null
  done
}
on_exit() {
  rc=$?
  stop_daemons
  if [ "$rc" -ne 0 ]; then
    say "FAILED (exit $rc); logs:"
    for f in "$work"/log/*.log; do
      [ -f "$f" ] && { echo "--- $f (last 30 lines)" >&2; tail -n 30 "$f" >&2; }
    done
    for f in "$work"/run*/.slurm/*.out; do
      [ -f "$f" ] && { echo "--- $f" >&2; tail -n 20 "$f" >&2; }
    done
  fi
  if [ "${KEEP:-0}" = 1 ] || [ "$rc" -ne 0 ]; then
    say "kept $work"
  else
    rm -rf "$work"
  fi
  exit "$rc"
}
trap on_exit EXIT

fail() { say "FAIL: $*"; exit 1; }

# ---- munge: own key, socket, pid, log ----
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge/munge.key"
sock=$work/munge/munge.socket
munged --force --socket="$sock" --key-file="$work/munge/munge.key" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/log/munged.log" \
  --seed-file="$work/munge/munged.seed" 2>>"$work/log/munged.log"
for _ in $(seq 1 50); do [ -S "$sock" ] && break; sleep 0.1; done
munge -n -S "$sock" | unmunge -S "$sock" >/dev/null || fail "munge does not work"

# ---- slurm.conf: localhost, 2 CPUs, free ports ----
read -r ctld_port slurmd_port < <(python3 -c '
import socket
ss = [socket.socket() for _ in range(2)]
for s in ss: s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in ss])')
mem_mib=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
cat >"$work/etc/slurm.conf" <<CONF
ClusterName=orchardtest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
PlugStackConfig=$work/etc/plugstack.conf
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=$mem_mib State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
: >"$work/etc/plugstack.conf"
export SLURM_CONF=$work/etc/slurm.conf

slurmctld
slurmd -N localhost
for _ in $(seq 1 150); do
  state=$(sinfo -h -o %t 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
[ "$state" = idle ] || fail "the node is not idle (sinfo: '$state')"
say "slurm up (ports $ctld_port/$slurmd_port) in $(( $(date +%s) - t_start )) s"

# ---- 6 short flights ----
length_ft=${LENGTH_FT:-20}
i=0
for spec in hadar-hot:11 hadar-cold:12 spinner-cold:13 spinner-hot:14 clean:15 hadar-hot:16; do
  i=$((i + 1))
  scenario=${spec%%:*}
  seed=${spec##*:}
  "$orchard" dataset render --scenario "$scenario" --seed "$seed" --length-ft "$length_ft" \
    --out "$work/flights/$scenario-$seed" >/dev/null
done
say "rendered $i flights of $length_ft ft in $(( $(date +%s) - t_start )) s"

# ---- reference: one process ----
"$orchard" batch "$work/flights" --out "$work/ref" >"$work/ref.txt" || fail "single-process batch: exit $?"
[ "$(tail -n +2 "$work/ref/report.csv" | wc -l)" -gt 0 ] || fail "the reference report.csv is empty"

same_report() { # DIR: report.csv byte-identical to the reference, sorted and as written
  cmp -s <(sort "$work/ref/report.csv") <(sort "$1/report.csv") \
    || { diff <(sort "$work/ref/report.csv") <(sort "$1/report.csv") | head -20 >&2; fail "$1/report.csv differs from the single-process report"; }
  cmp -s "$work/ref/report.csv" "$1/report.csv" || fail "$1/report.csv is not in the same order"
  for f in "$work"/ref/*/report.csv; do
    name=$(basename "$(dirname "$f")")
    cmp -s "$f" "$1/$name/report.csv" || fail "$1/$name/report.csv differs"
  done
}
jq_count() { # FILE KEY: an integer of summary.json
  python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"
}

# Each task asks for 1 CPU, so two shards run at once on the 2-CPU node.
submit=("$repo/scripts/slurm/submit.sh" --shards 3 --sbatch --cpus-per-task=1 --sbatch --mem=1G)

# ---- 1. array + merge, compared with the single process ----
# From another folder, with a relative INPUTS and --out.
(cd "$work" && "${submit[@]}" --wait flights --out run1 >"$work/submit1.txt") \
  || fail "submit --wait: exit $? (want 0)"
grep -q '^array job [0-9]' "$work/submit1.txt" || fail "no array job id printed"
grep -q '^merge job [0-9]' "$work/submit1.txt" || fail "no merge job id printed"
same_report "$work/run1"
[ "$(jq_count "$work/run1/summary.json" flights_ok)" = 6 ] || fail "run1: not 6 flights ok"
say "1. array of 3 shards + merge == single process ($(( $(date +%s) - t_start )) s)"

# ---- 2. cancel one task half-way, then resubmit ----
# The shard with the most flights; cancel it once its first flight is done.
best=0
best_n=0
for s in 0 1 2; do
  n=$("$orchard" batch --list --shard "$s/3" "$work/flights" --out "$work/run2" | wc -l)
  if [ "$n" -gt "$best_n" ]; then best=$s; best_n=$n; fi
done
mapfile -t victims < <("$orchard" batch --list --shard "$best/3" "$work/flights" --out "$work/run2" | cut -f1)
say "2. will cancel task $best (${victims[*]}) after ${victims[0]}"
"${submit[@]}" --wait "$work/flights" --out "$work/run2" >"$work/submit2.txt" &
waiter=$!
array=""
for _ in $(seq 1 300); do
  array=$(sed -n 's/^array job \([0-9]*\).*/\1/p' "$work/submit2.txt")
  [ -n "$array" ] && break
  sleep 0.1
done
[ -n "$array" ] || fail "no array job id"
for _ in $(seq 1 1200); do
  [ -s "$work/run2/${victims[0]}/status.json" ] && break
  sleep 0.1
done
[ -s "$work/run2/${victims[0]}/status.json" ] || fail "task $best never finished ${victims[0]}"
scancel "${array}_${best}"
last=${victims[$((best_n - 1))]}
cancelled_early=1
[ -e "$work/run2/$last/status.json" ] && cancelled_early=0
rc=0
wait "$waiter" || rc=$?
[ "$cancelled_early" = 1 ] || fail "task $best had finished before the cancel (flights too short?)"
[ "$rc" = 3 ] || fail "merge after the cancel: exit $rc (want 3)"
missing=$(jq_count "$work/run2/summary.json" flights_missing)
[ "$missing" -ge 1 ] || fail "merge after the cancel: nothing missing"
grep -q "MISSING  $last" "$work"/run2/.slurm/merge-*.out || fail "the merge log does not name $last"
first_status=$(cat "$work/run2/${victims[0]}/status.json")
say "   cancelled: merge exit 3, $missing missing ($(( $(date +%s) - t_start )) s)"

"${submit[@]}" --wait "$work/flights" --out "$work/run2" >"$work/submit3.txt" \
  || fail "resubmit --wait: exit $? (want 0)"
same_report "$work/run2"
[ "$(jq_count "$work/run2/summary.json" flights_ok)" = 6 ] || fail "run2: not 6 flights ok"
[ "$(cat "$work/run2/${victims[0]}/status.json")" = "$first_status" ] \
  || fail "${victims[0]} was redone although it was complete"
grep -hq "skip  ${victims[0]}" "$work"/run2/.slurm/array-*.out || fail "the resubmitted task did not skip ${victims[0]}"
leftovers=$(find "$work/run2" -mindepth 1 -maxdepth 1 \( -name '.*.tmp-*' -o -name '.*.old-*' \) | wc -l)
[ "$leftovers" = 0 ] || fail "$leftovers unfinished folder(s) left in run2"
[ "$(find "$work/run2" -mindepth 1 -maxdepth 1 -type d ! -name '.*' | wc -l)" = 6 ] || fail "run2 does not hold exactly 6 flight folders"
say "   resubmitted: complete, identical, ${victims[0]} skipped ($(( $(date +%s) - t_start )) s)"
say "2 passed, 0 failed"
