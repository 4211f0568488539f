#!/usr/bin/env bash
# Runs a small coteleop study on a real Slurm, sharded by a job array, and
# checks that the merged table equals a local `--jobs 2` run of the same
# study (every column but the wall time, bit for bit).
#
# It starts a single-node cluster on localhost (munge, slurmctld, slurmd
# as root; Debian's slurm-wlm and munge, installed if missing), so run it on
# a machine you may reconfigure, as root: a container or a VM.
#
#   tools/slurm_local.sh            (uses target/release/coteleop, or $COTELEOP)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${COTELEOP:-${CARGO_TARGET_DIR:-$repo/target}/release/coteleop}
work=${WORK:-/tmp/coteleop-slurm}
shards=${SHARDS:-4}
[ -x "$bin" ] || { echo "no coteleop binary at $bin: cargo build --release, or set COTELEOP" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge
fi

host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=coteleop-local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

if [ ! -s /etc/munge/munge.key ]; then
  mkdir -p /etc/munge
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged
pgrep -x slurmctld >/dev/null || slurmctld
pgrep -x slurmd >/dev/null || slurmd
for _ in $(seq 60); do
  sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mixed' && break
  sleep 1
done
echo "== cluster"
sinfo

rm -rf "$work" && mkdir -p "$work"
cat > "$work/study.toml" <<EOF
scene = "$repo/scenes/paper_sim.toml"
seeds = 3
set = ["sim.duration_s=3.0", "metrics.settle_s=1.0", "channel.forward.offset_s=1.0", "channel.backward.offset_s=1.0"]

[[axis]]
keys = ["channel.forward.amplitude_s", "channel.backward.amplitude_s"]
linspace = [0.0, 0.9, 4]

[[axis]]
key = "uncertainty.fraction"
values = [0.0, 0.5, 0.9]
EOF

echo "== sbatch --array=0-$((shards - 1))"
cd "$work"
COTELEOP=$bin sbatch --wait --array=0-$((shards - 1)) --cpus-per-task=1 \
  "$repo/examples/cluster/slurm_array.sh" "$work/study.toml" "$work/slurm"
echo "== task logs"
tail -n 3 "$work"/coteleop-study-*.out
echo "== merge"
"$bin" sweep merge "$work/slurm"
echo "== local --jobs 2"
"$bin" sweep "$work/study.toml" --jobs 2 --out "$work/local"
"$bin" sweep merge "$work/local"

# Every column but wall_time_s, bit for bit.
"$bin" sweep compare "$work/slurm.parquet" "$work/local.parquet"
echo "== identical: $shards Slurm array tasks vs one local --jobs 2 run"
