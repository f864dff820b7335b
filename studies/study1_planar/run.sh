#!/usr/bin/env bash
# Study 1: the planar model, beta = 1, kappa0 in [0, 3 pi/4], f in [0, 300]: the IVP phase map (steady or
# asymmetric in-plane beating), the steady shapes against kappa0 (f = 0) and against f (kappa0 = 3 pi/4),
# and the Hopf point of the steady branch against kappa0, with the table beside the paper's values.
#   studies/study1_planar/run.sh [OUT] [RANKS]     (default results/study1, 2 ranks; about 7 minutes)
# A rerun skips every finished map point, steady point and branch.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study1}
ranks=${2:-2}
. "$here/../setup.sh"
mkdir -p "$out"
run continue -options_file "$root/options/study1_steady.opts" -o "$out/steady.h5"
run steady -fil_planar -fil_f 0 -fil_kappa0 0:2.356194490192345:0.19634954084936207 -o "$out/shapes_kappa0.h5"
run steady -fil_planar -fil_kappa0 2.356194490192345 -fil_f 0:35:5 -o "$out/shapes_f.h5"
run sweep -options_file "$root/options/study1_phase.opts" -o "$out/phase.h5"
"$fila" plot phase "$out/phase.h5" -o "$out/phase.png"
"$fila" plot shapes "$out/shapes_kappa0.h5" -o "$out/shapes_kappa0.png"
"$fila" plot shapes "$out/shapes_f.h5" -o "$out/shapes_f.png"
"$py" "$here/report.py" "$out"
echo "study 1: $out/README.md"
