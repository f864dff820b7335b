#!/usr/bin/env bash
# Study 5 at kappa0 = 0, beta in [1, 1.5]: the IVP phase map (steady, whirling, in-plane beating), and
# the Hopf points of the upright branch against beta: the in-plane pair crosses at f* whatever beta, the
# off-plane pair at about beta f* (the paper's rule; 53.0 at beta = 1.5), beside the paper's values.
#   studies/study5_anisotropy/run.sh [OUT] [RANKS]     (default results/study5, 2 ranks; about 7 minutes)
# A rerun skips every finished map point and branch. (The periodic branches of docs/reproduction.md,
# study 5, are not part of this command.)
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
"$py" "$here/report.py" "$out"
echo "study 5: $out/README.md"
