#!/usr/bin/env bash
# The paper's experiment on a real Slurm cluster (SPEC 13): starts munged, slurmctld and
# slurmd on localhost (installing Debian's slurmctld slurmd slurm-client munge if missing),
# submits `eventmimo slurm experiments/paper.toml --shards 4 --submit` — stage 1 and stage 2
# as array jobs, the second afterok on the first, then the merge — waits for the merge, and
# compares its snr_sweep.csv, lmax_sweep.csv and trajectory.csv with `eventmimo reproduce`'s
# byte for byte. Then a failed task: a shard that refuses a foreign unit fails, its stage 2
# and merge are cancelled rather than left pending, and `resubmit.sh` reruns that task alone
# to the same bytes. Stops every daemon it started, by PID, however it ends.
#
#   scripts/test-slurm.sh             the test (about 20 s once Slurm is installed)
#   scripts/test-slurm.sh --scaling   also the wall time of 1, 2 and 4 shards of a larger run
#
# It needs root (the daemons run as root here, as in CI) and fails loudly when Slurm cannot
# start: it never skips. The configuration follows ../shared/recipes/local-slurm.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
start=$(date +%s)
log() { printf '[slurm %4ss] %s\n' "$(( $(date +%s) - start ))" "$*" >&2; }
die() { log "FAILED: $*"; dump_logs; exit 1; }

