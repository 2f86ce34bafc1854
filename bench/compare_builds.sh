#!/usr/bin/env bash
# Compares two or more engine_throughput binaries on a noisy shared host:
# runs them in turn, round after round, so that a busy spell of the host
# falls on all of them alike, and prints per binary and model the median
# steps/s over the rounds, with the lowest and highest.
#
#   bench/compare_builds.sh [--rounds N] BIN_A BIN_B [...] -- ENGINE_THROUGHPUT_ARGS
#
# e.g. bench/compare_builds.sh --rounds 8 /tmp/base/bench/engine_throughput \
#        build/bench/engine_throughput -- --particles 5000 --steps 300 \
#        --repeats 3 --threads 1 --bed-dir /tmp/beds --models multisphere:5
set -euo pipefail

rounds=6
bins=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds)
      rounds="$2"
      shift 2
      ;;
    --)
      shift
      break
      ;;
    -h | --help)
      sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'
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

results=$(mktemp)
trap 'rm -f "$results"' EXIT
for ((r = 1; r <= rounds; ++r)); do
  for k in "${!bins[@]}"; do
    # The table's rows: model, grains, dt, steps/s, ...
    if ! out=$("${bins[$k]}" "$@" 2>/dev/null); then
      echo "compare_builds.sh: ${bins[$k]} failed in round $r (run it alone to see why)" >&2
      exit 1
    fi
    printf '%s\n' "$out" | awk -v k="$k" '!/^#/ && $1 != "model" {print k, $1, $4}' >>"$results"
  done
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
