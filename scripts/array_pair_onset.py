#!/usr/bin/env python3
"""The onset of motion of a pair of upright filaments (kappa0 = 0, beta = 1) against their spacing d: for
each class of mode, the follower force at which its leading eigenvalue crosses the imaginary axis, and
which goes first.

Two filaments stand at (+-d/2, 0), both with the rest plane (x, z). The upright pair is steady for any f
(each filament in static equilibrium), and its linearisation splits exactly by two symmetries: the plane
of a mode (rotations about y: beating in the (x, z) plane through both bases; about x: in the (y, z)
plane, side by side) and the exchange of the two filaments (the mirror x -> -x between them: in phase,
w2 = sigma w1, or in antiphase, w2 = -sigma w1, sigma = diag(1, -1, -1) on each rotation vector). The
Jacobian of the array's right-hand side is taken by central differences (step 1e-6 rad) at the upright
state, its block on each class's subspace gives that class's eigenvalues (the part of the Jacobian that
leaves a class is recorded: zero to round-off), and each class's critical force is found by the secant
method on its leading real part to |Re lambda| < 1e-6 /tau. One filament alone crosses at
f* = 35.275 (its double Hopf point). Writes a JSON record and a figure.

  python scripts/array_pair_onset.py [-o results/array_pair_onset.json] [-figure FILE.png] [-N 20]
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

CLASSES = ("xz in phase", "xz mirror-symmetric", "yz in phase", "yz antiphase")
SIGMA = np.array([1.0, -1.0, -1.0])      # the mirror x -> -x on a rotation vector (axial: -S w)
H = 1e-6


def class_basis(cls, n_links):
    """Orthonormal columns spanning a class: filament 1's rotations about y (xz) or about x and z (yz),
    filament 2's the mirror image (w2 = sigma w1) or its negative, whichever the class's name says."""
    plane, kind = cls.split(" ", 1)
    axes = (1,) if plane == "xz" else (0, 2)
    # w2 = sigma w1 is mirror-symmetric; for xz rotations (about y) its negative is the same motion in the lab
    sign = {"xz": {"in phase": -1.0, "mirror-symmetric": 1.0},
            "yz": {"in phase": 1.0, "antiphase": -1.0}}[plane][kind]
    cols = []
    for i in range(n_links):
        for c in axes:
            v = np.zeros((2, n_links, 3))
            v[0, i, c] = 1.0
            v[1, i, c] = sign * SIGMA[c]
            cols.append(v.ravel() / np.sqrt(2.0))
    return np.array(cols).T


def leading_by_class(params, d):
    """The rightmost eigenvalue (1/tau) of each class at the upright pair d apart, of the Jacobian's block
    on the class, and the largest share of the Jacobian that leaves its class (zero: the blocks exact)."""
    arr = FilamentArray(params, ArrayLayout.line(2, d), rtol=1e-14)
    J = rhs_jacobian(arr, arr.upright(), H) * relaxation_time(params)
    best, leak = {}, 0.0
    for cls in CLASSES:
        B = class_basis(cls, params.N - 1)
        block = B.T @ J @ B
        leak = max(leak, float(np.max(np.abs(J @ B - B @ block))))       # zero where the class is invariant
        lam = np.linalg.eigvals(block)
        best[cls] = complex(lam[np.argmax(lam.real)])
    return best, leak / float(np.max(np.abs(J)))


def critical_force(N, d, cls, f0=34.0, f1=37.0, tol=1e-6):
    """The f where class `cls`'s leading real part crosses zero (secant): (f, |Im lambda| there [1/tau],
    Jacobians taken, the largest leak out of the classes)."""
    p = FilamentParams(N=N, kappa0=0.0, beta=1.0)
    (g0, leak0), (g1, leak1) = (leading_by_class(p.with_(f=f), d) for f in (f0, f1))
    g0, g1, leak, count = g0[cls], g1[cls], max(leak0, leak1), 2
    while abs(g1.real) > tol:
        if count == 12:
            raise RuntimeError(f"{cls} at d = {d:g} a: the secant did not reach |Re lambda| < {tol:g} in 12 "
                               f"Jacobians (last f = {f1:.6f}, Re lambda = {g1.real:.2e} /tau)")
        f0, f1, g0 = f1, f1 - g1.real * (f1 - f0) / (g1.real - g0.real), g1
        best, more = leading_by_class(p.with_(f=f1), d)
        g1, leak, count = best[cls], max(leak, more), count + 1
    return f1, abs(g1.imag), count, leak


def single_onset(N, tol=1e-6):
    """One filament's crossing by the same differences (the check of the method against 35.275)."""
    p = FilamentParams(N=N, kappa0=0.0)

    def lead(f):
        arr = FilamentArray(p.with_(f=f), ArrayLayout.line(1, 0.0))
        return np.max(np.linalg.eigvals(rhs_jacobian(arr, arr.upright(), H) * relaxation_time(p)).real)
    f0, f1 = 34.0, 37.0
    g0, g1 = lead(f0), lead(f1)
    for _ in range(12):
        if abs(g1) <= tol:
            return f1
        f0, f1, g0 = f1, f1 - g1 * (f1 - f0) / (g1 - g0), g1
        g1 = lead(f1)
    raise RuntimeError(f"one filament: the secant did not reach |Re lambda| < {tol:g} in 12 Jacobians")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", default="results/array_pair_onset.json")
    ap.add_argument("-figure", default="")
    ap.add_argument("-N", type=int, default=20)
    ap.add_argument("-spacings", default="0.25,0.5,1,2,4,8,16", help="d in units of L = N dL")
    args = ap.parse_args()
    L = args.N * FilamentParams(N=args.N).dL
    t0 = time.perf_counter()
    alone = single_onset(args.N)
    rows = []
    for s in map(float, args.spacings.split(",")):
        row = {"d_over_L": s, "d": s * L}
        for cls in CLASSES:
            f, omega, jacobians, leak = critical_force(args.N, s * L, cls)
            row[cls] = {"f": f, "frequency": omega, "jacobians": jacobians, "leak": leak}
        row["first"] = min(CLASSES, key=lambda c: row[c]["f"])
        rows.append(row)
        print(f"d = {s:g} L: " + ", ".join(f"{c} {row[c]['f']:.4f}" for c in CLASSES) + f"; first: {row['first']}"
              f" ({time.perf_counter() - t0:.0f} s)", flush=True)
    far = [r for r in rows if r["d_over_L"] >= 4]
    slopes = {}
    if len(far) >= 2:
        for cls in CLASSES:
            x = np.log([r["d"] for r in far])
            y = np.log([abs(r[cls]["f"] - alone) for r in far])
            slopes[cls] = float(np.polyfit(x, y, 1)[0])
    record = {"script": "scripts/array_pair_onset.py", "N": args.N, "L": L, "single_filament_f_star": alone,
              "rows": rows, "decay_exponents_d_ge_4L": slopes, "wall_s": time.perf_counter() - t0,
              "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
              "units": {"f": "K_B/L^2", "d": "a", "frequency": "1/tau (Im lambda at the crossing)"}}
    Path(args.o).parent.mkdir(parents=True, exist_ok=True)
    Path(args.o).write_text(json.dumps(record, indent=1))
    print(f"one filament: f* = {alone:.4f}; decay exponents of |f*(d) - f*| for d >= 4 L: "
          + ", ".join(f"{c} {v:.2f}" for c, v in slopes.items()) + f"; wrote {args.o}")
    if args.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4))
        d = [r["d_over_L"] for r in rows]
        for cls, mark in zip(CLASSES, "os^v"):
            ax.plot(d, [r[cls]["f"] for r in rows], marker=mark, label=cls)
        ax.axhline(alone, color="k", lw=0.8, ls="--", label=f"one filament {alone:.3f}")
        ax.set_xscale("log")
        ax.set_xlabel("spacing d / L")
        ax.set_ylabel("critical follower force f [K_B/L^2]")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
