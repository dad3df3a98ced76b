#!/bin/bash
# A hand-editable Slurm job array for an Epivol sequence: task i of the array renders the i-th of
# TASKS contiguous frame ranges of FRAMES (first:last) with --resume, so a requeued or repeated
# task redoes only frames whose outputs are missing or incomplete. `epivol farm slurm` writes
# the same job, with the ranges and a collect job, for a given render; use this file when you
# want to adapt the #SBATCH lines by hand.
#   mkdir -p logs
#   jid=$(sbatch --parsable --array=0-3 --export=ALL,FRAMES=0:119,TASKS=4 \
#         deploy/slurm/render-array.sbatch --sequence path.json --quilt out/seq.png)
#   sbatch --dependency=afterok:${jid%%;*} --export=ALL,FRAMES=0:119 \
#         deploy/slurm/collect.sbatch out/seq_%04d_qs8x6a0.75.png
# Add --gres=gpu:1 (below or on the sbatch line) where the nodes have GPUs.
#SBATCH --job-name=epivol
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=logs/render_%A_%a.out
set -euo pipefail
: "${FRAMES:?set FRAMES=first:last}"
TASKS=${TASKS:-${SLURM_ARRAY_TASK_COUNT:?set TASKS}}
first=${FRAMES%%:*}
last=${FRAMES##*:}
n=$((last - first + 1))
i=${SLURM_ARRAY_TASK_ID:?run as a job array}
size=$((n / TASKS))
extra=$((n % TASKS))
a=$((first + i * size + (i < extra ? i : extra)))
b=$((a + size - 1 + (i < extra ? 1 : 0)))
if [ "$b" -lt "$a" ]; then echo "task $i: no frames (more tasks than frames)"; exit 0; fi
echo "task $i on $(hostname): frames $a:$b (restart ${SLURM_RESTART_COUNT:-0})"
exec "${EPIVOL:-epivol}" render "$@" --frame-range "$a:$b" --resume
