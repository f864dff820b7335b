#!/usr/bin/env python3
"""What a coupling cutoff costs in accuracy and gains in speed (ArrayLayout.cutoff, `-array_cutoff`): a
line of filaments d apart with the pairs of filaments farther apart than R dropped from the mobility,
against the full coupling, for R = 1.01 d (nearest neighbours), 2.01 d, ... and no cutoff.

- The onset of the upright line (kappa0 = 0, beta = 1): the follower force where the rightmost eigenvalue
  of the array's Jacobian (central differences, step 1e-6 rad, at the upright state) crosses the
  imaginary axis, by the secant method to |Re lambda| < 1e-6 /tau; the mode's mirror parity and its
  in-plane share.
- The period of the line's in-phase whirling: every filament started from one filament's whirl (its IVP
  from the perturbed upright state), the line integrated, the period the mean time between upward zero
  crossings of the tips' y over the second half of the run.
- The cost per step of lines of M filaments (short IVPs, the median of repeats) with each cutoff, and
  its ratio to the full coupling's.

  python scripts/array_cutoff.py [-o results/array_cutoff.json] [-N 20] [-M 8] [-spacing 0.5]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.model.array import ArrayLayout, FilamentArray
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time, rhs_jacobian

H = 1e-6


def line(M, d, R):
    base = ArrayLayout.line(M, d)
    return ArrayLayout(base.bases, base.angles, R)


def rightmost(p, layout):
    """The rightmost eigenvalue (1/tau) of the upright array's Jacobian, its mirror parity and in-plane share."""
    arr = FilamentArray(p, layout, rtol=1e-14)
    lam, V = np.linalg.eig(rhs_jacobian(arr, arr.upright(), H) * relaxation_time(p))
    k = int(np.argmax(lam.real))
    v = V[:, k]
    parity = arr.mirror_parity(arr.upright(), v[:, None])
    share = float(np.sum(np.abs(v.reshape(-1, 3)[:, 1]) ** 2) / np.sum(np.abs(v) ** 2))
    return complex(lam[k]), (None if parity is None else parity[0]), share


def onset(N, layout, f0=33.0, f1=36.0, tol=1e-6):
    """The f of the crossing (secant), Im lambda there, its parity and in-plane share, and the Jacobians taken."""
    p = FilamentParams(N=N, kappa0=0.0, beta=1.0)
    g0, g1 = rightmost(p.with_(f=f0), layout)[0], rightmost(p.with_(f=f1), layout)
    count = 2
    while abs(g1[0].real) > tol:
        if count == 14:
            raise RuntimeError(f"the secant did not reach |Re lambda| < {tol:g} (last f = {f1:.6f})")
        f0, f1, g0 = f1, f1 - g1[0].real * (f1 - f0) / (g1[0].real - g0.real), g1[0]
        g1, count = rightmost(p.with_(f=f1), layout), count + 1
    return {"f": f1, "frequency": abs(g1[0].imag), "mirror_parity": g1[1], "in_plane_share": g1[2],
            "jacobians": count}


def whirl_period(N, layout, f, t_run, dt):
    """The in-phase whirl's period [tau] (mean over filaments) and the spread of the filaments' periods."""
    p = FilamentParams(N=N, f=f)
    one = fila_petsc.ivp(p, t_final=20.0, dt=dt, output_dt=1.0)
    q0 = np.stack([one.q[-1]] * layout.M)
    run = fila_petsc.ivp(p, q0=q0, layout=layout, t_final=t_run, dt=dt, output_dt=dt * 5)
    t, y = run.t, run.tip[:, :, 1]
    late = t >= 0.5 * t_run
    periods = []
    for m in range(layout.M):
        s = y[late, m]
        up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
        tl = t[late]
        cross = tl[up] - s[up] * (tl[up + 1] - tl[up]) / (s[up + 1] - s[up])      # linear interpolation
        periods.append(float(np.mean(np.diff(cross))))
    return float(np.mean(periods)), float(np.max(periods) - np.min(periods))


