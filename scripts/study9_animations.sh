#!/usr/bin/env bash
# Study 9: animations of tilted whirling (pi/2, 1, 45), P1 (3pi/4, 1, 200), elliptical whirling
# (0, 1.2, 46) and asymmetric beating (3pi/4, 2, 40): an IVP from the perturbed upright state each,
# then `fila plot animation` (MP4 with ffmpeg, else GIF) and `fila plot trajectory` (snapshots).
#   scripts/study9_animations.sh [OUTDIR]    (default results/study9; ~3 minutes)
set -euo pipefail
out=${1:-results/study9}
fila=${FILA:-fila}
mkdir -p "$out"
while read -r name kappa0 beta f; do
  $fila ivp -fil_kappa0 "$kappa0" -fil_beta "$beta" -fil_f "$f" -ivp_t_final 20 -ivp_output_dt 0.002 \
      -o "$out/$name.h5" -summary "$out/$name.json" -quiet
  $fila plot animation "$out/$name.h5" -o "$out/$name.mp4"
  $fila plot trajectory "$out/$name.h5" -o "$out/$name.png"
done <<'LIST'
tilted_whirling 1.5707963267948966 1 45
P1 2.356194490192345 1 200
elliptical_whirling 0 1.2 46
asymmetric_beating 2.356194490192345 2 40
LIST
