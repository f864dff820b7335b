#!/usr/bin/env python3
"""Study 9's page: each animated IVP, what the classifier calls its last 5 tau (label, periods,
confidence), and its movie and snapshots; written into OUT/README.md. The movies and pictures beside
it are what studies/study9_animations/run.sh wrote."""
import sys
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.attractors.classify import classify, model_symmetry

STATES = [("tilted_whirling", "tilted whirling", "π/2, 1, 45"), ("P1", "P1", "3π/4, 1, 200"),
          ("elliptical_whirling", "elliptical whirling", "0, 1.2, 46"),
          ("asymmetric_beating", "asymmetric in-plane beating", "3π/4, 2, 40")]


def main(out):
    out = Path(out)
    lines = ["| state (the paper's name) | (κ0, β, f) | classified (last 5 τ) | periods [τ] | confidence | movie |",
             "|---|---|---|---|---|---|"]
    pictures = []
    for name, label, where in STATES:
        run = fila_petsc.open(out / f"{name}.h5")
        p = fila_petsc.FilamentParams(**run.params)
        t, tip = run.measures["t"], run.measures["tip"]
        last = t >= t[-1] - 5.0
        c = classify(t[last], tip[last], p.N * p.dL, symmetry=model_symmetry(p))
        periods = ", ".join(f"{T:.4f}" for T in np.atleast_1d(c.periods))
        lines.append(f"| {label} | {where} | {c.label} | {periods} | {c.confidence:.2f} | [{name}.mp4]({name}.mp4) |")
        pictures.append(f"![{label} ({where})]({name}.png)")
    text = f"""# Study 9: animations

Written by `studies/study9_animations/run.sh`. N = 20, ΔL = 2.2a, rpy-wall, material frame. Each state
is an IVP of 20 τ from the perturbed upright state (`fila ivp`, frames every 0.002 τ); the movie
(`fila plot animation`: MP4, H.264, the last period) and the snapshots over one period (`fila plot
trajectory`) are of its end. The classifier (the one `fila sweep` uses) on the last 5 τ:

{chr(10).join(lines)}

{chr(10).join(pictures)}
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study9")
