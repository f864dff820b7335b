#!/usr/bin/env bash
# Slurm batch script for fila continue (or any fila command): one MPI rank per branch or point.
#   sbatch --ntasks=4 scripts/slurm_continue.sh options/study3_steady.opts results/study3_steady.h5
# The job is requeueable: Slurm sends SIGTERM 120 s before the time limit, fila checkpoints and exits
# with 143, and the requeued job resumes every branch from its .partial file.
#SBATCH --job-name=fila
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=12:00:00
#SBATCH --signal=TERM@120
#SBATCH --requeue
#SBATCH --output=fila-%j.out
set -euo pipefail
opts=${1:?usage: sbatch scripts/slurm_continue.sh OPTIONS_FILE OUTPUT.h5 [fila command]}
out=${2:?usage: sbatch scripts/slurm_continue.sh OPTIONS_FILE OUTPUT.h5 [fila command]}
command=${3:-continue}
root=${SLURM_SUBMIT_DIR:-$(cd "$(dirname "$0")/.." && pwd)}
cd "$root"
# Site modules (names vary): module load petsc slepc py-petsc4py py-slepc4py py-mpi4py py-h5py
py=$(FILA_PYTHON=${FILA_PYTHON:-$(command -v python3)} scripts/bootstrap.sh | tail -n 1)
mkdir -p "$(dirname "$out")"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
srun "$(dirname "$py")/fila" "$command" -options_file "$opts" -o "$out" -quiet
