#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: install, build, then render the embedded default
# scene (builtin:atrium, 48 views of 420x560 on the dual epipolar pipeline) into a Looking Glass
# quilt in out/, printing the timing. Extra arguments go to `epivol render`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p out
build/bin/epivol render --quilt out/atrium.png --report out/atrium_report.json "$@"
