#!/usr/bin/env bash
# Study 3 at kappa0 = pi/4, pi/2 or 3pi/4 (beta = 1): the bifurcation diagram in f in [0, 200]. The bent
# steady branch with its Hopf points; P1, born at its first (off-plane) Hopf point, in 4 segments; the
# tilted whirl, switched onto at P1's first branch point by single shooting (pi/4, pi/2; past kappa0* = 2.29 there is none);
# at 3pi/4 the asymmetric in-plane beating, from the planar model's orbit, with its 3D stability in 8
# segments. The table of located bifurcations beside the paper's account, and the diagram.
#   studies/study3_curved/run.sh KAPPA0 [OUT] [RANKS]
#     KAPPA0: pi/4 | pi/2 | 3pi/4; OUT default results/study3_KAPPA0 (pi4, pi2, 3pi4); RANKS (default 2)
#     share each periodic branch's segments. About 12 min (pi/4, pi/2) and 40 min (3pi/4) on 2 ranks.
# A rerun resumes each branch where it stopped, and skips the finished ones.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
case ${1:-} in
    pi/4) name=pi4 kappa0=0.7853981633974483 ;;
    pi/2) name=pi2 kappa0=1.5707963267948966 ;;
    3pi/4) name=3pi4 kappa0=2.356194490192345 ;;
    *) echo "usage: $0 pi/4|pi/2|3pi/4 [OUT] [RANKS]" >&2; exit 2 ;;
esac
out=${2:-results/study3_$name}
ranks=${3:-2}
. "$here/../setup.sh"
mkdir -p "$out"
group=(-cont_ranks_per_branch "$ranks")
run continue -fil_kappa0 "$kappa0" -fil_f 0 -cont_end 200 -cont_nev 8 -o "$out/steady.h5"
run continue -options_file "$root/options/study3_periodic_kappa0_$name.opts" -cont_init_file "$out/steady.h5" \
    -orbit_segments 4 "${group[@]}" -o "$out/p1.h5"
branches=("$out/steady.h5=steady" "$out/p1.h5=P1")
if [ "$name" != 3pi4 ]; then
    # switched by single shooting (multiple shooting does not switch at a branch point of orbits); the
    # whirl is mildly unstable at worst, which single shooting resolves
    ranks=1 run continue -fil_kappa0 "$kappa0" -cont_branch periodic -cont_init_file "$out/p1.h5" -cont_special 0 \
        -cont_end 200 -cont_ds_max 1.0 -orbit_steps 100 -o "$out/whirl.h5"
    branches+=("$out/whirl.h5=tilted whirl")
else
    run ivp -fil_planar -fil_kappa0 "$kappa0" -fil_f 40 -ivp_t_final 20 -o "$out/planar_f40.h5"
    run continue -options_file "$root/options/study3_inplane_stability_kappa0_3pi4.opts" \
        -cont_init_file "$out/planar_f40.h5" "${group[@]}" -o "$out/inplane.h5"
    branches+=("$out/inplane.h5=asymmetric in-plane beating")
fi
"$fila" plot bifurcation "${branches[@]}" -o "$out/diagram.png"
"$py" "$here/report.py" "$out" "$1"
echo "study 3 at kappa0 = $1: $out/README.md"
