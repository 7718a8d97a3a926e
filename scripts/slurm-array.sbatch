#!/usr/bin/env bash
# Slurm job array: one shard per array task. Submit with
#   sbatch --array=1-64 scripts/slurm-array.sbatch experiments/thesis-3.3.2-delay-sweep.json /scratch/$USER/sweep
# then merge once every task has finished:
#   sbatch --dependency=afterok:<jobid> --wrap "rendezvous merge /scratch/$USER/sweep/shard-* --out /scratch/$USER/sweep/merged"
#SBATCH --job-name=rendezvous
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.log
set -euo pipefail
exp=$1 out=$2
i=${SLURM_ARRAY_TASK_ID:?run as a job array}
m=${SLURM_ARRAY_TASK_COUNT:?run as a job array}
rendezvous run "$exp" --shard "$i/$m" --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out/shard-$i"
