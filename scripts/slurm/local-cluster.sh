#!/usr/bin/env bash
# Start a one-node Slurm cluster on this machine (Debian's slurm-wlm and munge, installed if
# missing): munged, slurmctld and slurmd with scripts/slurm/slurm.conf.in. Needs root. Waits
# (bounded) until the node takes jobs; fails otherwise, printing the daemons' logs.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  apt-get update -q
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge
fi
host="$(hostname -s)"
cpus="$(nproc)"
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
sed -e "s/@HOST@/$host/g" -e "s/@CPUS@/$cpus/g" "$here/slurm.conf.in" > /etc/slurm/slurm.conf
# munge: a key (the package makes one; make one if not), then the daemon as its user.
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 0700 /etc/munge
chmod 0400 /etc/munge/munge.key
pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged
munge -n | unmunge >/dev/null
pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld
pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
for _ in $(seq 1 60); do
  state="$(sinfo -h -n "$host" -o %t 2>/dev/null || true)"
  case "$state" in
    idle|mix|alloc) echo "slurm: node $host is $state"; exit 0 ;;
  esac
  sleep 1
done
echo "slurm: node $host did not come up (state: ${state:-none})"
tail -n 30 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log || true
exit 1
