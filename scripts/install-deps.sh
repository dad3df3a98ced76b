#!/usr/bin/env bash
# Installs every Debian 12 package Epivol builds, tests or benchmarks with. Idempotent; run as root.
set -euo pipefail
packages=(
  build-essential cmake pkg-config git
  libepoxy-dev libegl-dev libegl-mesa0 libgl1-mesa-dri libgles-dev
  libglm-dev libtinygltf-dev libstb-dev nlohmann-json3-dev
  libopenexr-dev openexr libimath-dev
  libzmq3-dev cppzmq-dev
  libcli11-dev libspdlog-dev libfmt-dev
  libgtest-dev googletest
  clang-14 libclang-rt-14-dev
  python3
  slurm-wlm munge python3-yaml
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages (${missing[*]}); run this script as root" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
