#!/usr/bin/env bash
# Study 7: the curvature frame at (kappa0, beta) = (3 pi/4, 1). In the material frame the off-plane pair
# crosses at f = 17.8, in the lab frame at 36.7 (the paper): at f = 25 the perturbed steady state leaves
# its rest plane in one frame and returns to it in the other. Two IVPs from the steady state, the off-plane
# part of mu over time, and the table of crossings and rates beside the paper's.
#   studies/study7_frame/run.sh [OUT]     (default results/study7; about a minute on one core)
# A rerun redoes only what is missing (finished IVP files are kept).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study7}
. "$here/../setup.sh"
mkdir -p "$out"
for frame in material lab; do
    [ -f "$out/ivp_$frame.h5" ] || "$fila" ivp -fil_kappa0 2.356194490192345 -fil_f 25 -fil_frame "$frame" \
        -ivp_init steady -ivp_t_final 8 -ivp_output_dt 0.02 -o "$out/ivp_$frame.h5" -quiet
done
"$fila" plot mu "$out/ivp_material.h5" "$out/ivp_lab.h5" -o "$out/mu.png"
"$py" "$here/report.py" "$out"
echo "study 7: $out/README.md"
