#!/usr/bin/env bash
# Two asymmetric in-plane beaters (beyond the paper: kappa0 = 3 pi/4, beta = 2, f = 40), side by side and in
# tandem: in-phase against anti-phase locking against the spacing, and the state the pair's IVP reaches.
#   studies/pair_beat/run.sh [OUT]     (default results/pair_beat; about half an hour on 1 core)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/pair_beat}
. "$here/../setup.sh"
mkdir -p "$out"
"$py" "$here/locking.py" "$out"
echo "pair beat: $out/README.md"
