#!/usr/bin/env bash
# Makes the built Python client importable by Debian's python3 without
# PYTHONPATH: writes ustir.pth, naming the build's python/ directory, into
# its site-packages under /usr/local. Run after a build; run again after
# moving the checkout.
#   deploy/install-python.sh [BUILD_DIR]   (default: build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
dir="$(pwd)/$build/python"
[ -f "$dir/ustir/__init__.py" ] || { echo "install-python: no package in $dir; build the ustir_python target first" >&2; exit 1; }
python=/usr/bin/python3
[ -x "$python" ] || python=python3
site=$("$python" -c 'import site; print(next(p for p in site.getsitepackages() if p.startswith("/usr/local/")))')
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO mkdir -p "$site"
echo "$dir" | $SUDO tee "$site/ustir.pth" > /dev/null
"$python" -c 'import ustir' && echo "install-python: 'import ustir' works for $python ($site/ustir.pth -> $dir)"
