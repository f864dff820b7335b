#!/usr/bin/env bash
# Make a Python environment for fila_petsc and install the package into it (idempotent).
#   PETSc/SLEPc/MPI come from, in this order: $FILA_PYTHON (an existing installation, e.g. a cluster
#   module's python), a Python that already imports petsc4py/slepc4py, Debian's packages (apt-get),
#   or a pip build from source. It says which it used. The environment is $FILA_VENV (default .venv).
#   FILA_INSTALL=apt|pip forces one of the last two.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${FILA_VENV:-$root/.venv}
say() { echo "bootstrap: $*" >&2; }

# Debian's petsc4py/slepc4py .pth files look under $PETSC_DIR/$SLEPC_DIR when petsc-dev is absent.
for d in /usr/lib/petscdir/petsc*/x86_64-linux-gnu-real; do [ -d "$d" ] && export PETSC_DIR=${PETSC_DIR:-$d}; done
for d in /usr/lib/slepcdir/slepc*/x86_64-linux-gnu-real; do [ -d "$d" ] && export SLEPC_DIR=${SLEPC_DIR:-$d}; done
stack_ok() { "$1" -c 'import petsc4py, slepc4py, mpi4py, h5py, numpy' >/dev/null 2>&1; }
debian_packages="python3-petsc4py python3-slepc4py python3-mpi4py python3-h5py python3-numpy python3-scipy
  python3-matplotlib python3-pytest python3-dev python3-venv python3-setuptools python3-wheel python3-pip
  gcc openmpi-bin"

if [ -x "$venv/bin/python" ] && stack_ok "$venv/bin/python" && "$venv/bin/python" -c 'import fila_petsc._core' 2>/dev/null \
   && [ "$venv/.fila_stamp" -nt "$root/fila_petsc/_core.c" ]; then
  say "reusing $venv ($(cat "$venv/.fila_source"))"
  echo "$venv/bin/python"; exit 0
fi

if [ -n "${FILA_PYTHON:-}" ]; then
  base=$FILA_PYTHON; source="existing installation ($FILA_PYTHON)"
  stack_ok "$base" || { say "FILA_PYTHON=$base cannot import petsc4py, slepc4py, mpi4py, h5py, numpy"; exit 1; }
elif [ -z "${FILA_INSTALL:-}" ] && stack_ok /usr/bin/python3 && /usr/bin/python3 -c 'import pytest, matplotlib, venv' 2>/dev/null; then
  base=/usr/bin/python3; source="existing system packages (petsc4py in /usr/bin/python3)"
elif [ "${FILA_INSTALL:-apt}" = apt ] && command -v apt-get >/dev/null 2>&1 \
     && { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null 2>&1; }; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  say "installing Debian packages: $(echo $debian_packages)"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $debian_packages >/dev/null
  base=/usr/bin/python3; source="Debian packages (apt-get)"
  for d in /usr/lib/petscdir/petsc*/x86_64-linux-gnu-real; do [ -d "$d" ] && export PETSC_DIR=$d; done
  for d in /usr/lib/slepcdir/slepc*/x86_64-linux-gnu-real; do [ -d "$d" ] && export SLEPC_DIR=$d; done
else
  base=$(command -v python3); source="pip build from source (petsc, petsc4py, slepc, slepc4py)"
  say "no apt-get: building PETSc and SLEPc from source with pip (15-20 minutes)"
  # needs a C compiler, MPI (mpicc) and BLAS/LAPACK development files on the machine
  "$base" -m venv "$venv"
  export PETSC_CONFIGURE_OPTIONS=${PETSC_CONFIGURE_OPTIONS:---with-fc=0 --with-debugging=0}
  "$venv/bin/pip" install -q "numpy<2" cython setuptools wheel
  "$venv/bin/pip" install -q petsc && "$venv/bin/pip" install -q --no-build-isolation petsc4py
  "$venv/bin/pip" install -q slepc && "$venv/bin/pip" install -q --no-build-isolation slepc4py
  "$venv/bin/pip" install -q --no-build-isolation mpi4py h5py pytest matplotlib scipy
  base=$venv/bin/python
fi

if [ "$base" != "$venv/bin/python" ]; then
  "$base" -m venv --system-site-packages --clear "$venv"
fi
# --no-deps --no-build-isolation: never let pip replace the NumPy that petsc4py was built against.
"$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$root" >&2
stack_ok "$venv/bin/python" || { say "the environment cannot import the PETSc stack"; exit 1; }
echo "$source" > "$venv/.fila_source"; touch "$venv/.fila_stamp"
say "PETSc from $source; $("$venv/bin/python" -c 'import fila_petsc.petsc_env as e; P=e.initialize([""]); print("PETSc %d.%d.%d" % P.Sys.getVersion())')"
echo "$venv/bin/python"