WORK=
dump_logs() {
    [ -n "$WORK" ] || return 0
    local f
    for f in "$WORK"/munge/munged.log "$WORK"/log/slurmctld.log "$WORK"/log/slurmd.log "$WORK"/out/*/slurm/logs/*.out; do
        [ -f "$f" ] && { echo "----- tail $f" >&2; tail -n 20 "$f" >&2; }
    done
    return 0
}

[ "$(id -u)" = 0 ] || die "must run as root: the local cluster's daemons run as root"

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
    ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    log "installing slurmctld slurmd slurm-client munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null 2>&1 ||
        { apt-get update >/dev/null && apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null; } ||
        die "apt-get could not install Slurm"
    for c in slurmctld slurmd sbatch munged; do
        command -v "$c" >/dev/null || die "installing Slurm gave no '$c'"
    done
fi

cargo build --release -q
EVENTMIMO=$ROOT/target/release/eventmimo

# Polls every 0.2 s: wait_for TIMEOUT_S DESCRIPTION COMMAND...
wait_for() {
    local timeout=$1 what=$2; shift 2
    local deadline=$(( $(date +%s) + timeout ))
    until "$@" >/dev/null 2>&1; do
        [ "$(date +%s)" -lt "$deadline" ] || die "timed out after ${timeout}s waiting for $what"
        sleep 0.2
    done
}
alive() { [ -n "$1" ] && kill -0 "$1" 2>/dev/null; }
pidfile_alive() { [ -s "$1" ] && alive "$(cat "$1")"; }

# ------------------------------------------------------------------ stop, on any exit
PIDS=()   # "name pid", in start order
stop_daemons() {
    local i name pid
    for (( i=${#PIDS[@]}-1; i>=0; i-- )); do
        read -r name pid <<<"${PIDS[$i]}"
        alive "$pid" || continue
        # Only the process we started: a recycled PID is left alone.
        [ "$(cat /proc/"$pid"/comm 2>/dev/null)" = "$name" ] || continue
        kill -TERM "$pid"
        for _ in $(seq 150); do alive "$pid" || break; sleep 0.2; done
        alive "$pid" && { log "$name ($pid) ignored SIGTERM; SIGKILL"; kill -KILL "$pid" 2>/dev/null || true; }
    done
    PIDS=()
}
on_exit() {
    local rc=$?
    stop_daemons
    if [ $rc = 0 ]; then rm -rf -- "$WORK"; else log "logs kept in $WORK"; fi
    exit $rc
}
WORK=$(mktemp -d /tmp/eventmimo-slurm.XXXXXX)
trap on_exit EXIT
chmod 0755 "$WORK"   # munged wants every directory on its socket path world-executable
mkdir -p "$WORK"/{munge,munge-run,run,log,ctld-state,slurmd-spool,out}
chmod 0700 "$WORK/munge"
chmod 0755 "$WORK/munge-run"

# ------------------------------------------------------------------ start
log "starting munged, slurmctld and slurmd on localhost"
SOCKET=$WORK/munge-run/munge.socket.2
mungekey --create --keyfile="$WORK/munge/munge.key"
munged --socket="$SOCKET" --key-file="$WORK/munge/munge.key" --log-file="$WORK/munge/munged.log" \
    --pid-file="$WORK/munge-run/munged.pid" --seed-file="$WORK/munge/munged.seed" --origin=127.0.0.1 ||
    die "munged did not start"
wait_for 10 "munged's pid file" pidfile_alive "$WORK/munge-run/munged.pid"
PIDS+=("munged $(cat "$WORK/munge-run/munged.pid")")
munge -S "$SOCKET" -n | unmunge -S "$SOCKET" >/dev/null || die "munge round trip failed"

NODE=$(hostname -s)
hardware=$(slurmd -C | head -n 1)
cpus_etc=$(tr ' ' '\n' <<<"$hardware" | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore)=' | tr '\n' ' ')
memory=$(tr ' ' '\n' <<<"$hardware" | sed -n 's/^RealMemory=//p')
# A configured RealMemory above what slurmd detects drains the node.
export SLURM_CONF=$WORK/slurm.conf
cat >"$SLURM_CONF" <<EOF
ClusterName=eventmimo
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=${SLURM_CTLD_PORT:-6817}
SlurmdPort=${SLURM_SLURMD_PORT:-6818}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$WORK/ctld-state
SlurmdSpoolDir=$WORK/slurmd-spool
SlurmctldPidFile=$WORK/run/slurmctld.pid
SlurmdPidFile=$WORK/run/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
ReturnToService=2
MailProg=/bin/true
NodeName=$NODE NodeAddr=127.0.0.1 NodeHostname=$NODE $cpus_etc RealMemory=$(( memory * 95 / 100 )) State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF" || die "slurmctld did not start"
wait_for 20 "slurmctld's pid file" pidfile_alive "$WORK/run/slurmctld.pid"
PIDS+=("slurmctld $(cat "$WORK/run/slurmctld.pid")")
wait_for 30 "slurmctld to answer" sh -c 'scontrol ping | grep -q "is UP"'
slurmd -f "$SLURM_CONF" -N "$NODE" || die "slurmd did not start"
wait_for 20 "slurmd's pid file" pidfile_alive "$WORK/run/slurmd.pid"
PIDS+=("slurmd $(cat "$WORK/run/slurmd.pid")")
deadline=$(( $(date +%s) + 60 ))
while :; do
    state=$(sinfo -h -n "$NODE" -o '%T' 2>/dev/null || true)
    case "$state" in
        idle) break ;;
        *drain*|*down*|*inval*|*fail*) scontrol show node "$NODE" >&2 || true; die "node $NODE is $state" ;;
    esac
    [ "$(date +%s)" -lt "$deadline" ] || die "node $NODE never became idle (state '$state')"
    sleep 0.2
done
log "cluster up: $(sinfo -h -o '%P %a %T %C')"

# ------------------------------------------------------------------ run
# run_sharded SHARDS OUT [eventmimo slurm options…]: submits, waits for the merge job, checks
# that every job of the chain completed; prints the wall time from submission to merge.
run_sharded() {
    local shards=$1 out=$2; shift 2
    local t0 t1 submitted merge_job job state
    t0=$(date +%s.%N)
    submitted=$("$EVENTMIMO" slurm experiments/paper.toml --shards "$shards" --out "$out" --submit "$@") ||
        die "eventmimo slurm failed"
    echo "$submitted" >&2
    merge_job=$(sed -n 's/.*merge job \([0-9]*\).*/\1/p' <<<"$submitted")
    [ -n "$merge_job" ] || die "no merge job id in: $submitted"
    deadline=$(( $(date +%s) + 600 ))
    while [ -n "$(squeue -h -j "$merge_job" -o %i 2>/dev/null)" ]; do
        if squeue -h -o '%i %r' | grep -q 'DependencyNeverSatisfied'; then
            squeue >&2; die "a stage failed: its dependants can never run"
        fi
        [ "$(date +%s)" -lt "$deadline" ] || { squeue >&2; die "the merge job did not finish in 600 s"; }
        sleep 0.2
    done
    t1=$(date +%s.%N)
    for job in $(sed -n 's/.*stage 1 job \([0-9]*\), stage 2 job \([0-9]*\).*/\1 \2/p' <<<"$submitted") "$merge_job"; do
        state=$(scontrol -o show job "$job" | grep -o 'JobState=[A-Z_]*' | sort -u | tr '\n' ' ')
        [ "$state" = "JobState=COMPLETED " ] || die "job $job ended $state"
    done
    awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f\n", b-a}'
}

log "reproduce, the single-machine reference"
"$EVENTMIMO" reproduce --out "$WORK/out/reproduce" >/dev/null

log "the paper's experiment as 4 shards × 2 stages and a merge"
wall=$(run_sharded 4 "$WORK/out/four")
"$EVENTMIMO" status "$WORK/out/four" >&2
for csv in snr_sweep.csv lmax_sweep.csv trajectory.csv; do
    cmp "$WORK/out/reproduce/$csv" "$WORK/out/four/$csv" || die "$csv of the merge differs from reproduce's"