def step_cost(N, M, d, R, repeats=3, steps=20):
    """The median wall time per step [s] of an IVP of a line of M, and its Broyden iterations per step."""
    p = FilamentParams(N=N, f=40.0)
    layout, dt = line(M, d, R), 1e-3
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = fila_petsc.ivp(p, layout=layout, t_final=steps * dt, dt=dt, output_dt=steps * dt)
        times.append((time.perf_counter() - t0) / steps)
    return float(np.median(times)), run.summary.get("broyden_iterations", 0) / steps


def label(cutoff_over_d):
    return "full" if cutoff_over_d is None else f"R = {cutoff_over_d:g} d"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", default="results/array_cutoff.json")
    ap.add_argument("-N", type=int, default=20)
    ap.add_argument("-M", type=int, default=8, help="filaments of the line whose onset is found")
    ap.add_argument("-M_whirl", type=int, default=4, help="filaments of the whirling line")
    ap.add_argument("-spacing", type=float, default=0.5, help="d in units of L = N dL")
    ap.add_argument("-cutoffs", default="1.01,2.01,3.01", help="R in units of d (the full coupling besides)")
    ap.add_argument("-sizes", default="16,64", help="M of the lines whose cost per step is timed")
    ap.add_argument("-whirl_f", type=float, default=40.0)
    ap.add_argument("-whirl_time", type=float, default=6.0, help="tau")
    ap.add_argument("-dt", type=float, default=1e-3, help="tau")
    args = ap.parse_args()
    L = args.N * FilamentParams(N=args.N).dL
    d = args.spacing * L
    cutoffs = [float(c) for c in args.cutoffs.split(",")] + [np.inf]
    t0 = time.perf_counter()
    rows = []
    for c in cutoffs:
        row = {"cutoff_over_d": None if np.isinf(c) else c}
        row["onset"] = onset(args.N, line(args.M, d, c * d))
        row["whirl_period"], row["whirl_period_spread"] = whirl_period(args.N, line(args.M_whirl, d, c * d),
                                                                       args.whirl_f, args.whirl_time, args.dt)
        rows.append(row)
        print(f"{label(row['cutoff_over_d'])}: onset f = {row['onset']['f']:.5f} "
              f"(parity {row['onset']['mirror_parity']}, in-plane {row['onset']['in_plane_share']:.3f}), "
              f"whirl period {row['whirl_period']:.6f} tau ({time.perf_counter() - t0:.0f} s)", flush=True)
    full = rows[-1]
    for row in rows:
        row["onset_error"] = row["onset"]["f"] - full["onset"]["f"]
        row["whirl_period_relative_error"] = row["whirl_period"] / full["whirl_period"] - 1.0
    costs = []
    for M in map(int, args.sizes.split(",")):
        for c in cutoffs:
            s, broyden = step_cost(args.N, M, d, c * d)
            costs.append({"M": M, "cutoff_over_d": None if np.isinf(c) else c, "s_per_step": s,
                          "broyden_per_step": broyden})
        ref = costs[-1]["s_per_step"]
        for entry in costs[-len(cutoffs):]:
            entry["speedup"] = ref / entry["s_per_step"]
        print(f"M = {M}: " + ", ".join(f"{label(e['cutoff_over_d'])} {e['s_per_step'] * 1e3:.1f} ms"
                                       for e in costs[-len(cutoffs):]), flush=True)
    record = {"script": "scripts/array_cutoff.py", "N": args.N, "L": L, "d": d, "M_onset": args.M,
              "M_whirl": args.M_whirl, "whirl_f": args.whirl_f, "whirl_time": args.whirl_time, "dt": args.dt,
              "rows": rows, "costs": costs, "wall_s": time.perf_counter() - t0,
              "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
              "units": {"f": "K_B/L^2", "d": "a", "L": "a", "frequency": "1/tau", "whirl_period": "tau",
                        "dt": "tau", "s_per_step": "s (wall, one rank)", "cutoff_over_d": "- (None: no cutoff)"}}
    Path(args.o).parent.mkdir(parents=True, exist_ok=True)
    Path(args.o).write_text(json.dumps(record, indent=1))
    print(f"wrote {args.o}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
