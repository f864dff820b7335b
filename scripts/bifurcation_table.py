#!/usr/bin/env python3
"""Markdown table of every located bifurcation in branch files: type, parameter, period, frequency.

    python scripts/bifurcation_table.py results/study3_steady_k*.h5 > table.md
Steady Hopf points: the period 2 pi / omega of the critical pair; periodic branches: the orbit's period.
"""
import sys

import numpy as np

from fila_petsc.io.branch_file import read_branch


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
        yield (meta["branch"], params, meta["param"], s, T)


def main(paths):
    print("| branch | κ0 | β | type | parameter | bracket | unstable | period [τ] | frequency 1/T [1/τ] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in paths:
        for branch, params, name, s, T in rows(path):
            lo, hi = sorted(s["lam_bracket"])
            freq = f"{1 / T:.4f}" if np.isfinite(T) else "–"
            period = f"{T:.5f}" if np.isfinite(T) else "–"
            print(f"| {branch} | {params['kappa0']:.4f} | {params['beta']:g} | {s['type']} | {name} = "
                  f"{float(s['lam']):.3f} | [{lo:.4f}, {hi:.4f}] | {s['n_before']} → {s['n_after']} | {period} | {freq} |")


if __name__ == "__main__":
    main(sys.argv[1:])
