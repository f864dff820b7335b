"""Tori followed by `fila torus -cont_end` against edge trackings: the modulation fm/f1, the fast
frequency f1 and the circle's radius of each branch point against the parameter (from the torus files),
with the (f, f1, fm/f1) of edge states measured by scripts/quasi_periodic.py (its JSON records) as squares.

  python scripts/torus_branch.py results/qp1star_up.h5 results/qp1star_down.h5 \
      -edges results/qp1s_*_qp.json -o docs/figures/qp1star_torus_branch.png
"""
import argparse
import json

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from fila_petsc.io.hdf5 import read_points  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("branches", nargs="+", help="fila torus files (-o)")
    ap.add_argument("-edges", nargs="*", default=[], help="scripts/quasi_periodic.py JSON records of edge states")
    ap.add_argument("-tail_max", type=float, default=0.02, help="points with a larger Fourier tail drawn as x")
    ap.add_argument("-title", default="tori as invariant circles (lines) and edge states by tracking (squares)")
    ap.add_argument("-o", required=True)
    a = ap.parse_args()
    fig, (top, bottom, size) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for c, path in enumerate(a.branches):
        _, points = read_points(path)
        nodes = len(points[0]["data"]["nodes"])
        resolved = [p for p in points if p["attrs"]["fourier_tail"] <= a.tail_max]
        loose = [p for p in points if p["attrs"]["fourier_tail"] > a.tail_max]
        for ax, key in ((top, "fm_over_f1"), (bottom, "f1"), (size, "radius")):
            ax.plot([p["params"]["f"] for p in resolved], [p["attrs"][key] for p in resolved], "-o", ms=2,
                    color=f"C{c}", label=f"{path} ({nodes} nodes)" if ax is top else None)
            ax.plot([p["params"]["f"] for p in loose], [p["attrs"][key] for p in loose], "x", ms=4, color=f"C{c}",
                    label=f"Fourier tail > {a.tail_max:g}: not resolved" if ax is top and loose else None)
    for path in a.edges:
        r = json.load(open(path))
        if r.get("torus"):
            f, t = r["params"]["f"], r["torus"]
            top.plot(f, t["fm"] / t["f1"], "ks", ms=4)
            bottom.plot(f, t["f1"], "ks", ms=4)
    top.set_ylabel("fm / f1 (rho or 1 - rho)")
    bottom.set_ylabel("f1 = 1/T [1/tau]")
    size.set_ylabel("radius [rad]")
    size.set_xlabel("f [K_B/L^2]")
    top.legend(fontsize=6)
    top.set_title(a.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(a.o, dpi=130)
    print(json.dumps({"figure": a.o}))


if __name__ == "__main__":
    main()
