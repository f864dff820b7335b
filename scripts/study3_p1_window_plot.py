#!/usr/bin/env python3
"""The P1 window at kappa0 = pi/2 (studies/study3_curved/findings.md, "The stable P1 and the window with
the tilted whirl"): mean bending energy, period and largest non-trivial Floquet multiplier against f of
the P1 branches that scripts/study3_p1_window.sh computes, stable solid, unstable dashed, special points
marked, and the range of the stable tilted whirl (37.18 < f < 100.439, from its own branch:
studies/study3_curved/findings.md) shaded where P1 is stable too.

    scripts/study3_p1_window_plot.py OUT.png BRANCH.h5=NAME [BRANCH.h5=NAME ...]

Branch files may be partial (a run stopped by a signal): they are read as they are.
"""
import sys

import numpy as np

WHIRL_STABLE = (37.18, 100.439)       # tilted whirl, kappa0 = pi/2: birth at P1's branch point, torus


def stable_from(lam, stable, special):
    """Where a branch's stable part ends at small f: the smallest located bifurcation at which the
    unstable count leaves or reaches 0, else its smallest stable point (inf if none is stable)."""
    edges = [float(sp["lam"]) for sp in special if 0 in (int(sp["n_before"]), int(sp["n_after"]))]
    if edges:
        return min(edges)
    return float(np.min(lam[stable])) if np.any(stable) else np.inf


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fila_petsc.continuation.branch import reclassify
    from fila_petsc.io.branch_file import read_branch
    from fila_petsc.cli.plot import stability_runs

    out, items = argv[0], argv[1:]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    markers = {"fold": "s", "branch point": "^", "torus": "D", "period doubling": "v"}
    p1_stable_lo = np.inf
    for c, item in enumerate(items):
        path, _, name = item.partition("=")
        meta, params, pts, special = read_branch(path)
        lam = np.array([p.lam for p in pts])
        E = np.array([p.measures["mean_bending_energy"] for p in pts])
        T = np.array([p.T for p in pts])
        stable = np.array([p.n_unstable == 0 for p in pts])
        p1_stable_lo = min(p1_stable_lo, stable_from(lam, stable, special))
        lead = []
        for p in pts:              # the largest multiplier besides the trivial one(s), those nearest 1
            z = p.eigenvalues
            z = z[np.argsort(np.abs(z - 1))[int(p.measures.get("n_trivial", 1)):]]
            ok = p.spectrum_resolved in (None, True) and len(z)             # None: not recorded
            lead.append(np.max(np.abs(z)) if ok else np.nan)
        lead = np.array(lead)
        for sl, style, first in stability_runs(stable):
            for a, y in zip(ax, (E, T, lead)):
                a.plot(lam[sl], y[sl], style, color=f"C{c}", label=name if first else None)
        for sp in special:
            i = min(int(sp["after_point"]), len(pts) - 1)
            kind = reclassify(meta, pts, sp)
            for a, y in zip(ax, (E, T)):
                a.plot(sp["lam"], y[i], markers.get(kind, "x"), color="k", ms=7, mfc="none")
                a.annotate(f"{kind} {sp['lam']:.2f}", (sp["lam"], y[i]), fontsize=7, xytext=(4, -9),
                           textcoords="offset points")
    lo, hi = max(WHIRL_STABLE[0], p1_stable_lo), WHIRL_STABLE[1]
    for a in ax:
        if lo < hi:
            a.axvspan(lo, hi, color="0.9", zorder=0)
        a.set_xlabel("f [K_B/L^2]")
    ax[0].set_title(f"bistable with the tilted whirl (shaded): {lo:.2f} < f < {hi:.2f}", fontsize=9)
    ax[0].set_ylabel("mean bending energy [K_B/L]")
    ax[1].set_ylabel("period T [tau]")
    ax[2].set_ylabel("largest non-trivial |multiplier|")
    ax[2].set_yscale("log")
    ax[2].axhline(1, color="k", lw=0.8)
    ax[0].legend(fontsize=7)
    fig.suptitle(r"P1 at $\kappa_0 = \pi/2$, $\beta = 1$: stable solid, unstable dashed")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
