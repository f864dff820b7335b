#!/usr/bin/env python3
"""fila's integrator at equal error against scipy.integrate.solve_ivp, side by side in one run (results:
docs/benchmarks.md). The tip after 1 tau (N = 20, rpy-wall, f = 40, from a bent state with small random
kinks, no forcing): fila's fixed-step BDF of orders 2, 4, 5 and 6 as `fila ivp -ivp_order k` runs them
(above order 2, the first IVP_START_STEPS steps extrapolated backward Euler) against Radau, BDF and
LSODA on the same compiled right-hand side. scipy integrates the Lie-algebra increments about the start
(dw/dt = dexp^-1_w(Omega)) with its own difference Jacobians, atol = rtol/100, rtol lowered by 3x until
the target is met; fila's steps are the fewest of a doubling and scaling search that meet it (at most
40000 steps per tau). Reference: Radau at rtol 1e-12 (its distance to rtol 1e-11 is printed). Times are
medians of --repeat rounds, every method timed once a round: compare ratios. Rows: target, fila_wall_s
(the fastest order), fila_order, scipy_best_wall_s, scipy_method, and each method's details.

Usage: scripts/bench_accuracy.py [--json F] [--targets 1e-6 1e-8] [--repeat 5]
"""
import argparse
import json
import platform
import time

import fila_petsc  # noqa: F401  first: one BLAS thread for fila's LAPACK and scipy's alike, set before numpy loads BLAS
import numpy as np

from fila_petsc.cli.groups import IVP_OPTIONS
from fila_petsc.drivers.ivp import IVP_START_STEPS, ivp_integrator
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.quaternion import dexpinv
from fila_petsc.model.tau import relaxation_time

SCIPY_METHODS = ("Radau", "BDF", "LSODA")
MAX_STEPS = 40000      # per tau: order 2 would need ~2e5 at 1e-8 (error ~ 265 / n^2)
FILA_ORDERS = (2, 4, 5, 6)


def interleaved_times(runs, repeat):
    """The median wall time of each run, timed in turn, round after round: on a machine whose speed drifts
    every method sees the same drift."""
    out = {name: [] for name in runs}
    for _ in range(repeat):
        for name, fn in runs.items():
            t = time.perf_counter()
            fn()
            out[name].append(time.perf_counter() - t)
    return {name: float(np.median(v)) for name, v in out.items()}


def setup():
    p = FilamentParams(N=20, f=40)
    fil = Filament(p)
    rng = np.random.default_rng(3)
    return fil, relaxation_time(p), fil.perturb(fil.arc(turning=0.5), 0.002 * rng.standard_normal(fil.ndof))


IVP_TOL = next(o.default for o in IVP_OPTIONS if o.name == "ivp_tol")


def fila_tip(fil, q0, T, steps, order, start_steps=IVP_START_STEPS):
    """The tip after T with `steps` steps of BDF `order`, started and solved as `fila ivp` does by default
    (above order 2, start_steps extrapolated backward-Euler steps, None: the fewest, order - 1; Broyden
    to -ivp_tol's default)."""
    integ = ivp_integrator(fil, T / steps, order, start_steps, tol=IVP_TOL)
    integ.start(q0)
    for _ in range(steps):
        integ.step()
    return fil.tip(integ.q)


def scipy_tip(fil, q0, T, method, rtol):
    from scipy.integrate import solve_ivp

    def f(_, w):
        om = fil.rhs(fil.perturb(q0, w)).reshape(-1, 3)
        return dexpinv(w.reshape(-1, 3), om).ravel()
    sol = solve_ivp(f, (0, T), np.zeros(fil.ndof), method=method, rtol=rtol, atol=rtol * 1e-2)
    return fil.tip(fil.perturb(q0, sol.y[:, -1])), sol.nfev


