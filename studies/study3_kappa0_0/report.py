#!/usr/bin/env python3
"""Study 3's table at kappa0 = 0: every located bifurcation of the steady branch and of the two periodic
branches born at its first Hopf point (type, f, bracket, unstable counts, the period there), beside the
paper's account; written with the diagram into OUT/README.md."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tables import header, special_rows  # noqa: E402  the tables the studies share

BRANCHES = [("steady.h5", "steady (upright)"), ("planar_beating.h5", "planar beating"),
            ("whirling.h5", "whirling")]


def rows(out):
    lines = [header()]
    for name, label in BRANCHES:
        lines += special_rows(out / name, label)
    return "\n".join(lines)


def main(out):
    out = Path(out)
    text = f"""# Study 3 at κ0 = 0: the bifurcation diagram in f

Written by `studies/study3_kappa0_0/run.sh`. β = 1, N = 20, ΔL = 2.2a, rpy-wall; f in K_B/L², periods in τ.
Pseudo-arclength continuation (`fila continue`): the upright branch from f = 0 (eight eigenvalues a
point), the periodic branches from its first Hopf point by single shooting (200 BDF2 steps a period,
options/study3_periodic_kappa0_0.opts), each bifurcation located by bisection in arclength to a bracket
of 1e-3 in f.

{rows(out)}

The paper: the upright state loses stability at f* ≈ 35.3 through a double Hopf bifurcation (two
complex pairs at once); whirling is born stable and planar beating unstable just above it.

![the diagram: mean bending energy and the leading eigenvalue or Floquet exponent against f](diagram.png)
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study3_kappa0_0")
