#!/usr/bin/env bash
# One task of a sweep's job array: catoa reads its shard (task K of N) from Slurm's
# SLURM_ARRAY_TASK_* variables and runs that share into BASE/shards/task-K/. A requeued or
# resubmitted task resumes where it stopped (finished runs are stored as they end).
#   sbatch --array=1-N scripts/slurm/sweep.sbatch SWEEP.toml BASE [CATOA_BINARY]
# scripts/slurm/submit.sh does this and queues the merge after it.
#SBATCH --job-name=catoa-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=catoa-sweep-%A_%a.out
set -euo pipefail
sweep="$1"
base="$2"
catoa="${3:-catoa}"
mkdir -p "$base/shards"
echo "task $SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID on $(hostname) with $SLURM_CPUS_PER_TASK CPU(s)"
RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}" exec "$catoa" sweep "$sweep" --out "$base/shards/task-$SLURM_ARRAY_TASK_ID"
