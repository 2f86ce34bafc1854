#!/usr/bin/env bash
# bench/service_load.sh: a load benchmark of ustird under crashes (not a
# test; it takes a minute or two). See --help.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/service_load.sh [options]

Starts a real ustird on a free loopback port with its database in a fresh
temporary directory, submits small jobs (spheres, a short run at high rpm),
opens concurrent `ustir-client watch` streams on them, and SIGKILLs the
daemon at random moments, each time restarting it on the same database and
port, until every job has ended. A watcher whose stream is cut by a kill
opens a new one (at most --max-streams per watcher). Then it prints a table:
jobs done and failed, samples expected (total_samples of the done jobs),
stored, lost and duplicated (by job and sample index, from
`ustir-client export --csv`), watch streams opened, watchers that saw their
job end, and sample indices seen twice within one watch stream.

Every SIGKILL counts as an unclean stop against each running job
(--max-resumes, default 3 in ustird), so the daemon runs with
--max-resumes 100 here. It also runs with --max-watches-per-client
(watchers + 16), since every watcher comes from 127.0.0.1.

The daemon runs under `prlimit --as=4000000000` where prlimit exists. Every
process the script starts is stopped and the temporary directory removed on
exit, also on Ctrl-C or when --timeout runs out.

options:
  --build DIR        build directory holding server/ustird and
                     client/ustir-client (default: build)
  --jobs N           jobs to submit (default 4)
  --watchers N       concurrent watchers, spread over the jobs (default 100)
  --kills N          SIGKILL/restart cycles (default 3)
  --kill-after A..B  seconds between two kills, drawn uniformly (default 2..8)
  --revs R           revolutions per job (default 3)
  --particles N      grains per job (default 80)
  --samples-per-rev N  (default 4)
  --rpm R            (default 120)
  --workers N        ustird --workers (default 2)
  --max-streams N    watch streams one watcher may open (default 50)
  --timeout S        give up after S seconds in all (default 600)
  --seed N           seed of the kill moments (default: random)
  -h, --help         this text

exit status: 0 when every job ended done and no sample was lost or
duplicated; 1 when a sample was lost or duplicated, a job did not end done,
or a watcher did not see its job end; 2 for a bad argument; 3 when the
daemon could not be started or --timeout ran out.
EOF
}

build=build jobs=4 watchers=100 kills=3 kill_min=2 kill_max=8 revs=3 particles=80
per_rev=4 rpm=120 workers=2 max_streams=50 timeout_s=600 seed=""
die_usage() {
  echo "service_load: $1 (see --help)" >&2
  exit 2
}
need_int() { [[ "$2" =~ ^[0-9]+$ ]] || die_usage "$1 wants a whole number, got '$2'"; }
while (($#)); do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --build | --jobs | --watchers | --kills | --kill-after | --revs | --particles | \
      --samples-per-rev | --rpm | --workers | --max-streams | --timeout | --seed)
      (($# >= 2)) || die_usage "$1 needs a value"
      case "$1" in
        --build) build=$2 ;;
        --jobs) need_int "$1" "$2"; jobs=$2 ;;
        --watchers) need_int "$1" "$2"; watchers=$2 ;;
        --kills) need_int "$1" "$2"; kills=$2 ;;
        --kill-after)
          [[ "$2" =~ ^([0-9]+)\.\.([0-9]+)$ ]] || die_usage "--kill-after wants A..B, got '$2'"
          kill_min=${BASH_REMATCH[1]} kill_max=${BASH_REMATCH[2]}
          ((kill_min <= kill_max)) || die_usage "--kill-after: A must be <= B"
          ;;
        --revs) revs=$2 ;;
        --particles) need_int "$1" "$2"; particles=$2 ;;
        --samples-per-rev) need_int "$1" "$2"; per_rev=$2 ;;
        --rpm) rpm=$2 ;;
        --workers) need_int "$1" "$2"; workers=$2 ;;
        --max-streams) need_int "$1" "$2"; max_streams=$2 ;;
        --timeout) need_int "$1" "$2"; timeout_s=$2 ;;
        --seed) need_int "$1" "$2"; seed=$2 ;;
      esac
      shift 2
      ;;
    *) die_usage "unknown argument '$1'" ;;
  esac
done
((jobs >= 1 && watchers >= 0 && max_streams >= 1 && workers >= 1)) ||
  die_usage "--jobs, --workers and --max-streams must be >= 1"

ustird=$build/server/ustird
client=$build/client/ustir-client
[[ -x "$ustird" && -x "$client" ]] ||
  die_usage "no $ustird or $client: build them (ninja -C $build ustird ustir-client)"
[[ -n "$seed" ]] || seed=$((RANDOM * 32768 + RANDOM))
RANDOM=$seed

