#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, MPI tests under mpiexec -n 2 included.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
export FILA_PETSC_CACHE=${FILA_PETSC_CACHE:-$root/.venv/cache}
cd "$root"
exec "$py" -m pytest -q -p no:cacheprovider tests "$@"
