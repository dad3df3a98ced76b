#!/usr/bin/env bash
# End-to-end: a real single-node Slurm on localhost (munged, slurmctld, slurmd started directly,
# no systemd) runs the job `epivol farm slurm` writes: a 4-task array, each task a view range,
# then the assemble job after all tasks succeed (--dependency=afterok). The assembled quilt must
# be byte-identical to one process rendering the same quilt.
# Usage: slurm_e2e.sh EPIVOL_BINARY. Exit 77 (ctest SKIP) only when Slurm or munge is not
# installed or we are not root (slurmd needs root); every other problem fails.
set -uo pipefail
EPIVOL=${1:?usage: slurm_e2e.sh path/to/epivol}
EPIVOL=$(readlink -f "$EPIVOL")
for b in munged slurmctld slurmd sbatch squeue sinfo scancel; do
  if ! command -v "$b" >/dev/null; then
    echo "SKIPPED: '$b' not found: install Debian's slurm-wlm and munge (scripts/install-deps.sh)"
    exit 77
  fi
done
if [ "$(id -u)" -ne 0 ]; then
  echo "SKIPPED: slurmd must run as root for this test (uid $(id -u))"
  exit 77
fi

T=$(mktemp -d /tmp/epivol-slurm.XXXXXX)
chmod 755 "$T"
JOBIDS=()
cleanup() {
  local rc=$?
  # Cancel our jobs first so no task outlives the daemons, then stop each daemon by its pid file.
  for j in "${JOBIDS[@]}"; do scancel "$j" >/dev/null 2>&1; done
  for f in slurmd slurmctld munged; do
    if [ -s "$T/$f.pid" ]; then
      pid=$(cat "$T/$f.pid")
      kill "$pid" 2>/dev/null
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null
    fi
  done
  if [ "$rc" -ne 0 ]; then
    echo "--- logs ($T) ---"
    for l in "$T"/*.log "$T"/job/logs/*; do [ -f "$l" ] && { echo "== $l"; tail -n 30 "$l"; }; done
  else
    rm -rf "$T"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
fail() { echo "FAIL: $*"; exit 1; }

# Ports from the pid so parallel runs on one machine do not collide.
base=$((20000 + ($$ % 20000)))
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF=$T/slurm.conf
mkdir -p "$T/state" "$T/spool"
head -c 1024 /dev/urandom > "$T/munge.key"
chmod 400 "$T/munge.key"
cat > "$SLURM_CONF" <<CONF
ClusterName=epivoltest
SlurmctldHost=$host
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$T/munge.socket
CredType=cred/munge
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SlurmctldTimeout=30
SlurmdTimeout=30
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

munged --force --socket="$T/munge.socket" --key-file="$T/munge.key" --pid-file="$T/munged.pid" \
  --log-file="$T/munged.log" --seed-file="$T/munge.seed" || fail "munged did not start"
slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start"
ready=0
for _ in $(seq 60); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE '^idle'; then ready=1; break; fi
  sleep 0.5
done
[ "$ready" = 1 ] || fail "the node did not come up idle in 30 s: $(sinfo 2>&1)"
echo "slurm up: $(sinfo -h -o '%P %D %T %c' 2>&1)"

# Small on purpose: 8 views of 64x48, dual (epipolar) pipeline, so each task is a second or two.
render_args=(--scene builtin:atrium --detail 0 --views 8 --size 64x48 --pipeline dual --quiet)
mkdir -p "$T/out" "$T/ref"
"$EPIVOL" farm slurm --out "$T/job" --tasks 4 --split views --epivol "$EPIVOL" -- \
  "${render_args[@]}" --quilt "$T/out/atrium.png" > "$T/farm.txt" || fail "epivol farm slurm failed"
cat "$T/farm.txt"
cd "$T"
jid=$(sbatch --parsable "$T/job/render.sbatch") || fail "sbatch render.sbatch"
jid=${jid%%;*}
JOBIDS+=("$jid")
ajid=$(sbatch --parsable --dependency=afterok:"$jid" "$T/job/assemble.sbatch") || fail "sbatch assemble"
ajid=${ajid%%;*}
JOBIDS+=("$ajid")
echo "submitted array $jid, assemble $ajid"

done_=0
for _ in $(seq 240); do
  if [ -z "$(squeue -h -j "$jid,$ajid" 2>/dev/null)" ]; then done_=1; break; fi
  # A failed array task leaves the afterok job pending for ever: fail now, not at the timeout.
  if squeue -h -j "$ajid" -o '%r' 2>/dev/null | grep -q DependencyNeverSatisfied; then
    fail "an array task failed, so the assemble job can never run"
  fi
  sleep 0.5
done
[ "$done_" = 1 ] || fail "jobs still queued or running after 120 s: $(squeue 2>&1)"

"$EPIVOL" render "${render_args[@]}" --quilt "$T/ref/atrium.png" || fail "single-process render failed"
ref=$(ls "$T"/ref/atrium_qs*.png) || fail "no reference quilt"
got=$T/out/$(basename "$ref")
[ -f "$got" ] || fail "the assemble job wrote no $got (out: $(ls "$T/out"))"
ntasks=$(ls "$T/job/logs" | grep -c '^render_')
[ "$ntasks" = 4 ] || fail "expected 4 array task logs, found $ntasks"
cmp "$ref" "$got" || fail "assembled quilt differs from the single-process quilt"
echo "ok: view split, 4-task array + assemble = single-process quilt ($(stat -c %s "$got") bytes)"

# The frame split: a 6-frame camera path over 4 tasks (ranges of 2, 2, 1, 1 frames), then the
# collect job that checks every frame; each quilt must equal the single-process sequence's.
cat > "$T/path.json" <<'JSON'
{"keyframes": [{"frame": 0, "camera": [-1.5, 2, 6], "target": [0, 1.5, 0]},
               {"frame": 5, "camera": [1.5, 2.5, 5], "target": [0, 1, 0], "focus": 6}]}
JSON
seq_args=(--scene builtin:atrium --detail 0 --views 8 --size 64x48 --pipeline dual --quiet --sequence "$T/path.json")
"$EPIVOL" farm slurm --out "$T/job2" --tasks 4 --split frames --epivol "$EPIVOL" -- \
  "${seq_args[@]}" --quilt "$T/out2/seq.png" > "$T/farm2.txt" || fail "epivol farm slurm --split frames failed"
jid=$(sbatch --parsable "$T/job2/render.sbatch") || fail "sbatch job2/render.sbatch"
jid=${jid%%;*}
JOBIDS+=("$jid")
ajid=$(sbatch --parsable --dependency=afterok:"$jid" "$T/job2/assemble.sbatch") || fail "sbatch collect"
ajid=${ajid%%;*}
JOBIDS+=("$ajid")
done_=0
for _ in $(seq 240); do
  if [ -z "$(squeue -h -j "$jid,$ajid" 2>/dev/null)" ]; then done_=1; break; fi
  if squeue -h -j "$ajid" -o '%r' 2>/dev/null | grep -q DependencyNeverSatisfied; then
    fail "a frame-split task failed, so the collect job can never run"
  fi
  sleep 0.5
done
[ "$done_" = 1 ] || fail "frame-split jobs still queued or running after 120 s"
grep -q "all 6 outputs present" "$T"/job2/logs/collect_*.out || fail "the collect job did not find all 6 frames"
"$EPIVOL" render "${seq_args[@]}" --quilt "$T/ref2/seq.png" || fail "single-process sequence failed"
n=0
for ref in "$T"/ref2/seq_*.png; do
  cmp "$ref" "$T/out2/$(basename "$ref")" || fail "frame quilt $(basename "$ref") differs"
  n=$((n + 1))
done
[ "$n" = 6 ] || fail "expected 6 reference frames, found $n"
echo "PASS: view split (4 tasks + assemble) and frame split (4 tasks + collect) byte-identical to one process"
