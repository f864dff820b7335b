#!/usr/bin/env bash
# Two whirling filaments side by side (beyond the paper): every phase-locked state their symmetries give
# (co-rotating and counter-rotating, in phase and in anti-phase), followed in the spacing from 8 L to L/4,
# with their relative-phase multipliers and locking strength; which one the pair's IVP from upright
# reaches; the far-field decay of the locking.
#   studies/pair_whirl/run.sh [OUT]     (default results/pair_whirl; about half an hour on 1 core)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/pair_whirl}
. "$here/../setup.sh"
mkdir -p "$out"
"$py" "$here/locking.py" "$out"
echo "pair whirl: $out/README.md"
