#!/usr/bin/env bash
# Installs every system package ustir needs to build, test and run, from
# Debian 12's archive. Idempotent: packages already present are skipped, and
# apt is only touched when something is missing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libsqlite3-dev sqlite3
  libgtest-dev libgmock-dev
  libcli11-dev
  libcairo2-dev
  openssl
  python3 python3-grpcio python3-protobuf python3-numpy
  libcpp-httplib-dev
  chromium  # the live page's browser test, headless
  python3-yaml  # the Kubernetes manifests' structural test
  slurm-wlm munge  # the Slurm e2e test: a one-node Slurm started by the test itself
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
