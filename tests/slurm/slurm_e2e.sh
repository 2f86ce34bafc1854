#!/usr/bin/env bash
# End to end on a real Slurm: starts munged, slurmctld and slurmd on this
# machine with a generated slurm.conf (one node, its own ports, state in a
# temporary directory), runs ustird with no workers of its own, submits
# three ustir-workers as a job array (deploy/slurm/ustir-worker.sbatch),
# runs a small study through them, scancels the worker of a running job
# mid-run, and checks that the study finishes with every sample once and
# the same S series, bit for bit, as the same study in one ustird process.
#
# Usage: slurm_e2e.sh USTIRD USTIR_CLIENT USTIR_WORKER SBATCH_SCRIPT
# Exit 77 (the test is skipped, and says why) when Slurm or munge is not
# installed here, or this user cannot run their daemons (root is needed).
set -euo pipefail

ustird=$1 client=$2 worker=$3 sbatch_script=$4
skip() { echo "SKIPPED: $*"; exit 77; }
for tool in munged munge slurmctld slurmd sbatch squeue scancel sinfo; do
  command -v "$tool" >/dev/null || skip "$tool not installed (Debian: apt-get install slurm-wlm munge)"
done
[[ $(id -u) == 0 ]] || skip "slurmd must run as root to start jobs"
py=/usr/bin/python3
[[ -x $py ]] || skip "no $py to read the client's JSON"

