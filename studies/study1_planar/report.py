#!/usr/bin/env python3
"""Study 1's tables: the phase map of the planar model (the state each IVP settles into), and the Hopf
point of the steady branch against kappa0 beside the paper's values; written with the figures into
OUT/README.md."""
import json
import sys
from pathlib import Path

import numpy as np

import fila_petsc

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from phase_table import table as phase_table  # noqa: E402  the map as scripts/phase_table.py prints it

KAPPA0 = {0: "0", 1: "π/4", 2: "π/2", 3: "3π/4"}
PUBLISHED = {0: 35.3, 3: 35.5}        # the in-plane Hopf point, K_B/L^2 (the paper)


def hopf_table(out):
    rows = ["| κ0 | f at the Hopf point | its bracket | period 2π/ω [τ] | the paper | difference |",
            "|---|---|---|---|---|---|"]
    for k, label in KAPPA0.items():
        branch = fila_petsc.open(out / f"steady_k{k:03d}.h5")
        hopf = next(s for s in branch.special if s.type == "hopf")
        omega = abs(hopf.eigenvalues[np.argmin(np.abs(hopf.eigenvalues.real))].imag)
        paper = PUBLISHED.get(k)
        rows.append(f"| {label} | {hopf.lam:.3f} | [{hopf.lam_bracket[0]:.4f}, {hopf.lam_bracket[1]:.4f}] | "
                    f"{2 * np.pi / omega:.5f} | {paper if paper else '–'} | "
                    + (f"{100 * (hopf.lam - paper) / paper:+.2f} % |" if paper else "– |"))
    return "\n".join(rows)


def main(out):
    out = Path(out)
    versions = json.loads(fila_petsc.open(out / "steady_k000.h5").attrs.get("versions", "{}"))
    text = f"""# Study 1: planar dynamics

Written by `studies/study1_planar/run.sh`. The planar model (motion in the (x, z) plane), β = 1, N = 20,
ΔL = 2.2a, rpy-wall, material frame; f in K_B/L², times in τ (fila_petsc {versions.get('fila_petsc', '?')},
PETSc {versions.get('petsc', '?')}).

## The phase map

Each point an IVP from the perturbed upright state until two windows agree on its state (`fila sweep`,
options/study1_phase.opts; S steady, I in-plane beating, asymmetric for κ0 > 0; * not settled by the
time cap):

{phase_table(out / "phase.h5")}

![the phase map](phase.png)

## The Hopf point against κ0

The steady branch of each κ0 followed in f from the rest arc (`fila continue`, options/study1_steady.opts),
its Hopf point located by bisection in arclength to a bracket of 1e-3 in f:

{hopf_table(out)}

## Steady shapes

![steady shapes against κ0 at f = 0](shapes_kappa0.png)
![steady shapes against f at κ0 = 3π/4](shapes_f.png)
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study1")
