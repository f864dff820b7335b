#!/usr/bin/env python3
"""Study 2's table: the phase map of the 3D model (the state each IVP settles into, its period), with the
snapshots of one point of each state (`fila plot trajectory` of its point file: its last window) and
the paper's account beside it; written into OUT/README.md.

  python studies/study2_3d/report.py OUT FILA"""
import subprocess
import sys
from pathlib import Path

import numpy as np

import fila_petsc

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from phase_table import SHORT, table as phase_table  # noqa: E402  the map as scripts/phase_table.py prints it



def examples(m, out, fila):
    """One point of each periodic state (the one of largest confidence): its period and snapshots."""
    rows, figures = ["| state | κ0 | f | period [τ] | confidence |", "|---|---|---|---|---|"], []
    for label in sorted(set(m["label"]) - {"steady", "failed", "other"}):
        ours = np.flatnonzero(m["label"] == label)
        i = ours[np.argmax(m["confidence"][ours])]
        png = f"snapshots_{SHORT[label]}.png"
        subprocess.run([fila, "plot", "trajectory", str(out / m["point_file"][i]), "-o", str(out / png)],
                       check=True, capture_output=True)
        rows.append(f"| {label} | {m['kappa0'][i]:.4g} | {m['f'][i]:g} | {m['period'][i]:.5f} | "
                    f"{m['confidence'][i]:.2f} |")
        figures.append(f"![{label} at κ0 = {m['kappa0'][i]:.4g}, f = {m['f'][i]:g}]({png})")
    return "\n".join(rows), "\n".join(figures)


def main(out, fila):
    out = Path(out)
    phase = fila_petsc.open(out / "phase.h5")
    m = phase.measures
    counts = ", ".join(f"{label} {int(np.sum(m['label'] == label))}" for label in sorted(set(m["label"])))
    table, figures = examples(m, out, fila)
    versions = phase.attrs.get("versions", {})
    text = f"""# Study 2: the 3D model, β = 1

Written by `studies/study2_3d/run.sh` (fila_petsc {versions.get('fila_petsc', '?')}). N = 20, ΔL = 2.2a,
rpy-wall, material frame; f in K_B/L², times in τ. Each point an IVP from the perturbed upright state
until two windows agree on its state, a periodic state checked at halved time steps (`fila sweep`,
options/study2_phase.opts). S steady, W whirling (tilted for κ0 > 0), I planar beating, P1 beating to one
side while bent over, QP quasi-periodic; * not settled by the 60 τ cap. Points: {counts}.

{phase_table(out / "phase.h5")}

![the phase map](phase.png)

The paper's map over the same ranges: steady below the first Hopf point (f* ≈ 35.3 at κ0 = 0, lower for
larger κ0), then whirling at moderate f and small κ0, P1 wherever whirling is gone (larger f and κ0),
planar beating at large f for κ0 = 0, and QP1 and P2 in narrow windows that a grid 25 apart in f does
not resolve (docs/reproduction.md, study 2: the refined map finds QP1 at f = 137.5).

One point of each periodic state, its last window:

{table}

{figures}
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study2", sys.argv[2] if len(sys.argv) > 2 else "fila")
