#!/usr/bin/env bash
# The bifurcation diagrams of docs/continuation.md from the branch files in results/ (the options files
# named in each line make them), and the table of every located bifurcation. A diagram whose files
# are not all there is skipped and says which are missing.
#   scripts/bifurcation_diagrams.sh [OUTDIR]     (default docs/diagrams)
set -uo pipefail
out=${1:-docs/diagrams}
fila=${FILA:-fila}
python=${PYTHON:-python3}
r=results
mkdir -p "$out"
plot() {                                   # plot NAME FILE=LABEL ...
  local name=$1; shift
  local missing=()
  for item in "$@"; do [[ -e ${item%%=*} ]] || missing+=("${item%%=*}"); done
  if ((${#missing[@]})); then echo "skipped $name: missing ${missing[*]}"; return; fi
  $fila plot bifurcation "$@" -o "$out/$name.png" && echo "wrote $out/$name.png"
}
plot study3_kappa0_pi2 $r/study3_steady_k002.h5=steady $r/study3_periodic_k2.h5=P1 \
  $r/study3_whirling_k2.h5="tilted whirling"
plot study3_kappa0_3pi4 $r/study3_steady_k003.h5=steady $r/study3_periodic_k3.h5=P1 \
  $r/study3_inplane_k3.h5="asymmetric in-plane beating (3D)"
plot study1_kappa0_3pi4_planar $r/study1_steady_k003.h5="steady (planar model)" \
  $r/study1_beating_k3.h5="asymmetric beating (planar model)"
plot study3_whirling_in_kappa0 $r/study3_whirling_f40_kappa0.h5="tilted whirling, f = 40" \
  $r/study3_whirling_f50_kappa0.h5="tilted whirling, f = 50" $r/study3_whirling_f70_kappa0.h5="tilted whirling, f = 70"
for b in 1.3 1.4; do
  k=$([[ $b == 1.3 ]] && echo 001 || echo 002)
  extra=()
  [[ $b == 1.3 ]] && extra=($r/study5_bp_b1.3.h5="elliptical whirling")
  plot study5_beta_$b $r/study5_steady_k$k.h5=steady $r/study5_inplane_b$b.h5="in-plane beating" \
    $r/study5_offplane_b$b.h5="off-plane beating" "${extra[@]}"
done
plot study6_beta_2 $r/study6_steady_b2.h5=steady $r/study6_inplane_b2.h5="asymmetric in-plane beating" \
  $r/study6_offplane_b2.h5="off-plane beating"
shopt -s nullglob
files=($r/study3_steady_k00*.h5 $r/study5_steady_k00*.h5 $r/study3_periodic_k*.h5 $r/study3_whirling_k*.h5
       $r/study3_inplane_k3.h5 $r/study1_beating_k3.h5 $r/study3_whirling_f*_kappa0.h5 $r/study5_*_b1.*.h5
       $r/study6_*_b2.h5)
$python scripts/bifurcation_table.py "${files[@]}" > "$out/bifurcations.md" && echo "wrote $out/bifurcations.md"
