#!/usr/bin/env bash
# QP1 at kappa0 = 0 continued in f by IVPs: from the state at f = 138 (options/study2_qp1_kappa0_0.opts)
# down through whirling's torus and up towards planar beating's branch point, each run 30 tau from the
# previous one's end, then the two frequencies and the section of each over its last 15 tau
# (scripts/quasi_periodic.py). Usage: scripts/qp1_scan.sh DIR (DIR/qp1_f138.h5 must exist); FILA and
# PYTHON name the commands (default: the environment scripts/bootstrap.sh made, else fila and python3).
set -euo pipefail
dir=${1:?usage: qp1_scan.sh DIR}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -x "$root/.venv/bin/fila" ]; then fila=${FILA:-$root/.venv/bin/fila}; py=${PYTHON:-$root/.venv/bin/python}
else fila=${FILA:-fila}; py=${PYTHON:-python3}; fi
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
step() {   # f, start file
  [ -f "$dir/qp1_f$1.h5" ] || $fila ivp -fil_f "$1" -ivp_init_file "$2" -ivp_t_final 30 -ivp_output_dt 0.002 \
      -o "$dir/qp1_f$1.h5" -summary "$dir/qp1_f$1.ivp.json" -quiet
  "$py" "$here/quasi_periodic.py" "$dir/qp1_f$1.h5" -t0 15 -o "$dir/qp1_f$1.json"
}
prev=$dir/qp1_f138.h5
for f in 137.7 137.4 137.2 137.0; do step $f "$prev"; prev=$dir/qp1_f$f.h5; done
prev=$dir/qp1_f138.h5
for f in 138.5 139.0 139.5 139.8 140.2; do step $f "$prev"; prev=$dir/qp1_f$f.h5; done
