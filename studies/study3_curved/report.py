#!/usr/bin/env python3
"""Study 3's table at kappa0 = pi/4, pi/2 or 3pi/4: every located bifurcation of the bent steady branch
and of the periodic branches the study's command follows (type, f, bracket, unstable counts, the period
there), the windows where two periodic states are stable together, beside the paper's account; written
with the diagram into OUT/README.md."""
import sys
from pathlib import Path

import numpy as np

import fila_petsc

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tables import header, special_rows  # noqa: E402  the tables the studies share

BRANCHES = {"pi/4": [("steady.h5", "steady (bent)"), ("p1.h5", "P1"), ("whirl.h5", "tilted whirl")],
            "pi/2": [("steady.h5", "steady (bent)"), ("p1.h5", "P1"), ("whirl.h5", "tilted whirl")],
            "3pi/4": [("steady.h5", "steady (bent)"), ("p1.h5", "P1"),
                      ("inplane.h5", "asymmetric in-plane beating")]}
PAPER = {
    "pi/4": "P1 is born at the off-plane Hopf point and the tilted whirl from P1; whirling and P1 are "
            "bistable over a window of f, with the unstable states QP1 and QP1* between them (found by "
            "edge tracking: studies/study3_curved/findings.md).",
    "pi/2": "P1 and the tilted whirl, bistable over a window of f, with the unstable P3 (f = 80) and P3* "
            "(f = 90) between them (edge tracking: studies/study3_curved/findings.md).",
    "3pi/4": "The off-plane modes cross at f ≈ 17.8 (material frame): P1 is born there and is the stable "
             "state up to f = 200; asymmetric in-plane beating is unstable out of the plane, and no whirl "
             "remains.",
}


def stable_intervals(path):
    """The f intervals over which a branch is stable, in its own order: each run of stable points, its
    ends moved out to the located bifurcations where the branch gains and loses stability (the points
    can lie far apart, the bifurcations are located to 1e-3)."""
    branch = fila_petsc.load(path)
    lam = branch.lam
    stable = np.array([p.n_unstable == 0 for p in branch.points])
    runs, k = [], 0
    while k < len(lam):
        if not stable[k]:
            k += 1
            continue
        end = k
        while end + 1 < len(lam) and stable[end + 1]:
            end += 1
        lo, hi = lam[k], lam[end]
        for sp in branch.special:
            if sp["after_point"] == k and sp["n_after"] == 0:         # located between points k-1 and k
                lo = sp["lam"]
            if sp["after_point"] == end + 1 and sp["n_before"] == 0:  # between points end and end+1
                hi = sp["lam"]
        runs.append((min(lo, hi), max(lo, hi)))
        k = end + 1
    return runs


def rows(out, kappa0):
    lines, stretches = [header()], {}
    for name, label in BRANCHES[kappa0]:
        lines += special_rows(out / name, label)
        if name != "steady.h5":
            stretches[label] = stable_intervals(out / name)
    return "\n".join(lines), stretches


def overlaps(stretches):
    """Where two periodic branches are stable together (from their points: to a step's width)."""
    labels, found = list(stretches), []
    for i in range(len(labels)):
        for j in range(i + 1, len(labels)):
            for a0, a1 in stretches[labels[i]]:
                for b0, b1 in stretches[labels[j]]:
                    lo, hi = max(a0, b0), min(a1, b1)
                    if lo < hi:
                        found.append(f"- {labels[i]} and {labels[j]} both stable for {lo:.3f} < f < {hi:.3f} "
                                     "(between the bifurcations above)")
    return "\n".join(found) or "- no two periodic branches stable at the same f"


def main(out, kappa0):
    out = Path(out)
    table, stretches = rows(out, kappa0)
    periodic = ("P1 from the first Hopf point in 4 shooting segments (200 BDF2 steps a period); the tilted "
                "whirl switched onto at P1's first branch point by single shooting (100 steps)"
                if kappa0 != "3pi/4" else
                "P1 from the first Hopf point in 4 shooting segments (200 BDF2 steps a period); the asymmetric "
                "in-plane beating from the planar model's IVP at f = 40, solved in the plane with its off-plane "
                "multipliers over 8 segments of the BDF5 map (options/study3_inplane_stability_kappa0_3pi4.opts)")
    shown = {"pi/4": "π/4", "pi/2": "π/2", "3pi/4": "3π/4"}[kappa0]
    text = f"""# Study 3 at κ0 = {shown}: the bifurcation diagram in f

Written by `studies/study3_curved/run.sh {kappa0}`. β = 1, N = 20, ΔL = 2.2a, rpy-wall, material frame;
f in K_B/L², periods in τ. Pseudo-arclength continuation (`fila continue`): the bent steady branch from
f = 0 (eight eigenvalues a point); {periodic}; each bifurcation located by bisection in arclength to a
bracket of 1e-3 in f.

{table}

Bistability:
{overlaps(stretches)}

The paper: {PAPER[kappa0]}

![the diagram: mean bending energy and the leading eigenvalue or Floquet exponent against f](diagram.png)
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
