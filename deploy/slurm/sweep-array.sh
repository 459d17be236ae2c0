#!/bin/bash
# The README's 80-point sweep (docs/studies.md, "Larger than one machine") as a SLURM array
# job: each array task runs one slice, `teleop sweep merge` joins them afterwards.
#   sbatch deploy/slurm/sweep-array.sh                   (from any directory)
#   sbatch --array=1-4 deploy/slurm/sweep-array.sh       (another number of slices)
# Environment (sbatch passes the submitting shell's on to the tasks):
#   TELEOP      the teleop executable; default: `teleop` on PATH (`cargo install --path
#               deploy --locked`, or TELEOP=$PWD/target/release/teleop after a cargo build)
#   TELEOP_OUT  where the slices go; default: $HOME/teleop-runs. Each task writes
#               $TELEOP_OUT/sweep-$SLURM_ARRAY_JOB_ID/shard-K (K = 1..N): a directory
#               every node can reach (a shared file system), or copy the slices back.
#SBATCH --job-name=teleop-sweep
#SBATCH --array=1-16
#SBATCH --cpus-per-task=8
#SBATCH --time=01:00:00
set -euo pipefail
TELEOP=${TELEOP:-$(command -v teleop || true)}
if [ -z "$TELEOP" ] || [ ! -x "$TELEOP" ]; then
  echo "teleop not found: put it on PATH (cargo install --path deploy --locked) or submit with TELEOP=/path/to/teleop" >&2
  exit 2
fi
OUT=${TELEOP_OUT:-$HOME/teleop-runs}/sweep-$SLURM_ARRAY_JOB_ID
# The slices are the array's: `--shard K/N` with N = $SLURM_ARRAY_TASK_COUNT and K counted
# from 1 at the array's first index, so any contiguous --array (1-N, 0-N) given to sbatch
# works without editing this file.
K=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1))
"$TELEOP" sweep \
  --grid controller.kind=acgt,ac,cac,pd \
  --grid channel.delay_ms=0,100,250,500,750 \
  --grid channel.loss_p=0,0.1,0.5,0.9 \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --shard "$K/$SLURM_ARRAY_TASK_COUNT" \
  --out "$OUT/shard-$K"
