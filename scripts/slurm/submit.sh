#!/usr/bin/env bash
# Submit a sweep to Slurm: an array job of N tasks (one shard each) and a merge job that runs
# when all of them succeeded. Prints both job ids; the result lands in BASE/merged/.
#   scripts/slurm/submit.sh SWEEP.toml N [BASE] [CATOA_BINARY]
# BASE defaults to results/sweeps/<sweep file stem>-slurm; the binary to `catoa` on PATH.
# Extra sbatch options go in SBATCH_* variables (e.g. SBATCH_PARTITION, SBATCH_TIMELIMIT).
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 SWEEP.toml N [BASE] [CATOA_BINARY]" >&2
  exit 2
fi
here="$(cd "$(dirname "$0")" && pwd)"
sweep="$(realpath "$1")"
n="$2"
case "$n" in ''|*[!0-9]*|0) echo "$0: N must be a whole number ≥ 1, got '$n'" >&2; exit 2 ;; esac
base="$(realpath -m "${3:-results/sweeps/$(basename "$sweep" .toml)-slurm}")"
catoa="${4:-$(command -v catoa || true)}"
if [ -z "$catoa" ] || [ ! -x "$catoa" ]; then
  echo "$0: no catoa binary (give its path as the 4th argument)" >&2
  exit 2
fi
catoa="$(realpath "$catoa")"
mkdir -p "$base"
array=$(sbatch --parsable --chdir="$base" --array="1-$n" "$here/sweep.sbatch" "$sweep" "$base" "$catoa")
merge=$(sbatch --parsable --chdir="$base" --dependency="afterok:$array" --kill-on-invalid-dep=yes "$here/merge.sbatch" "$base" "$catoa")
echo "submitted array job $array ($n tasks) and merge job $merge; result: $base/merged"
