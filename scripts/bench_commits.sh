#!/usr/bin/env bash
# Two commits' orbit engines side by side in one run (docs/benchmarks.md): `fila orbit -accuracy A`
# from the same IVP files (whirling (0, 1, 40) in 3D, planar beating (0, 1, 40) in the planar model),
# each commit checked out into its own worktree and built there, the runs one after the other.
#
#   scripts/bench_commits.sh OLD NEW [ACCURACY]     e.g. scripts/bench_commits.sh fac9bff HEAD 1e-6
#
# Prints per case and commit the wall time of the whole command, the period and its error estimate;
# the summaries stay in the work folder it names. Needs the set-up of scripts/bootstrap.sh.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
[ $# -ge 2 ] || { echo "usage: scripts/bench_commits.sh OLD NEW [ACCURACY]" >&2; exit 2; }
old=$1 new=$2 accuracy=${3:-1e-6}
py=$("$root/scripts/bootstrap.sh" | tail -n 1)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d /tmp/fila-bench-commits.XXXXXX)
echo "bench_commits: $old against $new at -accuracy $accuracy in $work"
for c in "$old" "$new"; do
  git -C "$root" worktree add -q --detach "$work/$c" "$c"
  (cd "$work/$c" && "$py" setup.py build_ext --inplace >/dev/null 2>&1)
done
trap 'for c in "$old" "$new"; do git -C "$root" worktree remove --force "$work/$c"; done' EXIT
fila() { (cd "$work/$1" && PYTHONPATH="$work/$1" "$py" -m fila_petsc "${@:2}"); }
fila "$new" ivp -fil_f 40 -ivp_t_final 6 -ivp_dt 0.002 -ivp_output_dt 0.005 -quiet -o "$work/ivp_3d.h5"
fila "$new" ivp -fil_f 40 -fil_planar true -ivp_t_final 6 -ivp_dt 0.002 -ivp_output_dt 0.005 -quiet \
  -o "$work/ivp_planar.h5"
for case in 3d planar; do
  planar=$([ $case = planar ] && echo true || echo false)
  for c in "$old" "$new"; do
    summary="$work/${case}_$c.json"
    t0=$(date +%s.%N)
    fila "$c" orbit -fil_f 40 -fil_planar $planar -orbit_init_file "$work/ivp_$case.h5" -accuracy "$accuracy" \
      -summary "$summary" -quiet -o "$work/${case}_$c.h5"
    t1=$(date +%s.%N)
    "$py" -c 'import json, sys
s = json.load(open(sys.argv[1]))
T, e, fl = s["period"], s["period_error_estimate"] / s["period"], s.get("floquet_slepc_wall_s", 0.0)
wall = float(sys.argv[5]) - float(sys.argv[4])
print(f"{sys.argv[2]:7s} {sys.argv[3]:10s} wall {wall:7.1f} s  T = {T:.10f} tau  estimate {e:.1e}  Floquet {fl:.1f} s")' \
      "$summary" "$case" "$c" "$t0" "$t1"
  done
done
