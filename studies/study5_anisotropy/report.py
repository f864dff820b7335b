#!/usr/bin/env python3
"""Study 5's tables: the phase map of the 3D model at kappa0 = 0 against beta, and the Hopf points of the
upright branch against beta, each classed by its critical eigenvector (in-plane: rotations about y),
against f* and the paper's rule beta f*; written with the figure into OUT/README.md."""
import sys
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.model.filament import Filament
from fila_petsc.spectra.dense import in_plane_fraction

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from phase_table import table as phase_table  # noqa: E402  the map as scripts/phase_table.py prints it
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tables import header, special_rows  # noqa: E402  the tables the studies share

PUBLISHED = {1.5: 53.0}  # the paper's off-plane crossing, K_B/L^2


def hopf_table(out):
    rows = ["| β | in-plane Hopf f | off-plane Hopf f | β × in-plane | off-plane / (β × in-plane) − 1 | the paper |",
            "|---|---|---|---|---|---|"]
    for path in sorted(out.glob("steady_k*.h5")):
        branch = fila_petsc.open(path)
        beta = branch.params["beta"]
        fil = Filament(fila_petsc.FilamentParams(**branch.params))
        kinds = {}
        for sp in (s for s in branch.special if s.type == "hopf"):
            kind = "in" if in_plane_fraction(fil, sp.vector) > 0.5 else "off"
            kinds.setdefault(kind, sp.lam)
        on, off = kinds.get("in", np.nan), kinds.get("off", np.nan)
        paper = PUBLISHED.get(round(beta, 6))
        rows.append(f"| {beta:g} | {on:.3f} | {off:.3f} | {beta * on:.3f} | "
                    f"{off / (beta * on) - 1:+.1e} | {paper if paper else '–'}"
                    + (f" ({100 * (off - paper) / paper:+.2f} %)" if paper else "") + " |")
    return "\n".join(rows)


def branch_table(out):
    rows = [header("β")]
    for beta in ("1.2", "1.3", "1.4"):
        for name, label in (("inplane", "in-plane beating"), ("offplane", "off-plane beating"),
                            ("elliptical", "elliptical whirl")):
            if (out / f"{name}_b{beta}.h5").exists():
                rows += special_rows(out / f"{name}_b{beta}.h5", label, beta)
    return "\n".join(rows)


def main(out):
    out = Path(out)
    text = f"""# Study 5: anisotropy at κ0 = 0

Written by `studies/study5_anisotropy/run.sh`. N = 20, ΔL = 2.2a, rpy-wall, material frame; f in
K_B/L², times in τ; β the stiffness ratio for bending out of the (x, z) plane.

## The Hopf points of the upright state against β

The upright branch of each β followed in f to 60 (`fila continue`, options/study5_steady.opts), its
Hopf points located to a bracket of 1e-3 and classed by the critical eigenvector. The paper's rule: the
in-plane pair crosses at f* (35.275, the double Hopf point of β = 1) whatever β, the off-plane pair at
β f*:

{hopf_table(out)}

The off-plane pair crosses at β times the in-plane crossing to within the brackets' half-width (5e-4
in f, ~1e-5 relative): at κ0 = 0 the upright state's off-plane modes are its in-plane modes with the
bending stiffness scaled by β.

## The phase map

Each point an IVP from the perturbed upright state until two windows agree on its state (`fila sweep`,
options/study5_phase.opts; S steady, W whirling, I in-plane beating; * not settled by the time cap):

{phase_table(out / "phase.h5")}

![the phase map](phase.png)

## The periodic branches at β = 1.2, 1.3, 1.4

From the upright branch of each β: in-plane beating from its first Hopf point (single shooting, 200
BDF2 steps a period at 1.2, 100 at 1.3 and 1.4), off-plane beating from the second (4 segments), and the
elliptical whirl switched onto at in-plane beating's first branch point (1.2, 1.3; options/study5_*.opts),
each bifurcation located to a bracket of 1e-3 in f:

{branch_table(out)}

![beta = 1.2](diagram_b1.2.png)
![beta = 1.3](diagram_b1.3.png)
![beta = 1.4](diagram_b1.4.png)

The paper: bifurcation diagrams for β = 1.2, 1.3, 1.4 with in-plane and off-plane beating, whirling and
P4 (the edge between the elliptical whirl and in-plane beating: findings.md).
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study5")
