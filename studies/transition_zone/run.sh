#!/usr/bin/env bash
# A transition zone at the base (beyond the paper): the onset of motion of the upright filament (kappa0 =
# 0) against the zone's length, its stiffness factor k and its anisotropy factor b, which plane goes
# first, beside the uniform filament's 35.275 and the beta f* rule.
#   studies/transition_zone/run.sh [OUT]     (default results/transition_zone; about 5 minutes on 1 core)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/transition_zone}
. "$here/../setup.sh"
mkdir -p "$out"
"$py" "$here/onsets.py" "$out"
echo "transition zone: $out/README.md"