def fewest_steps(err, order, target):
    """The fewest steps of the given order whose error err(n) meets the target: from n = 25, doubled until
    met, then cut by 15 % while it still is; None beyond MAX_STEPS."""
    n = 25
    while err(n) > target:
        n *= 2
        if n > MAX_STEPS:
            return None
    while n > 10:
        trial = int(n * 0.85)
        if err(trial) > target:
            break
        n = trial
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=float, nargs="+", default=[1e-6, 1e-8])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    fil, T, q0 = setup()
    reference, coarser = scipy_tip(fil, q0, T, "Radau", 1e-12)[0], scipy_tip(fil, q0, T, "Radau", 1e-11)[0]
    scale = np.linalg.norm(reference)
    print(f"reference: Radau at rtol 1e-12; its distance to rtol 1e-11: "
          f"{np.linalg.norm(reference - coarser) / scale:.1e} (relative)", flush=True)

    def rel_err(tip):
        return float(np.linalg.norm(tip - reference) / scale)
    # why fila ivp starts with IVP_START_STEPS: the error at 1600 steps per tau with the fewest start steps
    start = {f"BDF{k}": {"fewest": rel_err(fila_tip(fil, q0, T, 1600, k, None)),
                         str(IVP_START_STEPS): rel_err(fila_tip(fil, q0, T, 1600, k))} for k in (4, 5)}
    print("start steps, error at 1600 steps per tau: " + "; ".join(
        f"{name}: {e['fewest']:.2e} with order - 1, {e[str(IVP_START_STEPS)]:.2e} with {IVP_START_STEPS}"
        for name, e in start.items()), flush=True)
    rows = []
    for target in a.targets:
        row, runs = {"target": target}, {}
        for order in FILA_ORDERS:
            n = fewest_steps(lambda m: rel_err(fila_tip(fil, q0, T, m, order)), order, target)
            if n is None:
                row[f"fila_order{order}"] = {"reached_target": False, "max_steps": MAX_STEPS}
                continue
            row[f"fila_order{order}"] = {"steps": n, "rel_err": rel_err(fila_tip(fil, q0, T, n, order))}
            runs[f"fila_order{order}"] = lambda n=n, order=order: fila_tip(fil, q0, T, n, order)
        for method in SCIPY_METHODS:
            rtol = 1e-2
            while rtol > 1e-14 and rel_err(scipy_tip(fil, q0, T, method, rtol)[0]) > target:
                rtol /= 3
            if rtol <= 1e-14:
                row[method] = {"reached_target": False}
                continue
            tip, nfev = scipy_tip(fil, q0, T, method, rtol)
            row[method] = {"rtol": rtol, "rel_err": rel_err(tip), "nfev": nfev}
            runs[method] = lambda method=method, rtol=rtol: scipy_tip(fil, q0, T, method, rtol)
        for name, wall in interleaved_times(runs, a.repeat).items():
            row[name]["wall_s"] = wall
        fila_best = min((row[f"fila_order{o}"]["wall_s"], o) for o in FILA_ORDERS if "wall_s" in row[f"fila_order{o}"])
        scipy_best = min((row[m]["wall_s"], m) for m in SCIPY_METHODS if "wall_s" in row[m])
        row.update(fila_wall_s=fila_best[0], fila_order=fila_best[1], scipy_best_wall_s=scipy_best[0],
                   scipy_method=scipy_best[1], speedup=scipy_best[0] / fila_best[0])
        rows.append(row)
        print(f"target {target:.0e}: " + "; ".join(
            f"BDF{o} {row[f'fila_order{o}']['steps']} steps {row[f'fila_order{o}']['wall_s']:.3f} s"
            if "wall_s" in row[f"fila_order{o}"] else f"BDF{o} not within {MAX_STEPS} steps"
            for o in FILA_ORDERS) + "; " + "; ".join(
            f"{m} {row[m]['wall_s']:.3f} s (rtol {row[m]['rtol']:.1e})" if "wall_s" in row[m] else f"{m} not reached"
            for m in SCIPY_METHODS) + f"; best scipy / fila: {row['speedup']:.2f}", flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"machine": platform.platform(), "case": "tip after 1 tau, N = 20, rpy-wall, f = 40",
                       "units": {"wall_s": "s", "rel_err": "relative to |tip|"}, "start_steps_at_1600": start,
                       "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
