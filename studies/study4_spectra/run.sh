#!/usr/bin/env bash
# Study 4: the rightmost steady eigenvalues against f at kappa0 = 0 and 3 pi/4 (beta = 1), where each
# class of them crosses the imaginary axis beside the paper's values, and the pictures.
#   studies/study4_spectra/run.sh [OUT] [RANKS]     (default results/study4, 2 ranks; under a minute)
# A rerun skips the finished points of each sweep (their files in OUT/*.h5.points) and redraws.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${1:-results/study4}
ranks=${2:-2}
. "$here/../setup.sh"
mkdir -p "$out"
for k in 0 3pi4; do
    run spectrum -options_file "$root/options/study4_spectrum_kappa0_$k.opts" -o "$out/spectrum_k$k.h5"
    "$fila" plot spectrum "$out/spectrum_k$k.h5" -o "$out/spectrum_k$k.png"
done
"$py" "$here/report.py" "$out"
echo "study 4: $out/README.md"
