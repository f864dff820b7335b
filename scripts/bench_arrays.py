#!/usr/bin/env python3
"""The cost of an array's implicit step against its size and spacing, side by side in one run (one rank).

For M filaments (N = 20, f = 40, kappa0 = 0) in a line at spacing d, from the upright state with each
filament's perturbation forces, BDF2 at dt = 1e-3 tau: the wall time per step (median of `repeats` runs
of `steps` steps after the first 10), Broyden iterations per step, approximate Jacobians, and the time of
one coupled mobility product (median of 20) with its pair interactions per second; the ratio of the step
to one filament's. Then Broyden iterations per step against d for a pair and for 8 filaments; and, with
-ranks, `fila ivp -array_*` under `mpiexec -n R` (each rank a block of the filaments, the pairs of every
mobility product split between the ranks) for M = 16 and 32: the wall time of its steps and the parallel efficiency t_1 / (R t_R). Writes a
JSON record.

  python scripts/bench_arrays.py [-o results/bench_arrays.json] [-sizes 1,2,4,8,16,32,64] [-steps 20]
                                 [-ranks 1,2]
"""
import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.drivers.ivp import ivp_integrator
from fila_petsc.integrate.forcing import perturbation_forces
from fila_petsc.model.array import ArrayLayout, FilamentArray
from fila_petsc.model.filament import Filament
from fila_petsc.model.mobility import mobility_product
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time


def model(p, M, d):
    return Filament(p) if M == 1 else FilamentArray(p, ArrayLayout.line(M, d))


def step_cost(p, M, d, steps, repeats):
    """(median s per step, Broyden iterations per step, Jacobians) after 10 warm-up steps."""
    tau = relaxation_time(p)
    walls, iters, jacobians = [], [], []
    for _ in range(repeats):
        fil = model(p, M, d)
        integ = ivp_integrator(fil, 1e-3 * tau, 2)
        forces = perturbation_forces(p, 1, 0.1, None if M == 1 else M)
        integ.start(fil.upright())
        for _ in range(10):
            integ.step(forces)
        before, t0 = integ.total_iters, time.perf_counter()
        for _ in range(steps):
            integ.step()
        walls.append((time.perf_counter() - t0) / steps)
        iters.append((integ.total_iters - before) / steps)
        jacobians.append(integ.jacobians)
    return statistics.median(walls), statistics.median(iters), max(jacobians)


def product_cost(p, M, d):
    """(median s of one mobility product of the array's centres, pair interactions per second)."""
    fil = model(p, M, d)
    X = (fil.positions(fil.upright()) if M > 1 else fil.positions(fil.upright())[None]).reshape(-1, 3)
    X = X + np.random.default_rng(0).normal(scale=0.5, size=X.shape) * [1, 1, 0]
    loads = np.random.default_rng(1).normal(size=6 * len(X))
    times = []
    for _ in range(20):
        t0 = time.perf_counter()
        mobility_product(X, loads, p.a, p.eta, p.mobility)
        times.append(time.perf_counter() - t0)
    n = len(X)
    t = statistics.median(times)
    return t, n * (n - 1) / 2 / t


def shared_cost(M, ranks, t_final):
    """The wall time (s, the run's own: its steps) of `fila ivp` of M filaments at d = L/2 for t_final tau
    under `mpiexec -n ranks`."""
    fila = os.path.join(os.path.dirname(sys.executable), "fila")
    with tempfile.TemporaryDirectory() as scratch:
        summary = os.path.join(scratch, "s.json")
        cmd = ["mpiexec", "--oversubscribe", "-n", str(ranks), fila, "ivp", "-array_layout", "line", "-array_count",
               str(M), "-array_spacing", "22", "-fil_f", "40", "-ivp_t_final", str(t_final), "-summary", summary,
               "-quiet"]
        env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
        subprocess.run(cmd, check=True, env=env, capture_output=True)
        return json.loads(Path(summary).read_text())["wall_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", default="results/bench_arrays.json")
    ap.add_argument("-sizes", default="1,2,4,8,16,32,64")
    ap.add_argument("-steps", type=int, default=20)
    ap.add_argument("-repeats", type=int, default=3)
    ap.add_argument("-ranks", default="", help="rank counts for the shared IVP (e.g. 1,2); empty: not measured")
    args = ap.parse_args()
    p = FilamentParams(N=20, f=40.0)
    L = p.N * p.dL
    rows = []
    for M in map(int, args.sizes.split(",")):
        wall, its, jac = step_cost(p, M, 0.5 * L, args.steps, args.repeats)
        product, rate = product_cost(p, M, 0.5 * L)
        rows.append({"M": M, "s_per_step": wall, "broyden_per_step": its, "jacobians": jac,
                     "s_per_product": product, "pair_interactions_per_s": rate,
                     "max_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
        r = rows[-1]
        r["step_over_one"] = wall / rows[0]["s_per_step"]
        print(f"M = {M:3d}: {1e3 * wall:8.2f} ms a step ({r['step_over_one']:6.1f} x one), {its:.2f} Broyden "
              f"its a step, {jac} Jacobians; product {1e3 * product:7.3f} ms ({rate / 1e6:.1f} M pairs/s)",
              flush=True)
    spacing = []
    for M in (2, 8):
        for s in (0.25, 0.5, 1.0, 2.0, 4.0):
            _, its, _ = step_cost(p, M, s * L, args.steps, 1)
            spacing.append({"M": M, "d_over_L": s, "broyden_per_step": its})
            print(f"M = {M}, d = {s:g} L: {its:.2f} Broyden its a step", flush=True)
    shared = []
    for M in ((16, 32) if args.ranks else ()):
        walls = {R: statistics.median(shared_cost(M, R, 0.1) for _ in range(args.repeats))
                 for R in map(int, args.ranks.split(","))}
        for R, wall in walls.items():
            shared.append({"M": M, "ranks": R, "wall_s": wall, "efficiency": walls[min(walls)] / (R * wall)})
            print(f"M = {M}, {R} rank(s): {wall:.2f} s for 100 steps, efficiency {shared[-1]['efficiency']:.2f}",
                  flush=True)
    record = {"script": "scripts/bench_arrays.py", "params": p.as_dict(), "dt_tau": 1e-3, "order": 2,
              "spacing_of_sizes_over_L": 0.5, "sizes": rows, "spacing": spacing, "ranks": shared,
              "machine": {"processor": platform.processor() or platform.machine(), "python": platform.python_version()},
              "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
              "units": {"s_per_step": "s (wall, one rank)", "max_rss_MiB": "MiB (the process so far)"}}
    Path(args.o).parent.mkdir(parents=True, exist_ok=True)
    Path(args.o).write_text(json.dumps(record, indent=1))
    print(f"wrote {args.o}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
