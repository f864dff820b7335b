#!/usr/bin/env bash
# Set up (if needed) and run the default case: an IVP at (kappa0, beta, f) = (0, 1, 40), just above the
# first instability, written to results/default_ivp.h5 (+ .json summary, + .png picture).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
bin=$(dirname "$py")
mkdir -p "$root/results"
cd "$root"
"$bin/fila" ivp -options_file options/default_ivp.opts -o results/default_ivp.h5 -summary results/default_ivp.json "$@"
"$bin/fila" plot trajectory results/default_ivp.h5 -o results/default_ivp.png
