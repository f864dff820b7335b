#!/usr/bin/env bash
# Special points followed in two parameters (fila continue -cont_codim2), the runs of
# studies/study3_curved/findings.md and studies/study5_anisotropy/findings.md (the method:
# docs/continuation.md, "Two-parameter curves"):
#   1. the off-plane Hopf point of the steady branch at kappa0 = pi/2 (f = 27.980) followed in kappa0 to 0
#      and to 3pi/4, and the in-plane one of the planar model from 3pi/4 (35.319) to 0;
#   2. beta*: the branch point of in-plane beating at beta = 1.3 (kappa0 = 0) followed in beta through the
#      turn where it meets the second one, on maps of 100 and 200 BDF2 steps a period and of 100 BDF5 steps;
#   3. the restabilising torus of P1 at kappa0 = pi/2 (f = 73.079) followed in kappa0 to where its pair
#      meets the real axis (needs the P1 branch of scripts/study3_p1_window.sh, results/study3_p1_down_k2.h5);
#   4. the figures over the refined phase maps, when they are there (options/study2_phase_refine.opts,
#      options/study5_phase_refine.opts), and the table of codimension-two points (scripts/codim2_table.py).
#   scripts/codim2_curves.sh [OUTDIR]     (default results/codim2; FILA, PYTHON: the commands)
# Every step skips a finished file. One rank a curve. Cost here (beside 3-5 other jobs): 1: 35 s;
# 2: 7, 3, 8 and 6 min; 3: 14 min.
set -euo pipefail
out=${1:-results/codim2}
fila=${FILA:-fila}
python=${PYTHON:-python3}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
k2=1.5707963267948966
k3=2.356194490192345
mkdir -p "$out"
run() { local file=$1; shift; [[ -e $file ]] || "$fila" "$@" -o "$file" -quiet; }

run "$out/steady_k2.h5" continue -fil_kappa0 $k2 -fil_f 20 -cont_end 32 -cont_nev 8
for end in 0 $k3; do
  run "$out/hopf_k2_to_$end.h5" continue -fil_kappa0 $k2 -fil_f 20 -cont_nev 8 -cont_init_file "$out/steady_k2.h5" \
      -cont_special 0 -cont_codim2 kappa0 -cont_end $end -cont_ds 0.1 -cont_ds_max 0.2
done
run "$out/steady_planar_k3.h5" continue -fil_planar true -fil_kappa0 $k3 -fil_f 30 -cont_end 40 -cont_nev 8
run "$out/hopf_planar_k3_to_0.h5" continue -fil_planar true -fil_kappa0 $k3 -fil_f 30 -cont_nev 8 \
    -cont_init_file "$out/steady_planar_k3.h5" -cont_special 0 -cont_codim2 kappa0 -cont_end 0 -cont_ds 0.1 \
    -cont_ds_max 0.3

# beta*: planar IVPs settle onto in-plane beating; its branch point off the plane; the curve through the turn
planar() { run "$out/ivp_b$1.h5" ivp -fil_planar true -fil_beta $1 -fil_f $2 -ivp_t_final 4 -ivp_dt 0.002 \
    -ivp_output_dt 0.005; }
planar 1.3 53.8
planar 1.37 66.5
for map in "100 2" "200 2" "100 5"; do
  set -- $map
  beta=1.3 f=53.8 end=54.4 ds=0.02
  [[ $2 == 5 ]] && beta=1.37 f=66.5 end=69.5 ds=0.05
  tag=b${beta}_s$1_o$2
  run "$out/bp_$tag.h5" continue -fil_planar false -fil_beta $beta -fil_f $f -cont_branch periodic \
      -cont_init_file "$out/ivp_b$beta.h5" -cont_end $end -orbit_steps $1 -orbit_order $2
  bound=()
  [[ $map == "100 2" ]] && bound=(-cont_bound 1.0)        # on through the turn and down to where it ends
  run "$out/bp_curve_$tag.h5" continue -fil_planar false -fil_beta $beta -fil_f $f -cont_branch periodic \
      -cont_init_file "$out/bp_$tag.h5" -cont_special 0 -cont_codim2 beta -cont_end 1.45 "${bound[@]}" \
      -orbit_steps $1 -orbit_order $2 -cont_ds $ds -cont_ds_max 0.1
done
run "$out/bp_curve_down_b1.3_s100_o2.h5" continue -fil_planar false -fil_beta 1.3 -fil_f 53.8 -cont_branch periodic \
    -cont_init_file "$out/bp_b1.3_s100_o2.h5" -cont_special 0 -cont_codim2 beta -cont_end 1.0 -orbit_steps 100 \
    -cont_ds 0.02 -cont_ds_max 0.1

p1=results/study3_p1_down_k2.h5
if [[ -e $p1 ]]; then
  run "$out/torus_p1_k2.h5" continue -fil_kappa0 $k2 -fil_f 73 -cont_branch periodic -cont_init_file "$p1" \
      -cont_special 0 -cont_codim2 kappa0 -cont_end 2.4 -orbit_steps 200 -cont_ds 0.05 -cont_ds_max 0.2
else
  echo "codim2_curves: $p1 missing (scripts/study3_p1_window.sh makes it): the torus curve skipped" >&2
fi

map=results/study5_refined.h5
[[ -e $map ]] && "$fila" plot curve "$out/bp_curve_down_b1.3_s100_o2.h5=branch point, 100 steps (from beta = 1.3 down)" \
    "$out/bp_curve_b1.3_s100_o2.h5=branch point, 100 steps (from beta = 1.3 up)" \
    "$out/bp_curve_b1.37_s100_o4.h5=branch point, order 4 (about the turn)" "$map" -o "$out/study5_codim2.png"
map=results/study2_refined.h5
torus=()
[[ -e $out/torus_p1_k2.h5 ]] && torus=("$out/torus_p1_k2.h5=torus of P1 (200 steps)")
[[ -e $map ]] && "$fila" plot curve "$out/hopf_k2_to_0.h5=off-plane Hopf" "$out/hopf_k2_to_$k3.h5=off-plane Hopf" \
    "$out/hopf_planar_k3_to_0.h5=in-plane Hopf (planar model)" "${torus[@]}" "$map" -o "$out/study2_codim2.png"
"$python" "$here/codim2_table.py" "$out"/hopf_*.h5 "$out"/bp_curve_*.h5 $( [[ -e $out/torus_p1_k2.h5 ]] && echo "$out/torus_p1_k2.h5")
