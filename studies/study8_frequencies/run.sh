#!/usr/bin/env bash
# Study 8: the frequency 1/T of the periodic states against f in [50, 300]: P1 and asymmetric in-plane
# beating at (3pi/4, 1), the tilted whirl at (pi/4, 1); and P1's against kappa0 and beta at f = 200.
# P1 from the first Hopf point of the bent steady branch (4 segments); the whirl switched onto at P1's
# first branch point at pi/4 (single shooting); in-plane beating in the planar model from its Hopf point
# (stable in the plane; out of it see study 3 at 3pi/4); P1 at f = 200 continued in kappa0 down to 0.3
# and in beta up to 1.5. The table of 1/T at f = 50, 100, ..., 300 and the figures.
#   studies/study8_frequencies/run.sh [OUT]     (default results/study8; about 15 min, two branches side by
#                                                side on 2 cores)
# A rerun resumes each branch where it stopped, and skips the finished ones.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study8}
. "$here/../setup.sh"
mkdir -p "$out"
k1=0.7853981633974483
k3=2.356194490192345
p1_k3() {
    run continue -fil_kappa0 $k3 -fil_f 0 -cont_end 200 -cont_nev 8 -o "$out/steady_k3.h5"
    run continue -options_file "$root/options/study3_periodic_kappa0_3pi4.opts" -cont_init_file "$out/steady_k3.h5" \
        -cont_end 300 -orbit_segments 4 -o "$out/P1_k3.h5"
    [ -f "$out/P1_f200.h5" ] || run orbit -fil_kappa0 $k3 -fil_f 200 -orbit_init_file "$out/P1_k3.h5" -orbit_segments 4 -o "$out/P1_f200.h5"
    run continue -options_file "$root/options/study8_P1_kappa0.opts" -cont_init_file "$out/P1_f200.h5" \
        -o "$out/P1_kappa0.h5"
    run continue -options_file "$root/options/study8_P1_kappa0.opts" -cont_param beta -fil_beta 1 -cont_end 1.5 \
        -cont_init_file "$out/P1_f200.h5" -o "$out/P1_beta.h5"
}
whirl_k1() {
    run continue -fil_kappa0 $k1 -fil_f 0 -cont_end 40 -cont_nev 8 -o "$out/steady_k1.h5"
    run continue -options_file "$root/options/study3_periodic_kappa0_pi4.opts" -cont_init_file "$out/steady_k1.h5" \
        -cont_end 40 -orbit_segments 4 -o "$out/P1_k1.h5"
    run continue -fil_kappa0 $k1 -cont_branch periodic -cont_init_file "$out/P1_k1.h5" -cont_special 0 \
        -cont_end 300 -cont_ds_max 2.0 -orbit_steps 100 -o "$out/whirl_k1.h5"
    run continue -options_file "$root/options/study1_steady.opts" -fil_kappa0 $k3 -o "$out/planar_steady_k3.h5"
    run continue -options_file "$root/options/study1_periodic_kappa0_3pi4.opts" \
        -cont_init_file "$out/planar_steady_k3.h5" -cont_end 300 -o "$out/inplane_k3.h5"
}
p1_k3 & whirl_k1; wait
"$fila" plot frequency "$out/P1_k3.h5" "$out/whirl_k1.h5" "$out/inplane_k3.h5" -o "$out/frequency.png"
"$fila" plot frequency "$out/P1_kappa0.h5" -o "$out/frequency_kappa0.png"
"$fila" plot frequency "$out/P1_beta.h5" -o "$out/frequency_beta.png"
"$py" "$here/report.py" "$out"
echo "study 8: $out/README.md"
