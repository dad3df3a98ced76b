#!/bin/bash
# Runs after every task of render-array.sbatch succeeded (--dependency=afterok:JOBID): checks
# that the output of every frame of FRAMES is there and non-empty. The argument is a printf
# pattern of one output, e.g. out/seq_%04d_qs8x6a0.75.png.
#SBATCH --job-name=epivol-collect
#SBATCH --open-mode=append
#SBATCH --output=logs/collect_%j.out
set -euo pipefail
: "${FRAMES:?set FRAMES=first:last}"
pattern=${1:?usage: collect.sbatch OUTPUT_PRINTF_PATTERN}
missing=0
for f in $(seq "${FRAMES%%:*}" "${FRAMES##*:}"); do
  out=$(printf "$pattern" "$f")
  [ -s "$out" ] || { echo "missing: $out"; missing=$((missing + 1)); }
done
[ "$missing" -eq 0 ] || { echo "$missing frames missing"; exit 1; }
echo "all frames of $FRAMES present"
