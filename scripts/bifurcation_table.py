#!/usr/bin/env python3
"""Markdown table of every located bifurcation in branch files: type, parameter, period, frequency.

    python scripts/bifurcation_table.py results/study3_steady_k*.h5 > table.md
Steady Hopf points: the period 2 pi / omega of the critical pair; periodic branches: the orbit's period.
Each type is decided again by the current rule (continuation.branch.reclassify) from what the file stores,
so that files written before a change of the rule are reported by it; a changed type says what was stored.
Every file is read before anything is printed: a missing, unreadable or foreign file ends with one line on
stderr ('bifurcation_table.py: FILE: what is wrong (expected)') and status 2, and no table.
"""
import sys

import numpy as np

from fila_petsc.cli.plot import BRANCH, PlotError, one_line, open_checked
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


def table(paths):
    """The table's lines; PlotError naming the file that cannot be read."""
    lines = ["| branch | κ0 | β | type | parameter | bracket | unstable | period [τ] | frequency 1/T [1/τ] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for path in paths:
        open_checked(path, (BRANCH,))
        try:
            found = list(rows(path))
        except (OSError, KeyError, ValueError) as err:
            raise PlotError(path, f"cannot be read: {type(err).__name__}: {one_line(err)}",
                            "expected a complete, undamaged branch file") from None
        for branch, params, name, s, T, kind in found:
            lo, hi = sorted(s["lam_bracket"])
            freq = f"{1 / T:.4f}" if np.isfinite(T) else "–"
            period = f"{T:.5f}" if np.isfinite(T) else "–"
            if name != "f":                    # a branch in kappa0 or beta: at fixed f, its start value shown
                branch = f"{branch} (f = {params['f']:g})"
            lines.append(f"| {branch} | {params['kappa0']:.4f} | {params['beta']:g} | {kind} | {name} = "
                         f"{float(s['lam']):.3f} | [{lo:.4f}, {hi:.4f}] | {s['n_before']} → {s['n_after']} | "
                         f"{period} | {freq} |")
    return lines


def main(paths):
    if not paths:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    try:
        lines = table(paths)
    except PlotError as err:
        print(f"bifurcation_table.py: {one_line(err)}", file=sys.stderr)
        return 2
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
