#!/usr/bin/env bash
# The README's test command: installs what is missing (deploy/setup.sh),
# builds and runs the whole suite in two configurations:
#   1. Release, warnings as errors: every test (unit, physics, slow, e2e);
#   2. Debug at -O1 with AddressSanitizer + UndefinedBehaviorSanitizer and
#      assertions on: every test labelled unit or physics, the service's
#      (daemon, job manager, leases, store, client) with the DEM core's;
#      not those labelled slow (the long settling runs need Release speed),
#      e2e (processes started and timed as a user would) or slurm.
# Usage: deploy/test.sh [--no-sanitize]   (build trees: build-ci/, build-asan/)
set -euo pipefail
cd "$(dirname "$0")/.."

sanitize=1
for a in "$@"; do
  case "$a" in
    --no-sanitize) sanitize=0 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown argument $a" >&2; exit 2 ;;
  esac
done

./deploy/setup.sh
jobs=$(nproc)

echo "== Release build (warnings as errors) =="
cmake -S . -B build-ci -G Ninja -DCMAKE_BUILD_TYPE=Release -DUSTIR_WERROR=ON
cmake --build build-ci -j"$jobs"
ctest --test-dir build-ci --output-on-failure -j"$jobs" --timeout 900

if [ "$sanitize" = 1 ]; then
  echo "== Debug -O1 build with ASan + UBSan =="
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
    -DUSTIR_SANITIZE=ON -DUSTIR_WERROR=ON -DUSTIR_BUILD_SERVICE=ON -DUSTIR_BUILD_BENCH=OFF
  cmake --build build-asan -j"$jobs"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs" -LE 'slow|e2e|slurm' --timeout 900
fi
echo "== all tests passed =="
