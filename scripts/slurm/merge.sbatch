#!/usr/bin/env bash
# The merge after a sweep's array job (queued by scripts/slurm/submit.sh with
# --dependency=afterok): every task's shard into BASE/merged/, byte for byte the unsharded
# sweep. Refuses missing or repeated runs.
#   sbatch --dependency=afterok:ARRAY_JOB scripts/slurm/merge.sbatch BASE [CATOA_BINARY]
#SBATCH --job-name=catoa-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=catoa-merge-%j.out
set -euo pipefail
base="$1"
catoa="${2:-catoa}"
echo "merge job $SLURM_JOB_ID: $(ls -d "$base"/shards/task-* | wc -l) shards"
exec "$catoa" sweep merge --out "$base/merged" "$base"/shards/task-*
