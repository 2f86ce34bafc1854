#!/usr/bin/env bash
# Compares two or more engine_throughput binaries on a noisy shared host:
# runs them in turn, round after round, so that a busy spell of the host
# falls on all of them alike, and prints per binary and model the median
# steps/s over the rounds, with the lowest and highest.
#
#   bench/compare_builds.sh [--rounds N] [--side-by-side] BIN_A BIN_B [...] -- ENGINE_THROUGHPUT_ARGS
#
# --side-by-side (two binaries, one-thread runs): each round runs A on
# CPU 0 and B on CPU 1 at once, then the other way round, and also prints
# the median over the rounds of the geometric mean of the two B/A. On a
# host whose neighbours load one core at a time (seen here: a run 25%
# slower on one core than the same run at once on the other), in turn
# leaves that on whichever binary drew the core, side by side cancels it.
# Both runs share the caches and memory, so the steps/s are lower than
# alone; use the ratio, and confirm a change to how memory is read
# (prefetching, layout, order) in turn as well: under the other run's
# load its gain may differ from its gain alone.
#
# e.g. bench/compare_builds.sh --rounds 8 /tmp/base/bench/engine_throughput \
#        build/bench/engine_throughput -- --particles 5000 --steps 300 \
#        --repeats 3 --threads 1 --bed-dir /tmp/beds --models multisphere:5
set -euo pipefail

rounds=6
side=0
bins=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds)
      rounds="$2"
      shift 2
      ;;
    --side-by-side)
      side=1
      shift
      ;;
    --)
      shift
      break
      ;;
    -h | --help)
      sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'
      exit 0
      ;;
    *)
      bins+=("$1")
      shift
      ;;
  esac
done
if [[ ${#bins[@]} -lt 2 ]]; then
  echo "compare_builds.sh: give at least two binaries before '--' (see --help)" >&2
  exit 2
fi
if ! [[ "$rounds" =~ ^[1-9][0-9]*$ ]]; then
  echo "compare_builds.sh: --rounds must be a positive integer, got '$rounds'" >&2
  exit 2
fi
for b in "${bins[@]}"; do
  [[ -x "$b" ]] || {
    echo "compare_builds.sh: not an executable: $b" >&2
    exit 2
  }
done
if [[ $side == 1 ]]; then
  if [[ ${#bins[@]} -ne 2 ]]; then
    echo "compare_builds.sh: --side-by-side compares exactly two binaries" >&2
    exit 2
  fi
  if ! command -v taskset >/dev/null || [[ $(nproc) -lt 2 ]]; then
    echo "compare_builds.sh: --side-by-side needs taskset and two CPUs" >&2
    exit 2
  fi
fi

results=$(mktemp)
outs=$(mktemp -d)
trap 'rm -rf "$results" "$outs"' EXIT
# The table's rows: model, grains, dt, steps/s, ...
rows() { awk -v k="$1" -v c="$2" '!/^#/ && $1 != "model" {print k, $1, $4, c}' "$3"; }
for ((r = 1; r <= rounds; ++r)); do
  if [[ $side == 1 ]]; then
    for c in 0 1; do
      taskset -c "$c" "${bins[0]}" "$@" >"$outs/a" 2>/dev/null &
      pa=$!
      taskset -c $((1 - c)) "${bins[1]}" "$@" >"$outs/b" 2>/dev/null &
      pb=$!
      ra=0 rb=0
      wait "$pa" || ra=$?
      wait "$pb" || rb=$?
      if [[ $ra != 0 || $rb != 0 ]]; then
        echo "compare_builds.sh: a run failed in round $r (run the binaries alone to see why)" >&2
        exit 1
      fi
      rows 0 "$c" "$outs/a" >>"$results"
      rows 1 $((1 - c)) "$outs/b" >>"$results"
      rows "$r" "$c" "$outs/a" >>"$outs/pa"
      rows "$r" "$c" "$outs/b" >>"$outs/pb"
    done
  else
    for k in "${!bins[@]}"; do
      if ! "${bins[$k]}" "$@" >"$outs/a" 2>/dev/null; then
        echo "compare_builds.sh: ${bins[$k]} failed in round $r (run it alone to see why)" >&2
        exit 1
      fi
      rows "$k" - "$outs/a" >>"$results"
    done
  fi
  echo "round $r of $rounds done" >&2
done

printf '%-4s %-15s %10s %10s %10s  %s\n' bin model median lowest highest path
for k in "${!bins[@]}"; do
  for model in $(awk -v k="$k" '$1 == k {print $2}' "$results" | sort -u); do
    awk -v k="$k" -v m="$model" '$1 == k && $2 == m {print $3}' "$results" | sort -g |
      awk -v k="$k" -v m="$model" -v path="${bins[$k]}" '
        {v[NR] = $1}
        END {
          med = (NR % 2) ? v[(NR + 1) / 2] : 0.5 * (v[NR / 2] + v[NR / 2 + 1]);
          printf "%-4s %-15s %10.1f %10.1f %10.1f  %s\n", k, m, med, v[1], v[NR], path
        }'
  done
done

if [[ $side == 1 ]]; then
  # Per round and model: sqrt((B/A with A on CPU 0) x (B/A with A on CPU 1)).
  printf '\n%-15s %10s %10s %10s  %s\n' model "B/A" lowest highest "(per round: B side by side with A, both ways)"
  paste -d' ' "$outs/pa" "$outs/pb" |
    awk '{key = $1 " " $2; q = $7 / $3; p[key] = (seen[key]++) ? p[key] * q : q}
         END {for (k in p) {split(k, f, " "); print f[2], sqrt(p[k])}}' | sort -k1,1 -k2,2g |
    awk '{m = $1; v[m, ++n[m]] = $2}
         END {
           for (m in n) {
             c = n[m];
             med = (c % 2) ? v[m, (c + 1) / 2] : 0.5 * (v[m, c / 2] + v[m, c / 2 + 1]);
             printf "%-15s %10.3f %10.3f %10.3f\n", m, med, v[m, 1], v[m, c]
           }
         }'
fi
