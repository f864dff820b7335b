#!/usr/bin/env python3
"""The orbit engine, old and new side by side, in one run: period and leading-multiplier error against
wall time (orbit solve, six multipliers by SLEPc) for BDF2 with difference products (the old engine),
and the BDF maps of orders 2, 4, 5 and 6 with tangent-linear products.

Cases (N = 20, rpy-wall): whirling (0, 1, 40) in 3D, planar beating (0, 1, 40) and asymmetric beating
(3 pi/4, 2, 40) in the planar model. Reference: BDF6 at 400 and 800 steps extrapolated at order 6
(T + (T - T_coarser) / 63). Each configuration is solved from the same IVP-converged guess; wall times
are medians of --repeat runs.

Section "accuracy": `fila orbit -accuracy A` from the IVP file (the steps chosen, six multipliers),
one run each: the whole command's wall time, the period's actual error against the reference and its
estimate. Section "ranks": `fila orbit` on the asymmetric in-plane beating at (3 pi/4, 1, 40) in 3D, 80
steps in 8 segments (multiplier ~1e10), under mpiexec -n 1 and -n 2: medians of --repeat.

Usage: scripts/bench_orbit_engine.py [--json F] [--repeat 3] [--sections engine,accuracy,ranks]
       scripts/bench_orbit_engine.py --plot FIGURE.png --from F.json   (error against wall time, per case)
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.periodic import PeriodicProblem
from fila_petsc.solvers.accuracy import Accuracy
from fila_petsc.spectra.floquet import multipliers
from fila_petsc.states.guess import initial_guess
from fila_petsc.states.orbit import solve_orbit

CASES = {
    "whirling (0, 1, 40), 3D": FilamentParams(f=40),
    "planar beating (0, 1, 40), planar model": FilamentParams(f=40, planar=True),
    "asymmetric beating (3 pi/4, 2, 40), planar model": FilamentParams(f=40, kappa0=3 * np.pi / 4, beta=2,
                                                                       planar=True),
}
# (order, derivatives, steps per period)
CONFIGS = ([(2, "differences", n) for n in (200, 400, 800)] + [(2, "tangent", n) for n in (200, 400, 800)]
           + [(4, "tangent", n) for n in (50, 100, 200, 400)] + [(5, "tangent", n) for n in (25, 50, 100, 200, 400)]
           + [(6, "tangent", n) for n in (25, 50, 100, 200)])
REFERENCE = (6, "tangent", (400, 800))


ACCURACIES = (1e-6, 1e-9)
MPI_ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def fila(*args, ranks=0):
    """Run `fila ARGS` (under mpiexec -n ranks if ranks): its wall time (s)."""
    cmd = [sys.executable, "-m", "fila_petsc", *map(str, args)]
    if ranks:
        cmd = ["mpiexec", "--oversubscribe", "-n", str(ranks)] + cmd
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=MPI_ENV, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def ivp_file(p, workdir):
    path = os.path.join(workdir, f"ivp_{'planar' if p.planar else '3d'}_{p.kappa0:.3f}_{p.beta:g}.h5")
    fila("ivp", "-fil_f", p.f, "-fil_kappa0", p.kappa0, "-fil_beta", p.beta, "-fil_planar", str(p.planar).lower(),
         "-ivp_t_final", 10 if p.kappa0 else 6, "-ivp_dt", 0.002, "-ivp_output_dt", 0.005, "-quiet", "-o", path)
    return path


def ivp_guess(p, workdir):
    return initial_guess(ivp_file(p, workdir), p.N, 0.0)


def accuracy_rows(p, workdir, T_ref):
    path, rows = ivp_file(p, workdir), []
    for A in ACCURACIES:
        summary = os.path.join(workdir, f"acc_{A:g}.json")
        wall = fila("orbit", "-fil_f", p.f, "-fil_kappa0", p.kappa0, "-fil_beta", p.beta, "-fil_planar",
                    str(p.planar).lower(), "-orbit_init_file", path,
                    "-accuracy", A, "-summary", summary, "-quiet")
        with open(summary) as fh:
            s = json.load(fh)
        rows.append({"accuracy": A, "wall_s": wall, "steps": s["steps"], "period": s["period"],
                     "period_error": abs(s["period"] - T_ref) / T_ref,
                     "period_error_estimate": s["period_error_estimate"] / s["period"],
                     "multiplier_error_estimate": max(s["multiplier_error_estimate"]),
                     "multipliers_resolved": s["multipliers_resolved"]})
        print(f"  -accuracy {A:g}: {s['steps']} steps, period error {rows[-1]['period_error']:.1e} "
              f"(estimate {rows[-1]['period_error_estimate']:.1e}), {wall:.1f} s", flush=True)
    return rows


def ranks_rows(workdir, repeat):
    p = FilamentParams(kappa0=3 * np.pi / 4, f=40, planar=True)
    path, rows = ivp_file(p, workdir), []
    for ranks in (1, 2):
        walls = [fila("orbit", "-fil_kappa0", p.kappa0, "-fil_f", 40, "-fil_planar", "false", "-orbit_planar", "false",
                      "-orbit_init_file", path, "-orbit_steps", 80, "-orbit_segments", 8, "-eps_nev", 4,
                      "-quiet", ranks=ranks) for _ in range(repeat)]
        rows.append({"ranks": ranks, "wall_s": float(np.median(walls)), "walls_s": walls})
        print(f"  (3 pi/4, 1, 40) in 3D, 8 segments, {ranks} rank(s): median {rows[-1]['wall_s']:.1f} s", flush=True)
    rows[1]["speedup"] = rows[0]["wall_s"] / rows[1]["wall_s"]
    print(f"  speed-up on 2 ranks: {rows[1]['speedup']:.2f}", flush=True)
    return rows


def leading(mu):
    nontrivial = [z for z in mu if abs(z - 1) > 1e-3]
    return complex(max(nontrivial, key=abs))


def solve(p, q, T, order, derivatives, steps, accuracy=1e-10):
    problem = PeriodicProblem(p, steps=steps, accuracy=Accuracy(accuracy), derivatives=derivatives, order=order)
    t0 = time.perf_counter()
    point, info = solve_orbit(problem, q, T)
    t1 = time.perf_counter()
    mu, _, _ = multipliers(problem, point, nev=6)
    t2 = time.perf_counter()
    return point, {"order": order, "derivatives": derivatives, "steps": steps, "period": point.T,
                   "leading_multiplier": [leading(mu).real, leading(mu).imag],
                   "trivial_error": float(min(abs(z - 1) for z in mu)), "orbit_s": t1 - t0, "floquet_s": t2 - t1,
                   "newton": info["iterations"], "time_maps": info["time_maps"]}


def plot(results, figure):
    """Period and leading-multiplier error against the wall time (orbit solve + six multipliers), one
    line per engine, one column per case."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = {name: c for name, c in results["cases"].items() if isinstance(c, dict) and "rows" in c}
    fig, axes = plt.subplots(2, len(cases), figsize=(4.2 * len(cases), 7), squeeze=False)
    for col, (name, case) in enumerate(cases.items()):
        engines = {}
        for r in case["rows"]:
            engines.setdefault((r["order"], r["derivatives"]), []).append(r)
        for (order, derivatives), rows in engines.items():
            wall = [r["orbit_s"] + r["floquet_s"] for r in rows]
            label = f"BDF{order}, {'differences (old engine)' if derivatives == 'differences' else 'tangent'}"
            for row, key in ((0, "period_error"), (1, "multiplier_error")):
                axes[row, col].loglog(wall, [max(r[key], 1e-13) for r in rows], "o-", label=label)
        axes[0, col].set_title(name, fontsize=9)
        axes[1, col].set_xlabel("wall [s]: orbit (converged guess) + 6 multipliers")
        axes[0, col].set_ylabel("period error (relative)")
        axes[1, col].set_ylabel("leading multiplier error (relative)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the rows here")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sections", default="engine,accuracy,ranks")
    ap.add_argument("--plot", help="draw the engine rows of --from into this figure, and stop")
    ap.add_argument("--from", dest="source", help="a --json file of an earlier run (for --plot)")
    args = ap.parse_args()
    if args.plot:
        with open(args.source) as fh:
            plot(json.load(fh), args.plot)
        return
    sections = args.sections.split(",")
    out = {}
    with tempfile.TemporaryDirectory() as workdir:
        if "ranks" in sections:
            out["ranks"] = ranks_rows(workdir, args.repeat)
        for name, p in CASES.items():
            if not {"engine", "accuracy"} & set(sections):
                break
            q, T = ivp_guess(p, workdir)
            point, _ = solve_orbit(PeriodicProblem(p, steps=200), q, T)      # a common converged guess
            q, T = point.q, point.T
            ref = [solve(p, q, T, REFERENCE[0], REFERENCE[1], n)[1] for n in REFERENCE[2]]
            T_ref = ref[1]["period"] + (ref[1]["period"] - ref[0]["period"]) / 63
            mu_ref = complex(*ref[1]["leading_multiplier"])
            out[name] = {"reference_period": T_ref, "reference_multiplier": [mu_ref.real, mu_ref.imag]}
            if "accuracy" in sections:
                out[name]["accuracy"] = accuracy_rows(p, workdir, T_ref)
            rows = []
            for order, derivatives, steps in CONFIGS if "engine" in sections else ():
                runs = [solve(p, q, T, order, derivatives, steps)[1] for _ in range(args.repeat)]
                row = dict(runs[0], orbit_s=float(np.median([r["orbit_s"] for r in runs])),
                           floquet_s=float(np.median([r["floquet_s"] for r in runs])))
                row["period_error"] = abs(row["period"] - T_ref) / T_ref
                row["multiplier_error"] = abs(complex(*row["leading_multiplier"]) - mu_ref) / abs(mu_ref)
                rows.append(row)
                print(f"{name}: order {order} {derivatives:11s} n={steps:4d}: period error {row['period_error']:.2e}, "
                      f"multiplier error {row['multiplier_error']:.2e}, trivial {row['trivial_error']:.1e}, "
                      f"orbit {row['orbit_s']:.1f} s, Floquet {row['floquet_s']:.1f} s", flush=True)
            out[name]["rows"] = rows
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"units": {"period": "tau", "orbit_s": "s", "floquet_s": "s", "wall_s": "s",
                                 "period_error": "relative"}, "cases": out}, fh, indent=1)


if __name__ == "__main__":
    main()
