#!/usr/bin/env bash
# Builds the protocol fuzzer (clang-14, libFuzzer + ASan + UBSan) in build-fuzz and runs it for
# N seconds (default 60) over a copy of the committed seed corpus, so CI never grows the corpus.
# New interesting inputs are thrown away with the temp dir; crashes land in build-fuzz/artifacts/.
#   scripts/fuzz-protocol.sh [seconds]
set -euo pipefail
seconds=${1:-60}
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build-fuzz

CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DEPIVOL_FUZZ=ON -DEPIVOL_TESTS=OFF \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" --target protocol_fuzzer -j"$(nproc)"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -r "$root/protocol/fuzz/corpus" "$work/corpus"
mkdir -p "$build/artifacts"
"$build/bin/protocol_fuzzer" -max_total_time="$seconds" -print_final_stats=1 \
  -dict="$root/protocol/fuzz/protocol.dict" -artifact_prefix="$build/artifacts/" \
  -timeout=10 "$work/corpus"
