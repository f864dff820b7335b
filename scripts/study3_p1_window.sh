#!/usr/bin/env bash
# Study 3, kappa0 = pi/2, beta = 1: the stable P1 that IVPs reach inside the tilted whirl's range,
# continued both ways, its bifurcations located, and the figure (studies/study3_curved/findings.md, "The
# stable P1 and the window with the tilted whirl"; options/study3_p1_window_kappa0_pi2.opts):
#   1. fila sweep at (pi/2, 1, 100) from the perturbed upright state: settles into P1;
#   2. fila orbit from that point (200 steps per period): the stable P1, T = 0.154398 tau;
#   3. fila continue down from it (-cont_end 40, 80 points): torus, a fold that is P1's symmetry-breaking
#      branch point, the asymmetric P1's fold at 81.68 and its return with 2 unstable multipliers;
#   4. fila continue up (-cont_end 200);
#   5. the asymmetric return in 8 segments (multiple shooting) from the last point of 3 (f = 74.172);
#   6. the figure (scripts/study3_p1_window_plot.py).
#   scripts/study3_p1_window.sh [OUTDIR]      (default results; FILA, PYTHON: the commands; FIGURE: the
#                                             figure's path, default docs/diagrams/study3_p1_window_kappa0_pi2.png)
# Every step writes its own file and resumes or skips a finished one when run again (fila's own
# rules: a branch stopped by a signal goes on from its .partial). One rank: a branch belongs to one rank.
# Cost here (one rank, 2 cores shared with other jobs): 1-2: 50 s; 3: 2845 s; 4: 2106 s for 68 points (to
# f = 201.2); 5: 2619 s for 11 points (3-5 min a point, stopped there for time).
set -euo pipefail
out=${1:-results}
fila=${FILA:-fila}
python=${PYTHON:-python3}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
opts=$here/../options/study3_p1_window_kappa0_pi2.opts
figure=${FIGURE:-$here/../docs/diagrams/study3_p1_window_kappa0_pi2.png}
k0=1.5707963267948966
mkdir -p "$out"
settle=$out/study3_p1_settle_k2.h5
[[ -e $settle ]] || $fila sweep -fil_kappa0 $k0 -fil_beta 1 -fil_f 100 -o "$settle" -quiet
orbit=$out/study3_p1_orbit100_k2.h5
[[ -e $orbit ]] || $fila orbit -fil_kappa0 $k0 -fil_f 100 -orbit_init_file "$settle.points/p00000.h5" \
    -orbit_steps 200 -o "$orbit" -summary "${orbit%.h5}.json" -quiet
branch() {                      # branch OUT [fila continue options]: run (or resume) unless finished
  local o=$1; shift
  [[ -e $o ]] || $fila continue -options_file "$opts" "$@" -o "$o" -summary "${o%.h5}.json" -quiet
}
branch "$out/study3_p1_down_k2.h5" -fil_f 100 -cont_init_file "$orbit" -cont_end 40 -cont_max_points 80
branch "$out/study3_p1_up_k2.h5" -fil_f 100 -cont_init_file "$orbit" -cont_end 200 -cont_ds 0.3 \
    -cont_max_points 80
branch "$out/study3_p1_asym_ms_k2.h5" -fil_f 74.172 -cont_init_file "$out/study3_p1_down_k2.h5" -cont_end 60 \
    -cont_ds 0.1 -cont_ds_max 0.3 -orbit_segments 8 -cont_max_points 40
$python "$here/study3_p1_window_plot.py" "$figure" \
    "$out/study3_p1_down_k2.h5=P1 from (pi/2, 1, 100), down" "$out/study3_p1_up_k2.h5=P1 from (pi/2, 1, 100), up" \
    "$out/study3_p1_asym_ms_k2.h5=asymmetric P1, 8 segments"
