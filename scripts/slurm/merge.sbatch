#!/usr/bin/env bash
# The table from the checkpoints of every part, once the last stage's array is done.
#   sbatch merge.sbatch MPC_COMPILE SPEC WORK_DIR OUTPUT [merge options]
#SBATCH --job-name=mpc-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
bin=$1 spec=$2 work=$3 output=$4
shift 4
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "$bin" merge "$spec" --work-dir "$work" -o "$output" "$@"
