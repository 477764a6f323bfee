#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for the Slurm test of `rpfc ... --slurm`:
# installs Debian's slurm-wlm and munge if missing, writes a munge key (if none) and
# /etc/slurm/slurm.conf (this machine's CPUs and memory as the one node; no cgroups:
# proctrack/linuxproc, task/none; no accounting), starts munged, slurmctld and slurmd,
# and waits until `sinfo` shows the node idle. Idempotent: a running cluster is left as
# it is. Needs root.
set -euo pipefail

log() { echo "slurm-up: $*" >&2; }

if sinfo -h -N -o '%T' 2>/dev/null | grep -qx 'idle'; then
  log "the node is up and idle"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  log "needs root (to install and start munged, slurmctld and slurmd)"
  exit 1
fi

if ! command -v sbatch >/dev/null 2>&1 || ! command -v slurmctld >/dev/null 2>&1 \
  || ! command -v slurmd >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  log "installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

# munge: a key, its directories, the daemon (as the munge user)
install -d -o munge -g munge -m 0700 /etc/munge /var/log/munge
install -d -o munge -g munge -m 0711 /var/lib/munge
install -d -o munge -g munge -m 0755 /run/munge
if [ ! -s /etc/munge/munge.key ]; then
  log "writing a munge key"
  dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  log "starting munged"
  runuser -u munge -- /usr/sbin/munged
  for _ in $(seq 50); do
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break
    sleep 0.1
  done
fi

# slurm.conf: this machine as the one node (slurmd -C: its CPUs, cores, memory)
host=$(hostname -s)
node=$(slurmd -C | head -1)
case "$node" in
  NodeName=*) ;;
  *) log "slurmd -C gave no node line: $node"; exit 1 ;;
esac
install -d -o slurm -g slurm -m 0755 /var/lib/slurm /var/lib/slurm/slurmctld /var/lib/slurm/slurmd /var/log/slurm /run/slurm
mkdir -p /etc/slurm
conf=$(cat <<EOF
# written by rpfc's .ci/slurm-up.sh: a single-node cluster, no cgroups, no accounting
ClusterName=rpfc-ci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/lib/slurm/slurmctld
SlurmdSpoolDir=/var/lib/slurm/slurmd
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmdTimeout=300
MinJobAge=300
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
)
if [ ! -f /etc/slurm/slurm.conf ] || [ "$(cat /etc/slurm/slurm.conf)" != "$conf" ]; then
  log "writing /etc/slurm/slurm.conf"
  printf '%s\n' "$conf" > /etc/slurm/slurm.conf
fi

if ! scontrol ping 2>/dev/null | grep -q 'is UP'; then
  log "starting slurmctld"
  /usr/sbin/slurmctld
fi
for _ in $(seq 100); do
  scontrol ping 2>/dev/null | grep -q 'is UP' && break
  sleep 0.2
done
if [ ! -s /run/slurm/slurmd.pid ] || ! kill -0 "$(cat /run/slurm/slurmd.pid)" 2>/dev/null; then
  log "starting slurmd"
  /usr/sbin/slurmd
fi

# wait for the node to be idle (resume it once if it came up down or drained)
for i in $(seq 120); do
  state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
  case "$state" in
    idle) log "node $host is idle"; sinfo >&2; exit 0 ;;
    down*|drain*|fail*) [ "$i" -eq 10 ] && scontrol update nodename="$host" state=resume 2>/dev/null || true ;;
  esac
  sleep 0.5
done
log "the node did not become idle (state: ${state:-none}); see /var/log/slurm/"
sinfo >&2 || true
tail -20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
exit 1
