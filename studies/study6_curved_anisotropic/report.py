#!/usr/bin/env python3
"""Study 6's tables: the phase map at kappa0 = 3pi/4 against beta, the Hopf points of the bent steady
branch against beta classed by their critical eigenvectors, and the located bifurcations of the beta = 2
diagram beside the paper's account; written with the figures into OUT/README.md."""
import sys
from pathlib import Path

import fila_petsc
from fila_petsc.model.filament import Filament
from fila_petsc.spectra.dense import in_plane_fraction

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from phase_table import table as phase_table  # noqa: E402  the map as scripts/phase_table.py prints it
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tables import header, special_rows  # noqa: E402  the tables the studies share


def hopf_table(out):
    rows = ["| β | first Hopf f | its mode | unstable | second Hopf f | its mode | unstable |",
            "|---|---|---|---|---|---|---|"]
    for path in sorted(out.glob("steady_k*.h5")):
        branch = fila_petsc.open(path)
        fil = Filament(fila_petsc.FilamentParams(**branch.params))
        hopf = [s for s in branch.special if s.type == "hopf"][:2]
        cells = []
        for sp in hopf:
            cells += [f"{sp.lam:.3f}", "in-plane" if in_plane_fraction(fil, sp.vector) > 0.5 else "off-plane",
                      f"{sp.n_before} → {sp.n_after}"]
        cells += ["–"] * (6 - len(cells))
        rows.append(f"| {branch.params['beta']:g} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def diagram_table(out, b2):
    rows = [header()]
    for path, label in ((b2, "steady (bent)"), (out / "inplane_b2.h5", "asymmetric in-plane beating"),
                        (out / "offplane_b2.h5", "off-plane beating")):
        rows += special_rows(path, label)
    return "\n".join(rows)


def main(out):
    out = Path(out)
    b2 = sorted(out.glob("steady_k*.h5"))[-1]
    text = f"""# Study 6: κ0 = 3π/4 with anisotropy, β ∈ [1, 1.5] and 2

Written by `studies/study6_curved_anisotropic/run.sh`. N = 20, ΔL = 2.2a, rpy-wall, material frame; f in
K_B/L², times in τ; β the stiffness ratio for bending out of the rest plane.

## The phase map

Each point an IVP from the perturbed upright state until two windows agree on its state (`fila sweep`,
options/study6_phase.opts; S steady, W whirling, I in-plane beating, QP quasi-periodic; * not settled by
the time cap):

{phase_table(out / "phase.h5")}

![the phase map](phase.png)

## The Hopf points of the bent steady state against β

The steady branch of each β followed in f to 200 (options/study6_steady.opts), its first two Hopf
points located to a bracket of 1e-3 and classed by the critical eigenvector (in-plane: rotations
about the rest plane's normal), with the unstable eigenvalues before and after (two pairs crossing
between two points of the branch are one located point, 0 → 4). Anisotropy stiffens the off-plane
modes: their crossing moves up with β past the in-plane one.

{hopf_table(out)}

## The bifurcation diagram at β = 2

Asymmetric in-plane beating from the first Hopf point (100 BDF2 steps a period, single shooting), off-plane
beating from the second (4 segments):

{diagram_table(out, b2)}

![the diagram at beta = 2](diagram_b2.png)

The paper: at β = 2 only asymmetric in-plane beating should remain stable.
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study6")
