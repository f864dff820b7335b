#!/usr/bin/env bash
# Check an install route as a new user would: clone this repository (its committed HEAD) into a new
# folder, then run there, with FILA_INSTALL=ROUTE,
#   scripts/bootstrap.sh      the set-up (what both README commands start with)
#   scripts/run-default.sh    the default case
#   scripts/run-tests.sh      the whole test suite
# and print the versions the environment imports, each command's time and status, and the test summary.
#
#   scripts/check_install.sh apt|pip [DIR]     DIR: the new folder (default: a new one under /tmp)
#
# Each command's output is kept in DIR/check_install/NAME.log; the summary is also written to
# DIR/check_install/summary.txt. Exit status: 0 when all three succeeded, 1 otherwise, 2 bad usage.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
usage() { echo "usage: scripts/check_install.sh apt|pip [DIR]" >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 2 ] || usage
route=$1
case "$route" in apt|pip) ;; *) usage ;; esac
if [ $# -eq 2 ]; then
  dir=$2
  if [ -e "$dir" ]; then echo "check_install: $dir exists: give a new folder" >&2; exit 2; fi
else
  dir=$(mktemp -d "/tmp/fila-check-$route.XXXXXX") && rmdir "$dir"
fi
# Nothing of the caller's own set-up may decide the result (the pins FILA_*_VERSION still apply).
unset FILA_PYTHON FILA_VENV FILA_PETSC_CACHE FILA_LINK VIRTUAL_ENV
export FILA_INSTALL=$route

git clone -q "$root" "$dir"
commit=$(git -C "$dir" rev-parse --short HEAD)
logs=$dir/check_install
mkdir -p "$logs"
summary=$logs/summary.txt
out() { echo "$*" | tee -a "$summary"; }
human() { local s=$1; if [ "$s" -ge 60 ]; then echo "$((s / 60)) min $((s % 60)) s"; else echo "$s s"; fi; }

out "check_install: route $route, $(date -u '+%Y-%m-%d %H:%M UTC'), clone of $root at $commit in $dir"
out "  machine: $(. /etc/os-release 2>/dev/null && echo "$PRETTY_NAME"), $(nproc) cores," \
    "load $(cut -d ' ' -f 1-3 /proc/loadavg), $(uname -m)"
status=0
declare -A secs rc
run() {  # NAME COMMAND...
  local name=$1 t0=$SECONDS; shift
  echo "check_install: running $* (log: $logs/$name.log)" >&2
  if (cd "$dir" && "$@") > "$logs/$name.log" 2>&1; then rc[$name]=0; else rc[$name]=$?; status=1; fi
  secs[$name]=$((SECONDS - t0))
}
run setup scripts/bootstrap.sh
if [ "${rc[setup]}" = 0 ]; then
  run default scripts/run-default.sh
  run tests scripts/run-tests.sh
fi

py=$dir/.venv/bin/python
if [ -x "$py" ] && [ "${rc[setup]}" = 0 ]; then
  out "  environment: $(cat "$dir/.venv/.fila_source"); $("$py" - <<'EOF'
import os, sys
from fila_petsc import petsc_env          # finds Debian's petsc4py without PETSC_DIR, as fila does
PETSc = petsc_env.initialize([""])
SLEPc = petsc_env.slepc()
import petsc4py, slepc4py, mpi4py, h5py, numpy
where = sorted({os.path.dirname(os.path.dirname(os.path.realpath(m.__file__)))
                for m in (petsc4py, slepc4py, mpi4py, h5py, numpy)})
print("Python %s; PETSc %d.%d.%d" % ((sys.version.split()[0],) + PETSc.Sys.getVersion()),
      "(petsc4py %s), SLEPc %d.%d.%d (slepc4py %s), mpi4py %s, h5py %s, NumPy %s; from %s"
      % ((petsc4py.__version__,) + SLEPc.Sys.getVersion()
         + (slepc4py.__version__, mpi4py.__version__, h5py.__version__, numpy.__version__, ", ".join(where))))
EOF
2>&1 | tail -n 1)"
fi
out "  set-up    FILA_INSTALL=$route scripts/bootstrap.sh: exit ${rc[setup]}, $(human "${secs[setup]}")"
if [ "${rc[setup]}" != 0 ]; then
  out "            last line: $(tail -n 1 "$logs/setup.log")"
else
  tip=$("$py" -c 'import json, sys; d = json.load(open(sys.argv[1]))
print("t_final %.3g tau, tip_final [%s] a, time stepping %.1f s" % (d["t_final"],
      ", ".join("%.2f" % v for v in d["tip_final"]), d["wall_s"]))' "$dir/results/default_ivp.json" 2>/dev/null || true)
  out "  default   scripts/run-default.sh: exit ${rc[default]}, $(human "${secs[default]}")${tip:+; $tip}"
  out "  tests     scripts/run-tests.sh: exit ${rc[tests]}, $(human "${secs[tests]}");" \
      "$(grep -E '(passed|failed|error)' "$logs/tests.log" | tail -n 1 | sed 's/^=* *//; s/ *=*$//')"
fi
out "  logs: $logs"
exit $status
