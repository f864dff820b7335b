# Sourced by each study's run.sh (after it sets `ranks`): the environment, set up if needed; `py` and
# `fila`, its Python and command; and `run`, a fila command on $ranks ranks under mpiexec, quiet.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
fila=$(dirname "$py")/fila
export OMPI_ALLOW_RUN_AS_ROOT=${OMPI_ALLOW_RUN_AS_ROOT:-1} OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=${OMPI_ALLOW_RUN_AS_ROOT_CONFIRM:-1}
run() { mpiexec --oversubscribe -n "${ranks:-1}" "$fila" "$@" -quiet; }
