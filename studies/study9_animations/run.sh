#!/usr/bin/env bash
# Study 9: animations of tilted whirling (pi/2, 1, 45), P1 (3pi/4, 1, 200), elliptical whirling
# (0, 1.2, 46) and asymmetric beating (3pi/4, 2, 40): an IVP of 20 tau from the perturbed upright state
# each (two side by side), then `fila plot animation` (MP4, H.264: the last period) and `fila plot
# trajectory` (snapshots), and the table of what each IVP settled into.
#   studies/study9_animations/run.sh [OUT]     (default results/study9; about 5 min on 2 cores)
# The movies are MP4, so ffmpeg is required (scripts/bootstrap.sh installs it with apt-get where it may).
# A rerun skips the finished IVPs.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study9}
. "$here/../setup.sh"
# fila plot animation would fall back to a GIF: these movies are meant as MP4
if ! command -v ffmpeg >/dev/null 2>&1 || ! command -v ffprobe >/dev/null 2>&1; then
    echo "study 9: the movies are MP4 and need ffmpeg and ffprobe (apt-get install ffmpeg)" >&2
    exit 1
fi
mkdir -p "$out"
states=("tilted_whirling 1.5707963267948966 1 45" "P1 2.356194490192345 1 200"
        "elliptical_whirling 0 1.2 46" "asymmetric_beating 2.356194490192345 2 40")
ivp() {
    read -r name kappa0 beta f <<< "$1"
    [ -f "$out/$name.h5" ] || "$fila" ivp -fil_kappa0 "$kappa0" -fil_beta "$beta" -fil_f "$f" -ivp_t_final 20 \
        -ivp_output_dt 0.002 -o "$out/$name.h5" -quiet
}
ivp "${states[0]}" & ivp "${states[1]}"; wait
ivp "${states[2]}" & ivp "${states[3]}"; wait
for entry in "${states[@]}"; do
    read -r name _ <<< "$entry"
    "$fila" plot animation "$out/$name.h5" -o "$out/$name.mp4"
    "$fila" plot trajectory "$out/$name.h5" -o "$out/$name.png"
done
"$py" "$here/report.py" "$out"
echo "study 9: $out/README.md"
