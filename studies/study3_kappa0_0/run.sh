#!/usr/bin/env bash
# Study 3 at kappa0 = 0 (beta = 1): the bifurcation diagram in f in [0, 200]. The upright steady branch
# with its Hopf points, and the two periodic branches born at the first (a double Hopf point): planar
# beating (the standing wave) and whirling (the rotating wave), with their located bifurcations and the
# table beside the paper's.
#   studies/study3_kappa0_0/run.sh [OUT]     (default results/study3_kappa0_0; about 2.5 minutes, the two
#                                              periodic branches side by side on 2 cores)
# A rerun resumes each branch where it stopped, and skips the finished ones.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study3_kappa0_0}
. "$here/../setup.sh"
mkdir -p "$out"
"$fila" continue -fil_kappa0 0 -fil_beta 1 -fil_f 0 -cont_end 200 -cont_nev 8 -o "$out/steady.h5" -quiet
periodic=(-options_file "$root/options/study3_periodic_kappa0_0.opts" -cont_init_file "$out/steady.h5" -quiet)
"$fila" continue "${periodic[@]}" -o "$out/planar_beating.h5" &
"$fila" continue "${periodic[@]}" -cont_hopf_mode rotating -o "$out/whirling.h5"
wait
"$fila" plot bifurcation "$out/steady.h5=steady" "$out/planar_beating.h5=planar beating" \
    "$out/whirling.h5=whirling" -o "$out/diagram.png"
"$py" "$here/report.py" "$out"
echo "study 3 at kappa0 = 0: $out/README.md"
