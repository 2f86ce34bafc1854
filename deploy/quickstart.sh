#!/usr/bin/env bash
# The README's first command: installs what is missing, builds (Release),
# starts ustird on a free loopback port with a database under out/, and
# runs a short default job, streaming its separation index per quarter
# revolution, then prints the stored run and its fit.
#
# The job is small so it finishes in a few minutes on a laptop: 500
# equal-volume spheres, 1 revolution at 30 rpm, time step 0.3 T_R. The
# reference study (5000 ellipsoids, 15 revolutions) is
#   ustir-client submit --rpm 30 --follow
# and takes hours: see docs/performance.md.
set -euo pipefail
cd "$(dirname "$0")/.."

./deploy/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DUSTIR_BUILD_TESTS=OFF -DUSTIR_BUILD_SERVICE=ON
cmake --build build -j"$(nproc)" --target ustird ustir-client ustir_python
./deploy/install-python.sh build   # python3 -c 'import ustir' from anywhere

mkdir -p out
port_file=$(mktemp)
./build/server/ustird --listen 127.0.0.1:0 --port-file "$port_file" --db out/quickstart.db \
  2> out/ustird.log &
daemon=$!
trap 'kill "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null; rm -f "$port_file"' EXIT
for _ in $(seq 100); do
  [ -s "$port_file" ] && break
  sleep 0.1
done
[ -s "$port_file" ] || { echo "ustird did not start; see out/ustird.log" >&2; exit 1; }
export USTIR_SERVER="127.0.0.1:$(cat "$port_file")"
echo "ustird is serving on $USTIR_SERVER (log: out/ustird.log, database: out/quickstart.db)"

client=./build/client/ustir-client
$client submit --rpm 30 --revs 1 --particles 500 --shape sphere --rayleigh-fraction 0.3 \
  --samples-per-rev 4 --follow
$client list
