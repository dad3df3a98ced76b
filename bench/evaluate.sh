#!/usr/bin/env bash
# The thesis's evaluation (chapter 4) on our scenes: every switch of the epipolar pipelines and
# the useful combinations, speed next to error and memory per output pixel, against `deferred`,
# in one interleaved bench run per scene. Tables: docs/BENCHMARKS.md; raw results under OUT.
#
#   bash bench/evaluate.sh [OUT]        (default out/evaluate; needs a built build/bin/epivol)
#
# Scenes: the atrium (columns, arches, railings), the pickets (thin interleaved occluders before
# a textured wall) and, when ../shared/scenes is there, DamagedHelmet (a textured real model).
# Runs under `chrt -f 20` when allowed, so that other work on the machine disturbs it less.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/evaluate}"
bin=build/bin/epivol
[ -x "$bin" ] || { echo "evaluate.sh: $bin missing: build first (bash scripts/build.sh)" >&2; exit 1; }
run=()
if chrt -f 20 true 2>/dev/null; then run=(chrt -f 20); fi

configs=(deferred multiview center dual
         dual/geometry dual/peel dual/single-pass dual/coalesce-off dual/layer-reduction-off
         dual/visibility-on dual/coverage=point dual/coverage=extent dual/resolve dual/resolve/coverage=point
         hierarchical hierarchical/coverage=point hierarchical/erosion hierarchical/holes=0.1
         hierarchical/holes=2 hierarchical/sources=4 hierarchical/sources=8)

scenes=(builtin:atrium@1 builtin:pickets@1)
helmet=../shared/scenes/DamagedHelmet/glTF/DamagedHelmet.gltf
[ -f "$helmet" ] && scenes+=("$helmet")

for scene in "${scenes[@]}"; do
  name=$(basename "${scene%%@*}" .gltf)
  name=${name#builtin:}
  "${run[@]}" "$bin" bench --quiet --scenes "$scene" --no-real-scenes --views 32 --sizes 256x256 \
    --frames 2 --rounds 2 --pipelines "${configs[@]}" --out "$out/$name"
  python3 scripts/bench-table.py "$out/$name/results.json"
  echo
done
