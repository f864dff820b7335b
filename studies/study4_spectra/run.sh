#!/usr/bin/env bash
# Study 4: the rightmost steady eigenvalues against f at kappa0 = 0 and 3 pi/4 (beta = 1), where each
# class of them crosses the imaginary axis beside the paper's values, and the pictures.
#   studies/study4_spectra/run.sh [OUT] [RANKS]     (default results/study4, 2 ranks; about 2 minutes)
# A rerun skips the finished points of each sweep (their files in OUT/*.h5.points) and redraws.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-results/study4}
ranks=${2:-2}
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
fila=$(dirname "$py")/fila
export OMPI_ALLOW_RUN_AS_ROOT=${OMPI_ALLOW_RUN_AS_ROOT:-1} OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=${OMPI_ALLOW_RUN_AS_ROOT_CONFIRM:-1}
mkdir -p "$out"
for k in 0 3pi4; do
    mpiexec --oversubscribe -n "$ranks" "$fila" spectrum -options_file "$root/options/study4_spectrum_kappa0_$k.opts" \
        -o "$out/spectrum_k$k.h5" -quiet
    "$fila" plot spectrum "$out/spectrum_k$k.h5" -o "$out/spectrum_k$k.png"
done
"$py" "$here/report.py" "$out"
echo "study 4: $out/README.md"
