#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, MPI tests under mpiexec -n 2 included (what CI runs).
#   scripts/run-tests.sh [--fast] [pytest arguments]
# --fast leaves out the tests marked slow (long runs: continuation branches, sweeps, Slurm), for
# development: a few minutes instead of over twenty.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
export FILA_PETSC_CACHE=${FILA_PETSC_CACHE:-$root/.venv/cache}
cd "$root"
select=()
if [ "${1:-}" = "--fast" ]; then
    shift
    select=(-m "not slow")
fi
exec "$py" -m pytest -q -p no:cacheprovider "${select[@]}" tests "$@"
