#!/usr/bin/env bash
# long_runs.sh: every offered fidelity proven on long runs of the reference
# scene. Submits, through a running ustird, 5000-grain runs in the reference
# tank at 30 rpm for 3 revolutions, for every shape model at 0.2 and 0.4 of
# the Rayleigh time, plus multisphere:5 at the paper's step (0.115 T_R) for
# 4 revolutions (seed 1, and seeds 2 and 3 last) and the study's own run
# (exact ellipsoids, 0.4 T_R, 15 revolutions); then reports per run: did it survive, grains lost, guard
# recoveries (and the pinches among them), the deepest overlap, wall time per
# revolution of stirring.
#
# The runs take hours: keep ustird's database outside the repository, so
# that a stopped daemon (or a new working session) resumes them from their
# checkpoints:
#
#   ustird --db /var/tmp/ustir-long/jobs.db --threads 2 &
#   bench/long_runs.sh submit   # once; the job ids go to $USTIR_LONG_RUNS
#   bench/long_runs.sh report   # any time: a Markdown table, and CSV with --csv FILE
#   bench/long_runs.sh export DIR   # every run's samples so far, DIR/<label>.csv
#
# A machine may not outlive its session: export (and commit) what the runs
# have so far before the session ends.
#
# Options: --server HOST:PORT (default $USTIR_SERVER or 127.0.0.1:50051),
# --client PATH (default build/client/ustir-client), --smoke (the same
# matrix with 100 spheres-or-grains and 0.25 revolutions: checks this script
# in a minute), --only LABEL,... (submit only these rows of the matrix, e.g.
# multisphere:5@0.2,ellipsoid@0.2: a session that cannot run the whole matrix
# takes the runs it can finish).
# The list of submitted jobs is $USTIR_LONG_RUNS (default
# /var/tmp/ustir-long/runs.txt), one "label job-id" per line.
set -euo pipefail

server="${USTIR_SERVER:-127.0.0.1:50051}"
client="build/client/ustir-client"
runs="${USTIR_LONG_RUNS:-/var/tmp/ustir-long/runs.txt}"
csv=""
particles=5000
smoke=0
only=""

usage() {
  sed -n '2,30p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
}

while [[ $# -gt 0 ]]; do
  case "$1" in
    --server) server="$2"; shift 2 ;;
    --client) client="$2"; shift 2 ;;
    --csv) csv="$2"; shift 2 ;;
    --smoke) smoke=1; particles=100; shift ;;
    --only) only=",$2,"; shift 2 ;;
    -h|--help) usage ;;
    submit|report) cmd="$1"; shift ;;
    export) cmd=export; out_dir="${2:?export needs a directory}"; shift 2 ;;
    *) echo "long_runs.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ -n "${cmd:-}" ]] || usage
[[ -x "$client" ]] || { echo "long_runs.sh: no client at $client (build first, or --client PATH)" >&2; exit 2; }
c() { "$client" --server "$server" "$@"; }

# label shape rayleigh-fraction revolutions samples-per-rev seed
# The paper's setting and the study's own run first: a daemon with one
# worker runs them in this order. The paper's setting once more with
# other seeds last (a pinch is a matter of where the grains happen to be).
matrix() {
  echo "multisphere:5@0.115 multisphere:5 0.115 4 4 1"
  echo "ellipsoid@0.4x15 ellipsoid 0.4 15 2 1"
  # (ellipsoid at 0.4 T_R is the 15-revolution run's first revolutions)
  for shape in sphere multisphere:3 multisphere:5 multisphere:9 ellipsoid; do
    for f in 0.2 0.4; do
      [[ "$shape@$f" == "ellipsoid@0.4" ]] || echo "$shape@$f $shape $f 3 4 1"
    done
  done
  for seed in 2 3; do echo "multisphere:5@0.115s$seed multisphere:5 0.115 4 4 $seed"; done
}

