#!/usr/bin/env bash
# A one-node Slurm on this machine (slurmctld and slurmd on localhost, this host's CPUs),
# for `make test-slurm`. Everything lives in one state directory; /etc is not touched.
#
#   scripts/slurm/local-cluster.sh install        Debian's slurm-wlm and munge, if missing (root)
#   scripts/slurm/local-cluster.sh start DIR      munged, slurmctld, slurmd; prints the env to use
#   scripts/slurm/local-cluster.sh stop DIR       stop the three daemons started in DIR
#
# After `start`, point the Slurm clients at the cluster with: export SLURM_CONF=DIR/slurm.conf
set -euo pipefail

usage() { echo "usage: $0 install | start DIR | stop DIR" >&2; exit 2; }

install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
     command -v sbatch >/dev/null && command -v munged >/dev/null; then
    return
  fi
  if [[ $(id -u) -ne 0 ]]; then
    echo "local-cluster: slurm-wlm and munge are missing and installing them needs root" >&2
    exit 1
  fi
  echo "local-cluster: installing slurm-wlm and munge (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # Without the recommended plugin set (databases, GPUs, …): about a third of the download.
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
}

# The pid in FILE, if that process is alive.
alive() { [[ -f $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

# Wait up to 30 s for COMMAND to succeed; on timeout show LOG and fail.
wait_for() {
  local what=$1 log=$2; shift 2
  for _ in $(seq 60); do
    if "$@" >/dev/null 2>&1; then return; fi
    sleep 0.5
  done
  echo "local-cluster: $what did not come up; last lines of $log:" >&2
  tail -20 "$log" >&2 || true
  exit 1
}

start() {
  local dir
  dir=$(mkdir -p "$1" && cd "$1" && pwd)
  local node cpus mem
  node=$(hostname -s)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
  mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
  chmod 700 "$dir/munge"
  # A key of its own: the cluster trusts only processes that can read this directory.
  if [[ ! -s $dir/munge/munge.key ]]; then
    head -c 1024 /dev/urandom > "$dir/munge/munge.key"
    chmod 400 "$dir/munge/munge.key"
  fi
  if ! alive "$dir/munge/munged.pid"; then
    # --force: munged refuses to run as root otherwise (a throw-away local cluster).
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
      --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
      --seed-file="$dir/munge/munged.seed"
  fi
  wait_for munged "$dir/log/munged.log" munge --socket="$dir/munge/munge.socket" -n
  cat > "$dir/slurm.conf" <<CONF
# Written by scripts/slurm/local-cluster.sh: one node ($node, $cpus CPUs), no cgroups.
ClusterName=mpclocal
SlurmctldHost=$node(127.0.0.1)
SlurmUser=$(id -un)
SlurmdUser=root
SlurmctldPort=${SLURMCTLD_PORT:-6817}
SlurmdPort=${SLURMD_PORT:-6818}
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
# Seconds, not the default minute, between scheduling passes: a chain of short dependent
# jobs otherwise waits for each pass.
SchedulerParameters=sched_interval=1,bf_interval=1
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SlurmdTimeout=60
MinJobAge=600
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF=$dir/slurm.conf
  alive "$dir/slurmctld.pid" || slurmctld -c
  wait_for slurmctld "$dir/log/slurmctld.log" scontrol ping
  alive "$dir/slurmd.pid" || slurmd
  wait_for slurmd "$dir/log/slurmd.log" bash -c \
    "sinfo -h -N -o '%T' | grep -qE '^(idle|mixed|allocated)'"
  echo "export SLURM_CONF=$dir/slurm.conf"
}

stop() {
  local dir=$1
  for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
    if alive "$pidfile"; then
      local pid
      pid=$(cat "$pidfile")
      kill "$pid"
      for _ in $(seq 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
    fi
  done
}

case ${1:-} in
  install) install ;;
  start) [[ $# -eq 2 ]] || usage; start "$2" ;;
  stop) [[ $# -eq 2 ]] || usage; stop "$2" ;;
  *) usage ;;
esac
