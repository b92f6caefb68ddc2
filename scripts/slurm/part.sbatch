#!/usr/bin/env bash
# One part of one stage of a build: a task of the stage's job array (the task id is the part).
#   sbatch --array=0-(P-1) part.sbatch MPC_COMPILE SPEC WORK_DIR STAGE [run-part options]
# submit.sh writes these calls; see docs/cluster.md.
#SBATCH --job-name=mpc-part
#SBATCH --cpus-per-task=1
set -euo pipefail
bin=$1 spec=$2 work=$3 stage=$4
shift 4
# The exploration's threads: what Slurm gave this task, not the node's cores.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "$bin" run-part "$spec" --work-dir "$work" --stage "$stage" \
  --part "${SLURM_ARRAY_TASK_ID:?run as a job array task}" "$@"
