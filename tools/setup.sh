#!/bin/bash
# Installs tamp's build dependencies (Debian 12 packages), builds it in Release, and runs the
# main job (configs/default.toml -> default.h5) unless --no-run is given. --offload also builds
# the OpenMP-offload variant in build-offload/ (gcc nvptx; the tests compare it with build/).
set -euo pipefail
cd "$(dirname "$0")/.."
export DEBIAN_FRONTEND=noninteractive
SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends $(cat tools/debian-packages.txt) >/dev/null
RUN=1 OFFLOAD=0
for a in "$@"; do
  case "$a" in
    --no-run) RUN=0 ;;
    --offload) OFFLOAD=1 ;;
    *) echo "setup.sh: unknown option '$a' (use --no-run, --offload)" >&2; exit 2 ;;
  esac
done
if [ "$OFFLOAD" = 1 ]; then
  cmake -S . -B build-offload -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAMP_OFFLOAD=ON \
    -DTAMP_TESTS=OFF -DTAMP_BENCH=OFF
  cmake --build build-offload -j"$(nproc)" --target tamp
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAMP_MPI=ON ${TAMP_CMAKE_ARGS:-}
cmake --build build -j"$(nproc)"
if [ "$RUN" = 1 ]; then
  build/tamp run configs/default.toml -o default.h5
fi