done
# Every other output too (summary.json holds the wall time, and differs).
for f in "$WORK"/out/reproduce/*; do
    name=$(basename "$f")
    [ "$name" = summary.json ] && continue
    cmp -s "$f" "$WORK/out/four/$name" || die "$name of the merge differs from reproduce's"
done
log "4 shards: merged outputs byte-identical to reproduce's (${wall} s from submission to merge)"

log "a failed task: its dependants are cancelled, and resubmit.sh redoes only its work"
# Shard 3 of stage 1 finds a unit of another experiment among its own and refuses (exit 2).
fail=$WORK/out/fail
"$EVENTMIMO" slurm experiments/paper.toml --shards 4 --out "$fail" >/dev/null
mkdir -p "$fail/.eventmimo/units"
echo '{"not": "a unit"}' >"$fail/.eventmimo/units/s1-0-2-r0.json"   # the 3rd stage-1 unit: shard 3's
submitted=$("$fail/slurm/submit.sh") || die "submit.sh failed"
read -r one two three < <(sed -n 's/stage 1: \([0-9]*\)  stage 2: \([0-9]*\)  merge: \([0-9]*\)/\1 \2 \3/p' <<<"$submitted")
[ -n "$three" ] || die "no job ids in: $submitted"
deadline=$(( $(date +%s) + 300 ))
while [ -n "$(squeue -h -o %i 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { squeue >&2; die "jobs still queued after a failed task (pending forever?)"; }
    sleep 0.2
done
scontrol -o show job "${one}_3" | grep -q 'JobState=FAILED' || { scontrol -o show job "$one" >&2; die "task 3 did not fail"; }
for job in "$two" "$three"; do
    scontrol -o show job "$job" | grep -q 'JobState=CANCELLED' || { scontrol -o show job "$job" >&2; die "job $job was not cancelled after the failure"; }
done
grep -q "s1-0-2-r0.json" "$fail"/slurm/logs/stage1-*_3.out || die "task 3's log does not name the foreign unit"
rm "$fail/.eventmimo/units/s1-0-2-r0.json"
submitted=$("$fail/slurm/resubmit.sh" 3) || die "resubmit.sh failed"
merge_job=$(sed -n 's/.*merge: \([0-9]*\).*/\1/p' <<<"$submitted")
again=$(sed -n 's/stage 1: \([0-9]*\) .*/\1/p' <<<"$submitted")
deadline=$(( $(date +%s) + 300 ))
while [ -n "$(squeue -h -j "$merge_job" -o %i 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { squeue >&2; die "the resubmitted merge did not finish"; }
    sleep 0.2
done
scontrol -o show job "$merge_job" | grep -q 'JobState=COMPLETED' || die "the resubmitted merge did not complete"
for csv in snr_sweep.csv lmax_sweep.csv trajectory.csv; do
    cmp "$WORK/out/reproduce/$csv" "$fail/$csv" || die "$csv after the resubmission differs from reproduce's"
done
# Shard 3 of 4 holds 3 of the 13 stage-1 units; the others' were done before.
grep -q "shard 3/4 stage 1: 3 units computed, 0 already there" "$fail/slurm/logs/stage1-${again}_3.out" ||
    die "the resubmitted task did not compute exactly its own 3 units"
log "resubmitted task 3: merged outputs byte-identical to reproduce's"

# A Python precoder's experiment (issue 26) as a 3-task array whose jobs run the user's own
# script, against the same script's plain exp.run(): the venv scripts/test-python.sh made.
log "a Python precoder: examples/python/slurm_own_precoder.py as 3 shards and a merge"
PY=${EVENTMIMO_PYTHON:-$ROOT/target/python-venv/bin/python}
"$PY" -c "import eventmimo" 2>/dev/null ||
    die "no Python with eventmimo at $PY: run scripts/test-python.sh first (it makes that venv), or set EVENTMIMO_PYTHON"
own=$WORK/out/python
submitted=$("$PY" examples/python/slurm_own_precoder.py "$own" --shards 3 --runs 4 --submit) ||
    die "slurm_own_precoder.py could not submit"
merge_job=$(sed -n 's/.*merge job \([0-9]*\).*/\1/p' <<<"$submitted")
[ -n "$merge_job" ] || die "no merge job id in: $submitted"
deadline=$(( $(date +%s) + 600 ))
while [ -n "$(squeue -h -j "$merge_job" -o %i 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { squeue >&2; die "the Python merge did not finish"; }
    sleep 0.2
done
scontrol -o show job "$merge_job" | grep -q 'JobState=COMPLETED' || { tail -n 30 "$own"/slurm/logs/*.out >&2; die "the Python merge did not complete"; }
"$PY" examples/python/slurm_own_precoder.py "$WORK/out/python-plain" --runs 4 --plain >/dev/null ||
    die "the plain Python run failed"
for csv in snr_sweep.csv lmax_sweep.csv trajectory.csv report.md; do
    cmp "$WORK/out/python-plain/$csv" "$own/$csv" || die "$csv of the Python array differs from exp.run's"
done
log "a Python precoder over 3 array tasks: merged outputs byte-identical to exp.run's"

if [ "${1:-}" = --scaling ]; then
    runs=${SCALING_RUNS:-2000}
    for shards in 1 2 4; do
        wall=$(run_sharded "$shards" "$WORK/out/scaling-$shards" --runs "$runs")
        log "scaling: $shards shard(s), --runs $runs, 1 CPU per task: ${wall} s from submission to merge"
    done
fi

stop_daemons
log "passed; every daemon stopped"
