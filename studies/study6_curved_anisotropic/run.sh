#!/usr/bin/env bash
# Study 6: curvature and anisotropy together, kappa0 = 3pi/4, beta in [1, 1.5] and 2: the IVP phase map;
# the bent steady branch of each beta with its Hopf points (the off-plane pair against beta); the
# bifurcation diagram at beta = 2: asymmetric in-plane beating from the first Hopf point, off-plane beating
# from the second (4 segments), where only the in-plane beating should remain stable.
#   studies/study6_curved_anisotropic/run.sh [OUT] [RANKS]     (default results/study6, 2 ranks; about
#                                                               25 min)
# A rerun skips every finished map point and branch.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study6}
ranks=${2:-2}
. "$here/../setup.sh"
mkdir -p "$out"
run continue -options_file "$root/options/study6_steady.opts" -o "$out/steady.h5"
b2=$(ls "$out"/steady_k*.h5 | tail -n 1)      # the last beta of the list: 2
periodic=(-options_file "$root/options/study6_periodic_beta2.opts" -cont_init_file "$b2")
run continue "${periodic[@]}" -o "$out/inplane_b2.h5"
run continue "${periodic[@]}" -cont_special 1 -orbit_segments 4 -cont_bound 40 -cont_ranks_per_branch "$ranks" \
    -o "$out/offplane_b2.h5"
run sweep -options_file "$root/options/study6_phase.opts" -o "$out/phase.h5"
"$fila" plot phase "$out/phase.h5" -o "$out/phase.png"
"$fila" plot bifurcation "$b2=steady" "$out/inplane_b2.h5=asymmetric in-plane beating" \
    "$out/offplane_b2.h5=off-plane beating" -o "$out/diagram_b2.png"
"$py" "$here/report.py" "$out"
echo "study 6: $out/README.md"