start=$(date +%s)
deadline=$((start + timeout_s))
now() { date +%s; }
left() { local l=$((deadline - $(now))); echo $((l > 0 ? l : 0)); }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/ustir-load.XXXXXX")
daemon_pid=""
watcher_pids=()
cleanup() {
  trap - EXIT INT TERM
  for p in "${watcher_pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${watcher_pids[@]}"; do wait "$p" 2>/dev/null || true; done
  if [[ -n "$daemon_pid" ]]; then
    kill -KILL "$daemon_pid" 2>/dev/null || true
    wait "$daemon_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'echo "service_load: interrupted" >&2; exit 130' INT TERM

limit=()
command -v prlimit >/dev/null && limit=(prlimit --as=4000000000)
port=0
# Starts ustird on $port (0 the first time: a free one, read back from the
# port file) and waits until it serves; bounded.
start_daemon() {
  local tries=0
  while :; do
    rm -f "$tmp/port"
    "${limit[@]}" "$ustird" --listen "127.0.0.1:$port" --port-file "$tmp/port" \
      --db "$tmp/ustir.db" --workers "$workers" --threads 1 --max-resumes 100 \
      --max-watches-per-client $((watchers + 16)) >>"$tmp/ustird.log" 2>&1 &
    daemon_pid=$!
    local i
    for ((i = 0; i < 200; i++)); do
      [[ -s "$tmp/port" ]] && break
      kill -0 "$daemon_pid" 2>/dev/null || break
      sleep 0.1
    done
    if [[ -s "$tmp/port" ]]; then
      port=$(<"$tmp/port")
      return 0
    fi
    kill -KILL "$daemon_pid" 2>/dev/null || true
    wait "$daemon_pid" 2>/dev/null || true
    daemon_pid=""
    # The port of a killed daemon can take a moment to be free again.
    if ((++tries >= 5 || $(left) == 0)); then
      echo "service_load: ustird did not start; its log:" >&2
      tail -n 20 "$tmp/ustird.log" >&2
      exit 3
    fi
    sleep 1
  done
}

cli() { timeout 30 "$client" --server "127.0.0.1:$port" "$@"; }
state_of() { cli --json show "$1" 2>/dev/null | grep -o '"state":"[A-Z_]*"' | head -n 1 | cut -d'"' -f4; }
terminal() { [[ "$1" == JOB_STATE_DONE || "$1" == JOB_STATE_FAILED || "$1" == JOB_STATE_CANCELLED ]]; }

# One watcher: watch ID until a stream sees the job end (client exit 0:
# done, 4: failed or cancelled); a stream cut by a kill (exit 3) or refused
# is opened again, at most $max_streams times, never past the deadline.
watcher() {
  local w=$1 id=$2 n=0 rc cpid=""
  trap '[[ -n "$cpid" ]] && kill -TERM "$cpid" 2>/dev/null; exit 0' TERM
  while ((n < max_streams)); do
    local l
    l=$(left)
    ((l > 0)) || break
    n=$((n + 1))
    rc=0
    timeout -k 5 "$l" "$client" --server "127.0.0.1:$port" --json watch "$id" \
      >"$tmp/w$w.$n.out" 2>"$tmp/w$w.$n.err" &
    cpid=$!
    wait "$cpid" || rc=$?
    cpid=""
    if ((rc == 0 || rc == 4)); then
      echo "$n clean" >"$tmp/w$w.end"
      return 0
    fi
    sleep 0.$((RANDOM % 10))
  done
  echo "$n unclean" >"$tmp/w$w.end"
}

echo "service_load: seed $seed, $jobs jobs of $particles spheres x $revs rev at $rpm rpm," \
  "$watchers watchers, $kills kills every ${kill_min}..${kill_max} s, temp dir $tmp"
start_daemon
echo "service_load: ustird pid $daemon_pid on 127.0.0.1:$port"

ids=()
for ((j = 0; j < jobs; j++)); do
  out=$(cli --json submit --rpm "$rpm" --revs "$revs" --particles "$particles" --shape sphere \
    --samples-per-rev "$per_rev") || { echo "service_load: submit failed" >&2; exit 3; }
  ids+=("$(grep -o '"id":"[0-9]*"' <<<"$out" | head -n 1 | cut -d'"' -f4)")
done
echo "service_load: submitted jobs ${ids[*]}"

for ((w = 0; w < watchers; w++)); do
  watcher "$w" "${ids[w % jobs]}" &
  watcher_pids+=($!)
done

all_ended() {
  local id s
  for id in "${ids[@]}"; do
    s=$(state_of "$id") || true
    terminal "$s" || return 1
  done
}

# Kill, restart, repeat; each kill at a random moment, unless every job has
# already ended. Every wait is bounded by the deadline.
kills_done=0
while ((kills_done < kills)); do
  pause=$((kill_min + RANDOM % (kill_max - kill_min + 1)))
  t_kill=$(($(now) + pause))
  while (($(now) < t_kill && $(left) > 0)); do sleep 0.2; done
  all_ended && break
  (($(left) > 0)) || break
  kill -KILL "$daemon_pid"
  wait "$daemon_pid" 2>/dev/null || true
  kills_done=$((kills_done + 1))
  echo "service_load: kill $kills_done of ustird pid $daemon_pid at $(($(now) - start)) s"
  daemon_pid=""
  start_daemon
  echo "service_load: restarted, pid $daemon_pid"
done

until all_ended; do
  if (($(left) == 0)); then
    echo "service_load: --timeout ($timeout_s s) ran out before every job ended" >&2
    exit 3
  fi
  sleep 1
done
echo "service_load: every job ended at $(($(now) - start)) s; waiting for the watchers"
for p in "${watcher_pids[@]}"; do
  # A watcher ends by itself once its job has ended; bounded by the deadline.
  while kill -0 "$p" 2>/dev/null && (($(left) > 0)); do sleep 0.2; done
done

done_jobs=0 failed_jobs=0 expected=0 stored=0 lost=0 dups=0 resumes=0
for id in "${ids[@]}"; do
  json=$(cli --json show "$id")
  state=$(grep -o '"state":"[A-Z_]*"' <<<"$json" | head -n 1 | cut -d'"' -f4)
  total=$(grep -o '"total_samples":[0-9]*' <<<"$json" | head -n 1 | cut -d: -f2)
  r=$(grep -o '"resume_count":[0-9]*' <<<"$json" | head -n 1 | cut -d: -f2)
  resumes=$((resumes + ${r:-0}))
  cli export "$id" --csv "$tmp/job$id.csv" >/dev/null
  tail -n +2 "$tmp/job$id.csv" | cut -d, -f1 | sort -n >"$tmp/job$id.idx"
  rows=$(wc -l <"$tmp/job$id.idx")
  unique=$(uniq <"$tmp/job$id.idx" | wc -l)
  stored=$((stored + rows))
  dups=$((dups + rows - unique))
  if [[ "$state" == JOB_STATE_DONE ]]; then
    done_jobs=$((done_jobs + 1))
    expected=$((expected + total))
    # Lost: an index in [0, total) with no row.
    missing=$(comm -23 <(seq 0 $((total - 1)) | sort) <(uniq "$tmp/job$id.idx" | sort) | wc -l)
    lost=$((lost + missing))
  else
    failed_jobs=$((failed_jobs + 1))
    echo "service_load: job $id ended $state: $(grep -o '"error":"[^"]*"' <<<"$json")" >&2
  fi
done

streams=0 clean=0 stream_dups=0
for ((w = 0; w < watchers; w++)); do
  if [[ -f "$tmp/w$w.end" ]]; then
    read -r n how <"$tmp/w$w.end"
    streams=$((streams + n))
    [[ "$how" == clean ]] && clean=$((clean + 1))
  fi
  for f in "$tmp"/w"$w".*.out; do
    [[ -f "$f" ]] || continue
    d=$(grep -o '"index":[0-9]*' "$f" | sort | uniq -d | wc -l || true)
    stream_dups=$((stream_dups + d))
  done
done

elapsed=$(($(now) - start))
printf '\n| %-44s | %8s |\n' "measure" "value"
printf '|%s|%s|\n' "----------------------------------------------" "----------"
row() { printf '| %-44s | %8s |\n' "$1" "$2"; }
row "jobs submitted" "$jobs"
row "daemon SIGKILLs (each followed by a restart)" "$kills_done"
row "resumes recorded (sum of resume_count)" "$resumes"
row "jobs finished (done)" "$done_jobs"
row "jobs failed or cancelled" "$failed_jobs"
row "samples expected (done jobs)" "$expected"
row "samples stored" "$stored"
row "samples lost" "$lost"
row "samples duplicated (job, index)" "$dups"
row "watchers started" "$watchers"
row "watch streams opened (re-opened after kills)" "$streams"
row "watchers ended cleanly (saw the job end)" "$clean"
row "indices seen twice within one stream" "$stream_dups"
row "wall time [s]" "$elapsed"

if ((lost > 0 || dups > 0 || done_jobs != jobs || clean != watchers)); then
  echo "service_load: FAILED (lost $lost, duplicated $dups, done $done_jobs/$jobs," \
    "clean watchers $clean/$watchers)" >&2
  exit 1
fi
echo "service_load: ok"