dir=$(mktemp -d /tmp/ustir-slurm-XXXXXX)
pids=()
cleanup() {
  local rc=$?
  if [[ -n "${SLURM_CONF:-}" ]] && [[ -n "${ctld_pid:-}" ]]; then
    scancel --quiet --user root 2>/dev/null || true
    local end=$((SECONDS + 20))
    while ((SECONDS < end)) && [[ -n $(squeue -h 2>/dev/null) ]]; do sleep 0.5; done
  fi
  # ustirds first (their workers have gone), then Slurm, then munge; what
  # does not leave on SIGTERM within 3 s is killed.
  for p in "${pids[@]}" ${slurmd_pid:-} ${ctld_pid:-} ${munged_pid:-}; do kill "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}" ${slurmd_pid:-} ${ctld_pid:-} ${munged_pid:-}; do
    for _ in 1 2 3 4 5 6; do kill -0 "$p" 2>/dev/null || break; sleep 0.5; done
    kill -9 "$p" 2>/dev/null || true
  done
  if [[ $rc != 0 ]]; then
    echo "--- logs (kept in $dir) ---"
    tail -n 30 "$dir"/log/*.log "$dir"/reference.log "$dir"/cluster.log "$dir"/ustir-worker-*.log 2>/dev/null || true
  else
    rm -rf "$dir"
  fi
}
trap cleanup EXIT
fail() { echo "FAILED: $*"; exit 1; }
# wait_for SECONDS WHAT COMMAND...: polls COMMAND every 0.5 s.
wait_for() {
  local limit=$1 what=$2; shift 2
  local end=$((SECONDS + limit))
  until "$@"; do
    ((SECONDS < end)) || fail "$what (not within ${limit} s)"
    sleep 0.5
  done
}
free_port() { $py -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

# --- munge and Slurm, local to this test ---
mkdir -p "$dir"/{munge,state,spool,log}
chmod 700 "$dir/munge"
dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$dir/munge/munge.key"
sock=$dir/munge/munge.sock
munged -F -f --socket="$sock" --key-file="$dir/munge/munge.key" --log-file="$dir/log/munged.log" \
  --pid-file="$dir/munge/munged.pid" --seed-file="$dir/munge/munged.seed" \
  >"$dir/log/munged.out" 2>&1 &
munged_pid=$!
wait_for 10 "munged answers" bash -c "munge -n --socket='$sock' 2>/dev/null | unmunge --socket='$sock' >/dev/null 2>&1"

host=$(hostname -s)
ctld_port=$(free_port) slurmd_port=$(free_port)
export SLURM_CONF=$dir/slurm.conf
# One node of 4 CPUs whatever this machine has (config_overrides), shared
# by the three workers; no cgroups, no accounting.
cat >"$SLURM_CONF" <<EOF
ClusterName=ustirtest
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
KillWait=10
NodeName=$host NodeAddr=127.0.0.1 CPUs=4 RealMemory=2000 State=UNKNOWN
PartitionName=ustir Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=FORCE:4
EOF
# In the foreground (-D), so that this script knows their pids.
slurmctld -D -f "$SLURM_CONF" >"$dir/log/slurmctld.out" 2>&1 &
ctld_pid=$!
slurmd -D -f "$SLURM_CONF" >"$dir/log/slurmd.out" 2>&1 &
slurmd_pid=$!
wait_for 30 "the Slurm node is idle" bash -c "sinfo -h -o '%t' | grep -q '^idle'"
echo "slurm: $(sinfo -h -o '%P %a %D %t %N')"

# --- the reference: the same study in one ustird process ---
# Three speeds from one bed; the slowest job runs ~20 s, long enough to be
# cancelled mid-run.
study=(study submit --rpms 30,60,90 --seeds 1 --revs 2 --particles 80 --shape sphere
  --samples-per-rev 4 --name slurm-e2e)
start_ustird() {  # NAME WORKERS [flags...]; sets $server
  local name=$1 workers=$2; shift 2
  rm -f "$dir/$name.port"
  "$ustird" --listen 127.0.0.1:0 --port-file "$dir/$name.port" --db "$dir/$name.db" \
    --workers "$workers" --threads 1 "$@" >"$dir/$name.out" 2>"$dir/$name.log" &
  pids+=($!)
  wait_for 20 "$name serves" test -s "$dir/$name.port"
  server="127.0.0.1:$(cat "$dir/$name.port")"
}
c() { "$client" --server "$server" "$@"; }
study_field() {  # STUDY-ID PYTHON-EXPR over the study as `s`
  c --json study show "$1" | $py -c "import json,sys; s=json.load(sys.stdin); print($2)"
}
# Every job's samples, without the wall-time column: index,revolution,sim_time_s,S,M,in_slab,lost
series() {  # STUDY-ID OUT
  : >"$2"
  for id in $(study_field "$1" "' '.join(j['job']['id'] for j in s['jobs'])"); do
    c export "$id" --csv "$dir/job.csv" >/dev/null
    echo "job point $(study_field "$1" "[j['job']['rpm'] for j in s['jobs'] if j['job']['id']=='$id'][0]")" >>"$2"
    tail -n +2 "$dir/job.csv" | cut -d, -f1-7 >>"$2"
  done
}
all_done() { [[ $(study_field "$1" "s.get('done',0)") == 3 ]]; }

start_ustird reference 1
ref_id=$(c --json "${study[@]}" | $py -c 'import json,sys; print(json.load(sys.stdin)["id"])')
wait_for 300 "the reference study finishes" all_done "$ref_id"
series "$ref_id" "$dir/reference.txt"
echo "reference: $(grep -vc '^job' "$dir/reference.txt") samples in one process"

# --- through Slurm: ustird serves the queue, workers are array tasks ---
start_ustird cluster 0 --lease-timeout 4 --heartbeat-interval 0.25
array=$(cd "$dir" && USTIR_SERVER=$server USTIR_WORKER=$worker \
  sbatch --parsable --array=1-3 --cpus-per-task=1 "$sbatch_script" --poll 0.2)
array=${array%%;*}
echo "sbatch: array job $array"
wait_for 60 "three workers lease" bash -c \
  "[[ \$('$client' --server '$server' --json workers | $py -c 'import json,sys; print(len(json.load(sys.stdin).get(\"workers\",[])))') == 3 ]]"
c workers

id=$(c --json "${study[@]}" | $py -c 'import json,sys; print(json.load(sys.stdin)["id"])')
# The worker of the 30 rpm job (the longest) two samples in; its name
# carries its array task.
victim_job="" victim=""
find_victim() {
  read -r victim_job victim < <(study_field "$id" \
    "next((j['job']['id']+' '+j['job']['worker'] for j in s['jobs'] if j['job'].get('state')=='JOB_STATE_RUNNING' and j['job'].get('samples_done',0)>=2 and j['job'].get('rpm')==30 and j['job'].get('worker')), '')") || true
  [[ -n "$victim" ]]
}
wait_for 120 "a job runs two samples in on a Slurm worker" find_victim
task=${victim#slurm-}
task=${task%@*}
echo "scancel $task (worker $victim, running job $victim_job)"
scancel "$task"
killed_at=$SECONDS
resumed_on() {  # the job runs again, on another worker
  local w
  w=$(c --json show "$victim_job" | $py -c 'import json,sys; j=json.load(sys.stdin); print(j.get("worker","") if j.get("state") in ("JOB_STATE_RUNNING","JOB_STATE_DONE") else "")')
  [[ -n "$w" && "$w" != "$victim" ]]
}
wait_for 120 "job $victim_job resumes on another worker" resumed_on
echo "job $victim_job resumed on $(c --json show "$victim_job" | $py -c 'import json,sys; print(json.load(sys.stdin)["worker"])') $((SECONDS - killed_at)) s after scancel"
wait_for 300 "the study finishes through Slurm" all_done "$id"
c study show "$id" | head -20
series "$id" "$dir/cluster.txt"

grep -q "back in the queue" "$dir/cluster.log" || fail "ustird's log says nothing of the cancelled worker's job"
# Every sample once: each job's indices are 0..n-1 in order.
awk -F, '/^job/ { n = 0; next } { if ($1 != n) { print "sample " $1 " where " n " was due"; bad = 1 } n++ }
  END { exit bad }' "$dir/cluster.txt" || fail "a sample is missing or twice"
cmp -s "$dir/reference.txt" "$dir/cluster.txt" ||
  { diff "$dir/reference.txt" "$dir/cluster.txt" | head -20; fail "the S series differ from the single-process run"; }
echo "PASSED: $(grep -vc '^job' "$dir/cluster.txt") samples of 3 jobs through 3 Slurm workers, one scancelled mid-run, equal to the single-process run"
