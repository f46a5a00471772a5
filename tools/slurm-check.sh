#!/usr/bin/env bash
# Runs the sweep recipe of docs/reproducing.md on a real Slurm cluster: installs Debian's
# slurm-wlm and munge (as root), starts a one-node cluster on this machine (munged, slurmctld,
# slurmd, 2 CPUs), submits `phaserl reproduce table1 --quick` exactly as the guide's recipe
# does (the plan as a job array, the collect step chained after it with
# --dependency=afterok), waits for it, then runs the same sweep locally (xargs) and checks that
# the two tables are identical. Prints one line per step; exits non-zero on any difference.
#
# usage: tools/slurm-check.sh [PHASERL]   (default target/release/phaserl; run as root)
set -euo pipefail
cd "$(dirname "$0")/.."
exe=$(realpath "${1:-target/release/phaserl}")
work=$(mktemp -d /tmp/phaserl-slurm.XXXXXX)
host=$(hostname -s)

echo "== installing slurm-wlm and munge"
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge > /dev/null

echo "== starting a one-node cluster on $host"
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=phaserl-check
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
JobAcctGatherType=jobacct_gather/none
NodeName=$host CPUs=2 State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
[ -s /etc/munge/munge.key ] || mungekey -c
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge
chmod 400 /etc/munge/munge.key
pgrep -x munged > /dev/null || su -s /bin/sh munge -c /usr/sbin/munged
pgrep -x slurmctld > /dev/null || slurmctld
pgrep -x slurmd > /dev/null || slurmd
for _ in $(seq 30); do
  sinfo -h -o %T 2>/dev/null | grep -q idle && break
  sleep 1
done
sinfo

# The guide's recipe, with `phaserl` the binary under test and --quick on both commands.
echo "== the recipe, through sbatch"
mkdir -p "$work/bin"
ln -s "$exe" "$work/bin/phaserl"
cd "$work"
export PATH="$work/bin:$PATH"
start=$(date +%s)
phaserl reproduce table1 --quick --plan --out runs/t1 > plan.txt
one=$(sbatch --parsable --array=1-$(wc -l < plan.txt) --wrap 'sed -n "${SLURM_ARRAY_TASK_ID}p" plan.txt | sh')
sbatch --parsable --wait --dependency=afterok:$one --wrap 'phaserl reproduce table1 --quick --collect runs/t1 --results slurm-results' > collect.id
echo "slurm: $(wc -l < plan.txt) array tasks (job $one), then the collect job $(cat collect.id), $(( $(date +%s) - start )) s"
test -f slurm-results/table1.md

echo "== the same sweep, locally"
start=$(date +%s)
phaserl reproduce table1 --quick --plan --out local/t1 > local-plan.txt
xargs -d '\n' -P 2 -I CMD sh -c CMD < local-plan.txt > local.log 2>&1
phaserl reproduce table1 --quick --collect local/t1 --results local-results >> local.log
echo "local: $(( $(date +%s) - start )) s"

echo "== comparing"
# The tables name the folders they were collected from and into; everything else must match.
if diff <(sed "s#runs/t1#RUNS#g; s#slurm-results#RESULTS#g" slurm-results/table1.md) \
        <(sed "s#local/t1#RUNS#g; s#local-results#RESULTS#g" local-results/table1.md); then
  echo "identical: slurm-results/table1.md and local-results/table1.md"
else
  echo "the Slurm sweep's table differs from the local one" >&2
  exit 1
fi
cd / && rm -rf "$work"
