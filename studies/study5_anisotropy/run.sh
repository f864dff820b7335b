#!/usr/bin/env bash
# Study 5 at kappa0 = 0, beta in [1, 1.5]: the IVP phase map (steady, whirling, in-plane beating), and
# the Hopf points of the upright branch against beta: the in-plane pair crosses at f* whatever beta, the
# off-plane pair at about beta f* (the paper's rule; 53.0 at beta = 1.5), beside the paper's values.
# The periodic branches at beta = 1.2, 1.3, 1.4: in-plane beating from the first Hopf point, off-plane
# beating from the second (4 segments), the elliptical whirl switched onto at in-plane beating's first
# branch point (1.2, 1.3: at 1.4 whirling is gone), with their bifurcations.
#   studies/study5_anisotropy/run.sh [OUT] [RANKS]     (default results/study5, 2 ranks; about 30 minutes)
# A rerun skips every finished map point and branch.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study5}
ranks=${2:-2}
. "$here/../setup.sh"
mkdir -p "$out"
run continue -options_file "$root/options/study5_steady.opts" -fil_beta 1.1,1.2,1.3,1.4,1.5 -cont_end 60 \
    -o "$out/steady.h5"
run sweep -options_file "$root/options/study5_phase.opts" -o "$out/phase.h5"
"$fila" plot phase "$out/phase.h5" -o "$out/phase.png"
for beta in 1.2 1.3 1.4; do
    steady=$out/steady_k00$(( ${beta#1.} - 1 )).h5      # the steady list above: 1.1, 1.2, 1.3, 1.4, 1.5
    periodic=(-options_file "$root/options/study5_periodic_beta$beta.opts" -cont_init_file "$steady")
    ranks=1 run continue "${periodic[@]}" -o "$out/inplane_b$beta.h5"
    run continue "${periodic[@]}" -cont_special 1 -orbit_segments 4 -cont_ranks_per_branch "$ranks" \
        -o "$out/offplane_b$beta.h5"
    branches=("$steady=steady" "$out/inplane_b$beta.h5=in-plane beating" "$out/offplane_b$beta.h5=off-plane beating")
    if [ -f "$root/options/study5_elliptical_beta$beta.opts" ]; then
        ranks=1 run continue -options_file "$root/options/study5_elliptical_beta$beta.opts" \
            -cont_init_file "$out/inplane_b$beta.h5" -o "$out/elliptical_b$beta.h5"
        branches+=("$out/elliptical_b$beta.h5=elliptical whirl")
    fi
    "$fila" plot bifurcation "${branches[@]}" -o "$out/diagram_b$beta.png"
done
"$py" "$here/report.py" "$out"
echo "study 5: $out/README.md"
