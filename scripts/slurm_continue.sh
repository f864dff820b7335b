#!/usr/bin/env bash
# Slurm batch script for any fila command (continue by default): one MPI rank per branch or point.
#
#   scripts/bootstrap.sh          # once, before submitting: a job never builds or changes the environment
#   sbatch --ntasks=4 scripts/slurm_continue.sh OPTIONS_FILE OUTPUT.h5 [COMMAND [fila options ...]]
#   sbatch --ntasks=4 --time=2:00:00 scripts/slurm_continue.sh options/study3_steady.opts \
#       results/study3_steady.h5 continue -cont_ds_max 0.2      # later options override the file's
#   sbatch --array=0-7 --ntasks=8 scripts/slurm_continue.sh options/study2_phase_cluster.opts \
#       results/study2.h5 sweep   # a job array on one sweep: the tasks share the points by claims
#
# Submit from any directory: the fila repository is $FILA_ROOT, else the folder of this script as
# submitted (from Slurm's job record: the job runs a spooled copy), else the submit directory. Relative
# paths (the arguments and those inside options files) are taken from the submit directory.
# Launch: $FILA_LAUNCH (default `srun --mpi=pmix`, which Open MPI built with PMIx needs; e.g.
# FILA_LAUNCH="mpiexec" inside the allocation). Stop and requeue: $FILA_STOP_LEAD seconds (default
# min(120, a quarter of the time limit)) before the limit the ranks get SIGTERM, finish their point,
# save and exit 143; the job then requeues itself and the next allocation resumes from the files.
# A rank that finds its work held by another job (an array task) exits 75: counted as done here.
#SBATCH --job-name=fila
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=12:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=fila-%x-%j.out
set -uo pipefail
usage="usage: sbatch scripts/slurm_continue.sh OPTIONS_FILE OUTPUT.h5 [COMMAND [fila options ...]]"
opts=${1:?$usage}
out=${2:?$usage}
command=${3:-continue}
shift $(( $# < 3 ? $# : 3 ))
say() { echo "slurm_continue: $*"; }

script_path() {      # the submitted script's path, from the job record (Command=...)
  [ -n "${SLURM_JOB_ID:-}" ] || return 1
  scontrol show job -o "$SLURM_JOB_ID" 2>/dev/null | tr ' ' '\n' | sed -n 's/^Command=//p' | head -n 1
}
root=${FILA_ROOT:-}
if [ -z "$root" ]; then
  submitted=$(script_path || true)
  if [ -n "$submitted" ] && [ -d "$(dirname "$submitted")/../fila_petsc" ]; then
    root=$(cd "$(dirname "$submitted")/.." && pwd)
  elif [ -d "${SLURM_SUBMIT_DIR:-.}/fila_petsc" ]; then
    root=$(cd "${SLURM_SUBMIT_DIR:-.}" && pwd)
  else
    say "cannot find the fila repository: set FILA_ROOT"; exit 2
  fi
fi
fila=$root/.venv/bin/fila
if [ ! -x "$fila" ] || [ ! -f "$root/.venv/.fila_stamp" ]; then
  say "$root/.venv is not ready: run $root/scripts/bootstrap.sh once before submitting"; exit 2
fi
cd "${SLURM_SUBMIT_DIR:-.}"
launch=${FILA_LAUNCH:-srun --mpi=pmix}
say "job ${SLURM_JOB_ID:-?} (restart ${SLURM_RESTART_COUNT:-0}) on $(hostname): $launch $fila $command" \
    "-options_file $opts -o $out $*"
mkdir -p "$(dirname "$out")"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

# the stop lead: from the job's end time, so that it fits any limit
lead=${FILA_STOP_LEAD:-}
end=$(squeue -h -j "${SLURM_JOB_ID:-0}" -o %e 2>/dev/null | head -n 1)
start=$(date +%s)
end_s=$( [ -n "$end" ] && date -d "$end" +%s 2>/dev/null || echo "")
$launch "$fila" "$command" -options_file "$opts" -o "$out" "$@" &
step=$!
stop_ranks() {       # SIGTERM to the ranks themselves: srun would answer its own SIGTERM by killing them
  if [[ $launch == srun* ]] && [ -n "${SLURM_JOB_ID:-}" ]; then
    scancel --signal=TERM "$SLURM_JOB_ID"          # every job step, not this batch shell
  else
    kill -TERM $step 2>/dev/null
  fi
}
trap stop_ranks TERM INT
if [ -n "$end_s" ]; then
  limit=$(( end_s - start ))
  lead=${lead:-$(( limit / 4 < 120 ? limit / 4 : 120 ))}
  ( sleep $(( limit - lead > 1 ? limit - lead : 1 )) && stop_ranks ) &
  timer=$!
  say "time limit in ${limit} s: the ranks are stopped ${lead} s before it"
fi
wait $step; status=$?
while kill -0 $step 2>/dev/null; do wait $step; status=$?; done     # a trapped signal interrupts wait
[ -n "${timer:-}" ] && kill $timer 2>/dev/null
case $status in
  0) say "done" ;;
  75) say "the rest of the work is held by other jobs (array tasks): done here"; status=0 ;;
  143) if [ -n "${SLURM_JOB_ID:-}" ]; then
         # said first: the requeue ends this very script, and under load before a line after it
         say "stopped before the time limit: requeueing, the next allocation resumes"
         scontrol requeue "$SLURM_JOB_ID" || say "the requeue was refused: resubmit the same command to resume"
       else
         say "stopped before the time limit; resubmit the same command to resume"
       fi ;;
  *) say "fila $command ended with status $status" ;;
esac
exit $status
