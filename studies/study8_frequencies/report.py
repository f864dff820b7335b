#!/usr/bin/env python3
"""Study 8's tables: the frequency 1/T [1/tau] of P1 and asymmetric in-plane beating at (3pi/4, 1) and of
the tilted whirl at (pi/4, 1) at f = 50, 100, ..., 300, interpolated linearly in f between each
branch's neighbouring points (a turning branch: on its stretch from the lowest f up), stable or not;
and P1's against kappa0 and beta at f = 200 at its points; written with the figures into OUT/README.md."""
import sys
from pathlib import Path

import numpy as np

import fila_petsc

F = (50, 100, 150, 200, 250, 300)
BRANCHES = [("P1_k3.h5", "P1 (3π/4, 1)"), ("whirl_k1.h5", "tilted whirl (π/4, 1)"),
            ("inplane_k3.h5", "asymmetric in-plane beating (3π/4, 1; planar model)")]


def monotone_stretch(lam):
    """Indices of the branch from its lowest parameter on, as long as the parameter rises."""
    k = int(np.argmin(lam))
    end = k
    while end + 1 < len(lam) and lam[end + 1] > lam[end]:
        end += 1
    return np.arange(k, end + 1)


def frequency_rows(out):
    lines = ["| f | " + " | ".join(map(str, F)) + " |", "|---" * (len(F) + 1) + "|"]
    for name, label in BRANCHES:
        b = fila_petsc.open(out / name)
        lam, T, stable = b.measures["lam"], b.measures["T"], b.measures["stable"].astype(bool)
        keep = monotone_stretch(lam)
        cells = []
        for f in F:
            if not lam[keep][0] <= f <= lam[keep][-1]:
                cells.append("–")
                continue
            j = int(np.searchsorted(lam[keep], f))
            j = max(j, 1)
            w = (f - lam[keep][j - 1]) / (lam[keep][j] - lam[keep][j - 1])
            omega = (1 - w) / T[keep][j - 1] + w / T[keep][j]
            cells.append(f"{omega:.3f}" + ("" if stable[keep][j - 1] and stable[keep][j] else " (unstable)"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def along(out, name, symbol, every=8):
    b = fila_petsc.open(out / name)
    lam, T, stable = b.measures["lam"], b.measures["T"], b.measures["stable"].astype(bool)
    picks = list(range(0, len(lam), every)) + ([len(lam) - 1] if (len(lam) - 1) % every else [])
    head = f"| {symbol} | " + " | ".join(f"{lam[k]:.3f}" for k in picks) + " |"
    return "\n".join([head, "|---" * (len(picks) + 1) + "|",
                      "| ω [1/τ] | " + " | ".join(f"{1 / T[k]:.3f}" for k in picks) + " |",
                      f"\n({len(lam)} points, stable at {int(stable.sum())}; located: "
                      + (", ".join(f"{s.type} at {s.lam:.4f}" for s in b.special) or "none") + ")"])


def main(out):
    out = Path(out)
    text = f"""# Study 8: frequencies

Written by `studies/study8_frequencies/run.sh`. N = 20, ΔL = 2.2a, rpy-wall, material frame; f in
K_B/L², ω = 1/T in 1/τ from the converged orbits of each branch (`fila continue`: P1 in 4 shooting
segments, the whirl and in-plane beating by single shooting; 200 BDF2 steps a period, the whirl 100),
interpolated linearly in f between the branch's points; "(unstable)" where the neighbouring points
are not both stable (in-plane beating: its stability in the plane).

{frequency_rows(out)}

![frequency against f](frequency.png)

P1 at f = 200 continued in κ0 (from 3π/4 down) and in β (from 1 up):

{along(out, "P1_kappa0.h5", "κ0")}

{along(out, "P1_beta.h5", "β")}

![frequency against kappa0](frequency_kappa0.png)
![frequency against beta](frequency_beta.png)

The paper (its study of frequencies): ω against f ∈ [50, 300] for asymmetric beating and P1 at
(3π/4, 1) and for whirling at (π/4, 1), and against κ0 and β near f = 200.
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study8")
