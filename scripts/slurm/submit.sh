#!/usr/bin/env bash
# Submit a build to Slurm: one job array per stage (N−1 first), each after the previous
# one succeeded (--dependency=afterok), then the merge job that writes the table.
#
#   scripts/slurm/submit.sh [--wait] SPEC WORK_DIR OUTPUT [sbatch options...]
#
# SPEC, WORK_DIR and OUTPUT must be on a file system every node sees. Environment:
#   MPC_COMPILE     the mpc-compile binary (default: target/release/mpc-compile)
#   CPUS_PER_PART   CPUs (threads) of each part's task (default 1)
#   PART_OPTIONS    extra run-part/merge options, e.g. "--no-row-screening" (same for both)
#   MAX_PARALLEL_PARTS  at most this many tasks of an array at once (sbatch --array=…%K)
# Prints the job ids; with --wait, waits for the merge job and exits with its status.
# Logs: WORK_DIR/logs/. See docs/cluster.md.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
wait=()
if [[ ${1:-} == --wait ]]; then wait=(--wait); shift; fi
if [[ $# -lt 3 ]]; then
  echo "usage: $0 [--wait] SPEC WORK_DIR OUTPUT [sbatch options...]" >&2
  exit 2
fi
abs() { local d; d=$(cd "$(dirname "$1")" && pwd) && echo "$d/$(basename "$1")"; }
spec=$(abs "$1")
mkdir -p "$2/logs"
work=$(cd "$2" && pwd)
output=$(abs "$3")
shift 3
bin=$(abs "${MPC_COMPILE:-target/release/mpc-compile}")
cpus=${CPUS_PER_PART:-1}
read -r -a part_options <<< "${PART_OPTIONS:-}"
command -v jq >/dev/null || { echo "submit.sh: needs jq (to read the plan)" >&2; exit 1; }

plan=$("$bin" plan "$spec" --work-dir "$work")
printf '%s\n' "$plan" > "$work/plan.json"
name=$(jq -r .name <<< "$plan")
dependency=()
# --kill-on-invalid-dep: a failed stage cancels everything after it (instead of leaving
# the later jobs pending forever), so --wait returns.
common=(--parsable --kill-on-invalid-dep=yes --cpus-per-task="$cpus" "$@")
while read -r stage parts; do
  job=$(sbatch "${common[@]}" "${dependency[@]}" --job-name="$name-stage$stage" \
    --array="0-$((parts - 1))${MAX_PARALLEL_PARTS:+%$MAX_PARALLEL_PARTS}" --output="$work/logs/stage$stage-part%a.out" \
    "$here/part.sbatch" "$bin" "$spec" "$work" "$stage" "${part_options[@]}")
  echo "stage $stage: job array $job, parts 0-$((parts - 1))"
  dependency=(--dependency="afterok:$job")
done < <(jq -r '.stages[] | "\(.stage) \(.parts | length)"' <<< "$plan")
set +e
job=$(sbatch "${common[@]}" "${dependency[@]}" "${wait[@]}" --job-name="$name-merge" \
  --output="$work/logs/merge.out" \
  "$here/merge.sbatch" "$bin" "$spec" "$work" "$output" "${part_options[@]}")
status=$?
set -e
echo "merge: job ${job%%;*} -> $output"
exit $status