submit() {
  mkdir -p "$(dirname "$runs")"
  touch "$runs"
  while read -r label shape f revs spr seed; do
    [[ -z "$only" || "$only" == *",$label,"* ]] || continue
    [[ $smoke == 0 ]] || revs=0.25
    if grep -q "^$label " "$runs"; then
      echo "$label: already submitted (job $(grep "^$label " "$runs" | cut -d' ' -f2))"
      continue
    fi
    local out id
    out=$(c --json submit --rpm 30 --revs "$revs" --particles "$particles" --shape "$shape" \
      --rayleigh-fraction "$f" --samples-per-rev "$spr" --seed "$seed")
    id=$(printf '%s\n' "$out" | grep -o '"id": *"\{0,1\}[0-9]*' | head -1 | grep -o '[0-9]*$')
    [[ -n "$id" ]] || { echo "long_runs.sh: submit of $label gave no job id:" >&2; echo "$out" >&2; exit 1; }
    echo "$label $id" >>"$runs"
    echo "$label: job $id"
  done < <(matrix)
}

report() {
  [[ -s "$runs" ]] || { echo "long_runs.sh: no runs listed in $runs (submit first)" >&2; exit 1; }
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  [[ -z "$csv" ]] || echo "label,job,state,revolutions,samples,particles_lost,recoveries,pinches,max_overlap_fraction,wall_s_per_rev" >"$csv"
  echo "| run | job | state | revolutions | grains lost | recoveries | of them pinches | deepest overlap / minor semi-axis | wall time per revolution |"
  echo "|---|---|---|---|---|---|---|---|---|"
  while read -r label id; do
    local state json pinches
    json=$(c --json show "$id")
    state=$(printf '%s\n' "$json" | grep -o '"state": *"JOB_STATE_[A-Z]*' | head -1 | sed 's/.*JOB_STATE_//' | tr 'A-Z' 'a-z')
    # A pinch's finer stretch is listed with the reason "pinch: ...".
    pinches=$(printf '%s\n' "$json" | { grep -o '"reason": *"pinch: ' || true; } | wc -l)
    if ! c export "$id" --csv "$tmp/$id.csv" >/dev/null 2>&1; then
      echo "| $label | $id | ${state:-?} | 0 | - | - | - | - | - |"
      continue
    fi
    # index,revolution,sim_time_s,S,M,in_slab,lost,wall_time_s,recoveries,max_overlap
    awk -F, -v label="$label" -v id="$id" -v state="$state" -v pinches="$pinches" -v csv="$csv" '
      NR == 2 { wall0 = $8 }  # sample 0: the settled bed, after the fill
      NR > 1 { n++; rev = $2; lost = $7; wall = $8; rec = $9; if ($10 > peak) peak = $10 }
      END {
        per = rev > 0 ? (wall - wall0) / rev : 0
        printf "| %s | %s | %s | %.2f | %d | %d | %d | %.3f | %.0f s |\n", label, id, state, rev, lost, rec, pinches, peak, per
        if (csv != "") printf "%s,%s,%s,%g,%d,%d,%d,%d,%g,%g\n", label, id, state, rev, n, lost, rec, pinches, peak, per >> csv
      }' "$tmp/$id.csv"
  done <"$runs"
}

export_runs() {
  [[ -s "$runs" ]] || { echo "long_runs.sh: no runs listed in $runs (submit first)" >&2; exit 1; }
  mkdir -p "$out_dir"
  while read -r label id; do
    local file="$out_dir/$(printf '%s' "$label" | tr ':@' '-_').csv"
    if c export "$id" --csv "$file" >/dev/null 2>&1 && [[ $(wc -l <"$file") -gt 1 ]]; then
      echo "$label: job $id, $(($(wc -l <"$file") - 1)) samples -> $file"
    else
      rm -f "$file"
      echo "$label: job $id has no samples yet"
    fi
  done <"$runs"
}

case "$cmd" in
  export) export_runs ;;
  *) "$cmd" ;;
esac
