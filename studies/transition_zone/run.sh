#!/usr/bin/env bash
# A transition zone and a compliant base (beyond the paper): the onset of motion of the upright filament (kappa0 =
# 0) against the zone's length, its stiffness factor k and its anisotropy factor b, which plane goes
# first, beside the uniform filament's 35.275 and the beta f* rule; and against a compliant base's
# stiffness, from the clamp to the pinned joint, with the state an IVP above onset settles into; and the
# shortest anisotropic base zone that makes the asymmetric in-plane beating at kappa0 = 3 pi/4 stable in 3D.
#   studies/transition_zone/run.sh [OUT]     (default results/transition_zone; about ten minutes on 1 core)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/transition_zone}
. "$here/../setup.sh"
mkdir -p "$out"
"$py" "$here/onsets.py" "$out"
"$py" "$here/beating.py" "$out"       # appends its section to the README onsets.py wrote
echo "transition zone: $out/README.md"
