"""Sweep throughput on 1 and 2 ranks, side by side in one run: the same grid into two fresh folders.

  python scripts/bench_sweep.py [-o benchmarks/bench_sweep.json]
Grid: kappa0 = 0, beta = 1, f = 20, 30, ..., 80 (7 points: steady and whirling), 15 tau minimum per
point. Reports wall time, cost per point and simulated tau per core-second (the sweep's own count).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

GRID = ["-fil_f", "20:80:10", "-sweep_t_min", 10, "-quiet"]


def run(ranks, folder):
    out = os.path.join(folder, f"map{ranks}.h5")
    summary = os.path.join(folder, f"map{ranks}.json")
    cmd = [sys.executable, "-m", "fila_petsc", "sweep", *map(str, GRID), "-o", out, "-summary", summary]
    if ranks > 1:
        cmd = ["mpiexec", "--oversubscribe", "-n", str(ranks)] + cmd
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env)
    wall = time.perf_counter() - t0
    with open(summary) as fh:
        s = json.load(fh)
    return {"ranks": ranks, "wall_s": wall, "points": s["computed_this_run"], "labels": s["labels"],
            "simulated_tau": s["simulated_tau_this_run"], "s_per_point_per_core": wall * ranks / s["computed_this_run"],
            "tau_per_core_s": s["simulated_tau_this_run"] / (wall * ranks)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", default="")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        rows = [run(1, folder), run(2, folder)]
    rows[1]["speedup"] = rows[0]["wall_s"] / rows[1]["wall_s"]
    for r in rows:
        print(f"{r['ranks']} rank(s): {r['wall_s']:.1f} s for {r['points']} points "
              f"({r['s_per_point_per_core']:.2f} core-s per point), {r['simulated_tau']:.0f} tau simulated, "
              f"{r['tau_per_core_s']:.3f} tau per core-second" + (f", speed-up {r['speedup']:.2f}" if "speedup" in r else ""))
    if a.o:
        with open(a.o, "w") as fh:
            json.dump({"grid": GRID, "runs": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
