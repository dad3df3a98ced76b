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
# Another apt (unattended-upgrades, a second build) may hold the package locks: wait for them,
# up to EPIVOL_APT_LOCK_TIMEOUT seconds (default 600), instead of failing at once. dpkg's lock is
# waited for by apt itself (DPkg::Lock::Timeout); apt-get update's lists lock is not covered by
# that option, so update is retried while its error is the lock's.
lock_timeout=${EPIVOL_APT_LOCK_TIMEOUT:-600}
deadline=$((SECONDS + lock_timeout))
until out=$(apt-get -o DPkg::Lock::Timeout="$lock_timeout" update -q 2>&1); do
  if ! grep -q "Could not get lock" <<<"$out" || [ "$SECONDS" -ge "$deadline" ]; then
    echo "$out" >&2
    echo "install-deps: apt-get update failed (waited $((SECONDS)) s for the package lock at most ${lock_timeout} s)" >&2
    exit 1
  fi
  echo "install-deps: another apt holds the package lists lock; waiting (up to ${lock_timeout} s)" >&2
  sleep 5
done
echo "$out" | tail -n 1
remaining=$((deadline - SECONDS))
[ "$remaining" -lt 60 ] && remaining=60
apt-get -o DPkg::Lock::Timeout="$remaining" install -y -q --no-install-recommends "${missing[@]}"
