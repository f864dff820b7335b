#!/usr/bin/env bash
# Study 2: the 3D model, beta = 1, kappa0 in [0, 3 pi/4], f in [0, 300]: the IVP phase map (steady,
# whirling, planar beating, P1, ...) at laptop resolution (7 x 13 points; options/study2_phase_cluster.opts
# has the paper's grid), with snapshots over one period of a point of each state; with LEVELS > 0 the
# map refined LEVELS times around every boundary (-sweep_refine), which finds the narrow windows (QP1).
#   studies/study2_3d/run.sh [OUT] [RANKS] [LEVELS]
# Defaults results/study2, 2 ranks, 0 levels: about 8 minutes on 2 ranks; LEVELS = 2 about an hour more.
# A rerun skips every finished point; a rerun with more levels computes only the new ones.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study2}
ranks=${2:-2}
levels=${3:-0}
. "$here/../setup.sh"
mkdir -p "$out"
run sweep -options_file "$root/options/study2_phase.opts" -sweep_refine "$levels" -o "$out/phase.h5"
"$fila" plot phase "$out/phase.h5" -o "$out/phase.png"
"$py" "$here/report.py" "$out" "$fila"
echo "study 2: $out/README.md"
