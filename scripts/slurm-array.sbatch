#!/usr/bin/env bash
# Slurm job array: one shard per array task. M (the number of shards) is an
# argument, so rerunning one task (`sbatch --array=17 …`) computes the same
# shard 17/M as the first submission. Extra `run` flags pass through.
#
#   sbatch --array=1-64 scripts/slurm-array.sbatch EXPERIMENT.json OUTDIR 64 [--runs N] [--set P=V]… [--force]
#
# then merge once every task has finished:
#   sbatch --dependency=afterok:<jobid> --wrap "rendezvous merge OUTDIR/shard-* --out OUTDIR/merged"
#SBATCH --job-name=rendezvous
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.log
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: sbatch --array=1-M $0 EXPERIMENT.json OUTDIR M [run flags…]" >&2
  exit 2
fi
exp=$1 out=$2 m=$3
shift 3
i=${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=1-M)}
if ! [ "$i" -ge 1 ] 2>/dev/null || [ "$i" -gt "$m" ]; then
  echo "array index $i outside 1..$m: submit with --array=1-$m" >&2
  exit 2
fi
bin=${RENDEZVOUS:-rendezvous}
"$bin" run "$exp" --shard "$i/$m" --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out/shard-$i" "$@"
