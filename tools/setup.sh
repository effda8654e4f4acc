#!/bin/bash
# Installs tamp's build dependencies (Debian 12 packages), builds it in Release, and runs the
# main job (configs/default.toml -> default.h5) unless --no-run is given.
set -euo pipefail
cd "$(dirname "$0")/.."
export DEBIAN_FRONTEND=noninteractive
SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends $(cat tools/debian-packages.txt) >/dev/null
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAMP_MPI=ON ${TAMP_CMAKE_ARGS:-}
cmake --build build -j"$(nproc)"
if [ "${1:-}" != "--no-run" ]; then
  build/tamp run configs/default.toml -o default.h5
fi
