#!/usr/bin/env bash
# The cost of running a job in an ustir-worker process instead of one of
# ustird's own worker threads: the same job (5000 grains in the reference
# tank by default) run once in each, one after the other, on one thread.
# Prints per run the wall time per revolution of stirring (from the
# samples' wall clock, so the pour is not in it), the bytes the remote
# worker sent (samples, checkpoints, results: its own count) per
# revolution, and per sample (about one checkpoint).
#
#   bench/worker_overhead.sh [--build DIR] [--rounds N] [--revs R] [--particles N]
#                            [--shape S] [--rayleigh-fraction F] [--samples-per-rev K]
#
# Defaults: build-t, 1 round, 1 revolution of 5000 spheres at 0.4 T_R, 4
# samples per revolution. Rounds alternate which runs first, so that a busy
# spell of a shared host falls on both alike; the table gives every round.
# Takes about (fill + R revolutions) x 2 x N of one core.
set -euo pipefail
build=build-t rounds=1 revs=1 particles=5000 shape=sphere fraction=0.4 per_rev=4
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --revs) revs=$2; shift 2 ;;
    --particles) particles=$2; shift 2 ;;
    --shape) shape=$2; shift 2 ;;
    --rayleigh-fraction) fraction=$2; shift 2 ;;
    --samples-per-rev) per_rev=$2; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "worker_overhead.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
ustird=$build/server/ustird client=$build/client/ustir-client worker=$build/worker/ustir-worker
for b in "$ustird" "$client" "$worker"; do [[ -x $b ]] || { echo "no $b: build first" >&2; exit 2; }; done
dir=$(mktemp -d /tmp/ustir-overhead-XXXXXX)
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null; rm -rf "$dir"' EXIT

job=(--json submit --rpm 30 --revs "$revs" --particles "$particles" --shape "$shape"
  --rayleigh-fraction "$fraction" --samples-per-rev "$per_rev" --seed 1)
run() {  # NAME LOCAL-WORKERS -> prints "wall_s_per_rev samples"
  local name=$1 workers=$2
  rm -f "$dir/$name".*
  "$ustird" --listen 127.0.0.1:0 --port-file "$dir/$name.port" --db "$dir/$name.db" \
    --workers "$workers" --threads 1 2>"$dir/$name.log" &
  pids+=($!)
  while [[ ! -s $dir/$name.port ]]; do sleep 0.1; done
  local server=127.0.0.1:$(cat "$dir/$name.port")
  if [[ $workers == 0 ]]; then
    "$worker" --server "$server" --threads 1 --max-jobs 1 --name bench 2>"$dir/worker.log" &
    pids+=($!)
  fi
  local id
  id=$("$client" --server "$server" "${job[@]}" | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
  "$client" --server "$server" watch "$id" >/dev/null || true
  "$client" --server "$server" export "$id" --csv "$dir/$name.csv" >/dev/null
  # This runs in a subshell (the caller reads its output): stop the
  # daemon (and the worker) here, not in the caller's trap.
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  # wall_time_s is column 8; sample 0 is the settled bed.
  awk -F, 'NR == 2 { w0 = $8 } NR > 1 { w = $8; r = $2; n++ } END { printf "%.1f %d\n", (w - w0) / r, n }' "$dir/$name.csv"
}
echo "job: ${job[*]:1}"
echo "| round | first | ustird's own worker thread: wall s / rev | ustir-worker over gRPC (loopback): wall s / rev | remote / local | bytes sent by the worker | per sample |"
echo "|---|---|---|---|---|---|---|"
for ((r = 1; r <= rounds; r++)); do
  if ((r % 2)); then
    read -r local_wall samples < <(run local 1)
    read -r remote_wall _ < <(run remote 0)
    first=local
  else
    read -r remote_wall samples < <(run remote 0)
    read -r local_wall _ < <(run local 1)
    first=remote
  fi
  bytes=$(grep -o '[0-9]* bytes sent' "$dir/worker.log" | grep -o '^[0-9]*')
  awk -v r="$r" -v f="$first" -v l="$local_wall" -v w="$remote_wall" -v b="$bytes" -v n="$samples" 'BEGIN {
    printf "| %d | %s | %s | %s | %.3f | %d | %.0f |\n", r, f, l, w, w / l, b, b / n }'
done
