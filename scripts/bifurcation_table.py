#!/usr/bin/env python3
"""Markdown table of every located bifurcation in branch files: type, parameter, period, frequency.

    python scripts/bifurcation_table.py results/study3_steady_k*.h5 > table.md
Steady Hopf points: the period 2 pi / omega of the critical pair; periodic branches: the orbit's period.
Each type is decided again by the current rule (continuation.branch.reclassify) from what the file stores,
so that files written before a change of the rule are reported by it; a changed type says what was stored.
"""
import sys

import numpy as np

from fila_petsc.continuation.branch import reclassify
from fila_petsc.io.branch_file import read_branch


def stored_type(meta, pts, s):
    kind = reclassify(meta, pts, s)
    return kind if kind == s["type"] else f"{kind} (stored: {s['type']})"


def rows(path):
    meta, params, pts, special = read_branch(path)
    for s in special:
        lam = s["eigenvalues"]
        if meta["branch"] == "steady":
            k = int(np.argmin(np.abs(lam.real)))
            omega = abs(lam[k].imag)
            T = 2 * np.pi / omega if omega > 1e-9 else np.nan
        else:
            T = float(s["T"])
        yield (meta["branch"], params, meta["param"], s, T, stored_type(meta, pts, s))


def main(paths):
    print("| branch | κ0 | β | type | parameter | bracket | unstable | period [τ] | frequency 1/T [1/τ] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in paths:
        for branch, params, name, s, T, kind in rows(path):
            lo, hi = sorted(s["lam_bracket"])
            freq = f"{1 / T:.4f}" if np.isfinite(T) else "–"
            period = f"{T:.5f}" if np.isfinite(T) else "–"
            if name != "f":                    # a branch in kappa0 or beta: at fixed f, its start value shown
                branch = f"{branch} (f = {params['f']:g})"
            print(f"| {branch} | {params['kappa0']:.4f} | {params['beta']:g} | {kind} | {name} = "
                  f"{float(s['lam']):.3f} | [{lo:.4f}, {hi:.4f}] | {s['n_before']} → {s['n_after']} | {period} | {freq} |")


if __name__ == "__main__":
    main(sys.argv[1:])
