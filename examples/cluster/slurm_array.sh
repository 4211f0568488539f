#!/usr/bin/env bash
# One shard of a coteleop study per Slurm array task.
#
#   sbatch --array=0-7 examples/cluster/slurm_array.sh STUDY.toml OUT_DIR
#
# The array's size is the shard count: coteleop reads SLURM_ARRAY_TASK_ID,
# SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT (--shard auto). OUT_DIR must
# be on a file system every node sees. --resume makes a requeued or
# restarted task skip the runs it already has; a task that finds nothing to
# resume starts from the beginning. Slurm's SIGTERM at a time limit or a
# preemption stops the shard gracefully (finished runs stay on disk).
# Resubmitting some tasks (sbatch --array=3,5 ...) runs the shards they
# ran the first time: the folder records the array that made it.
# When every task is done: coteleop sweep merge OUT_DIR
#SBATCH --job-name=coteleop-study
#SBATCH --cpus-per-task=2
#SBATCH --output=coteleop-study-%A_%a.out
# A requeued task appends to its log instead of truncating the first run's.
#SBATCH --open-mode=append
# Requeued on a node failure or a preemption; --resume skips what it has.
#SBATCH --requeue
set -euo pipefail
study=${1:?usage: sbatch --array=0-N slurm_array.sh STUDY.toml OUT_DIR}
out=${2:?usage: sbatch --array=0-N slurm_array.sh STUDY.toml OUT_DIR}
exec "${COTELEOP:-coteleop}" sweep "$study" --shard auto \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" --out "$out" --resume
