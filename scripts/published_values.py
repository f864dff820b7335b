#!/usr/bin/env python3
"""The paper's published critical forces, located and compared (docs/published_values.md).

Each crossing: Illinois regula falsi in f on the real part of the leading eigenvalue of its class
(in-plane / off-plane eigenvector), every trial point a fresh steady state (continuation from the rest
arc) and its dense spectrum; stopped when the bracket is below 1e-4.
"""
import time

import numpy as np

from fila_petsc.model.params import FilamentParams
from fila_petsc.spectra.crossing import locate_crossing, spectrum_at

CASES = [  # kappa0, beta, frame, class, bracket, published
    (0.0, 1.0, "material", "any", (34, 37), 35.3),
    (0.0, 1.5, "material", "in-plane", (34, 37), 35.3),
    (0.0, 1.5, "material", "off-plane", (51, 55), 53.0),
    (3 * np.pi / 4, 1.0, "material", "in-plane", (34, 37), 35.5),
    (3 * np.pi / 4, 1.0, "material", "off-plane", (16, 19), 17.8),
    (3 * np.pi / 4, 1.0, "lab", "in-plane", (34, 37), 35.5),
    (3 * np.pi / 4, 1.0, "lab", "off-plane", (35, 38), 36.7),
]


def main():
    print("| κ0 | β | frame | modes | f (ours) | published | difference | Im λ [1/τ] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kap, beta, frame, kind, (lo, hi), pub in CASES:
        t = time.perf_counter()
        f, lam = locate_crossing(FilamentParams(kappa0=kap, beta=beta, frame=frame), lo, hi, kind)
        print(f"| {kap:.4f} | {beta} | {frame} | {kind} | {f:.3f} | {pub} | {100 * (f - pub) / pub:+.2f} % "
              f"| {abs(lam.imag):.3f} | {time.perf_counter() - t:.1f} |")
    _, w, _ = spectrum_at(FilamentParams(f=35.275))
    print("\nDouble Hopf at kappa0 = 0, beta = 1, f = 35.275: the four rightmost eigenvalues (1/tau) are "
          + ", ".join(f"{z.real:+.6f}{z.imag:+.6f}i" for z in w[:4]))


if __name__ == "__main__":
    main()
