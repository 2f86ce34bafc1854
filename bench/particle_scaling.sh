#!/usr/bin/env bash
# How throughput holds up with particle count: runs engine_throughput on
# the reference bed and on K copies of it end to end (a tank K times as
# long), in turn, round after round, over the same steps, and prints per
# model the median particle-steps/s of each and the median over the rounds
# of their ratio (each round's two runs back to back, so that a busy spell
# of the shared host falls on both alike; which goes first alternates),
# with the lowest and highest. --cpu N runs them all on CPU N (taskset):
# the host's neighbours have been seen to load one core at a time, and a
# round's two runs on different cores then differ by as much as 25%.
#
#   bench/particle_scaling.sh [--rounds N] [--tile K] [--bin PATH] [--cpu N] -- ENGINE_THROUGHPUT_ARGS
#
# e.g. bench/particle_scaling.sh --rounds 8 -- --particles 5000 --steps 100 \
#        --repeats 5 --threads 1 --bed-dir /tmp/beds --models multisphere:5,sphere
# (the target, docs/design.md, Tolerances: the ratio at --tile 10, 50,000
# grains, >= 0.85; figures in docs/performance.md).
set -euo pipefail

rounds=6
tile=10
bin="$(dirname "$0")/../build/bench/engine_throughput"
cpu=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds)
      rounds="$2"
      shift 2
      ;;
    --tile)
      tile="$2"
      shift 2
      ;;
    --bin)
      bin="$2"
      shift 2
      ;;
    --cpu)
      cpu="$2"
      shift 2
      ;;
    --)
      shift
      break
      ;;
    -h | --help)
      sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'
      exit 0
      ;;
    *)
      echo "particle_scaling.sh: unknown argument '$1' (see --help)" >&2
      exit 2
      ;;
  esac
done
for v in rounds tile; do
  if ! [[ "${!v}" =~ ^[1-9][0-9]*$ ]]; then
    echo "particle_scaling.sh: --$v must be a positive integer, got '${!v}'" >&2
    exit 2
  fi
done
if [[ "$tile" -lt 2 ]]; then
  echo "particle_scaling.sh: --tile must be at least 2, got '$tile'" >&2
  exit 2
fi
pin=()
if [[ -n "$cpu" ]]; then
  if ! [[ "$cpu" =~ ^[0-9]+$ ]] || [[ "$cpu" -ge $(nproc) ]]; then
    echo "particle_scaling.sh: --cpu must be a CPU number below $(nproc), got '$cpu'" >&2
    exit 2
  fi
  command -v taskset >/dev/null || {
    echo "particle_scaling.sh: --cpu needs taskset (util-linux)" >&2
    exit 2
  }
  pin=(taskset -c "$cpu")
fi
[[ -x "$bin" ]] || {
  echo "particle_scaling.sh: not an executable: $bin (build it, or give --bin)" >&2
  exit 2
}

results=$(mktemp)
trap 'rm -f "$results"' EXIT
run() {  # run ARGS...: engine_throughput's table, or the script stops naming the run
  local out
  if ! out=$("${pin[@]}" "$bin" "$@" 2>/dev/null); then
    echo "particle_scaling.sh: $bin failed (run it alone to see why): $*" >&2
    exit 1
  fi
  printf '%s\n' "$out"
}
small() { run "$@" | awk -v r="$r" '!/^#/ && $1 != "model" {print r, "small", $1, $2, $5}' >>"$results"; }
large() { run "$@" --tile "$tile" | awk -v r="$r" '!/^#/ && $1 != "model" {print r, "large", $1, $2, $5}' >>"$results"; }
for ((r = 1; r <= rounds; ++r)); do
  if ((r % 2)); then
    small "$@"
    large "$@"
  else
    large "$@"
    small "$@"
  fi
  awk -v r="$r" -v n="$rounds" '$1 == r && $2 == "small" {s[$3] = $5} $1 == r && $2 == "large" {l[$3] = $5}
    END {printf "round %d of %d:", r, n; for (m in s) if (m in l) printf " %s %.3f", m, l[m] / s[m]; printf "\n"}' \
    "$results" >&2
done

printf '%-15s %8s %14s %8s %14s %8s %8s %8s\n' model grains particle-st/s grains particle-st/s ratio lowest highest
for model in $(awk '{print $3}' "$results" | sort -u); do
  awk -v m="$model" '
    function median(a, n,   i, j, t) {
      for (i = 2; i <= n; ++i) for (j = i; j > 1 && a[j - 1] > a[j]; --j) { t = a[j]; a[j] = a[j - 1]; a[j - 1] = t }
      return (n % 2) ? a[(n + 1) / 2] : 0.5 * (a[n / 2] + a[n / 2 + 1])
    }
    $3 == m && $2 == "small" { s[$1] = $5; gs = $4 }
    $3 == m && $2 == "large" { l[$1] = $5; gl = $4 }
    END {
      n = 0
      for (r in s) if (r in l) { ++n; a[n] = s[r]; b[n] = l[r]; q[n] = l[r] / s[r] }
      lo = hi = q[1]
      for (i = 2; i <= n; ++i) { if (q[i] < lo) lo = q[i]; if (q[i] > hi) hi = q[i] }
      printf "%-15s %8d %14.3g %8d %14.3g %8.3f %8.3f %8.3f\n", m, gs, median(a, n), gl, median(b, n), median(q, n), lo, hi
    }' "$results"
done
