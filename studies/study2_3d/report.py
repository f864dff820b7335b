#!/usr/bin/env python3
"""Study 2's table: the phase map of the 3D model (the state each IVP settles into, its period), with the
snapshots of one point of each state (`fila plot trajectory` of its point file: its last window), what
the refinement added where the map was refined, and the paper's account beside it; written into
OUT/README.md.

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


NARROW = ("quasi-periodic", "P2")      # states the paper finds in windows narrower than the grid's spacing


def refined(m):
    """What -sweep_refine added: its points per level and label, and every point of a narrow state."""
    levels = int(np.max(m["level"]))
    if levels == 0:
        return ""
    added = m["level"] > 0
    labels = sorted(set(m["label"]))
    rows = ["| level | points | " + " | ".join(labels) + " |", "|---" * (len(labels) + 2) + "|"]
    for level in range(levels + 1):
        at = m["level"] == level
        rows.append(f"| {level} | {int(np.sum(at))} | "
                    + " | ".join(str(int(np.sum(at & (m["label"] == label)))) for label in labels) + " |")
    narrow = [i for i in np.argsort(m["kappa0"] * 1e4 + m["f"], kind="stable") if m["label"][i] in NARROW]
    points = ["| state | κ0 | f | level | period [τ] | second period [τ] | confidence | settled |",
              "|---|---|---|---|---|---|---|---|"]
    points += [f"| {m['label'][i]} | {m['kappa0'][i]:.4g} | {m['f'][i]:g} | {int(m['level'][i])} | "
               f"{m['period'][i]:.4g} | {m['period2'][i]:.4g} | {m['confidence'][i]:.2f} | "
               f"{'yes' if m['settled'][i] else 'no'} |" for i in narrow]
    return f"""## The refined map

{levels} level(s) of `-sweep_refine` around every boundary of the grid above: {int(np.sum(added))} points added
to its {int(np.sum(~added))} (every point of a mixed cell of each level's spacing; smaller in the figure).

{chr(10).join(rows)}

The points of the states the grid's spacing does not resolve (QP quasi-periodic, P2):

{chr(10).join(points) if narrow else "none."}
"""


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
not resolve (run.sh with LEVELS = 2 refines the map around its boundaries: the refined map below, where
it was run, and findings.md).

One point of each periodic state, its last window:

{table}

{figures}

{refined(m)}"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study2", sys.argv[2] if len(sys.argv) > 2 else "fila")
