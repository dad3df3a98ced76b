#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: install, build, run every test (unit, GL on
# llvmpipe, end-to-end daemon), then fuzz the protocol decoder briefly.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
(cd build && ctest --output-on-failure -j2 --timeout 300)
if [ -f scripts/fuzz-protocol.sh ]; then
  bash scripts/fuzz-protocol.sh "${EPIVOL_FUZZ_SECONDS:-30}"
fi
