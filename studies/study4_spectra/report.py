#!/usr/bin/env python3
"""Study 4's table: where each class of steady eigenvalues crosses the imaginary axis, bracketed by the
sweeps of run.sh and located by regula falsi on the dense spectrum (fila_petsc.spectra.crossing), beside
the paper's values; written with the figures into OUT/README.md."""
import sys
from pathlib import Path

import fila_petsc
from fila_petsc.spectra.crossing import locate_crossing

# (file, kappa0 label, class, the paper's value of f)
CROSSINGS = [("spectrum_k0.h5", "0", "any", 35.3), ("spectrum_k3pi4.h5", "3π/4", "off-plane", 17.8),
             ("spectrum_k3pi4.h5", "3π/4", "in-plane", 35.5)]


def brackets(sweep, kind):
    """The f intervals between sweep points over which the rightmost eigenvalue of the class changes sign."""
    f, lead = [], []
    for point in sweep.summary["points"]:
        pairs = [(complex(*z), frac) for z, frac in zip(point["eigenvalues"], point["in_plane_fraction"])]
        ours = [z for z, frac in pairs if kind == "any" or (kind == "in-plane") == (frac > 0.5)]
        if ours:
            f.append(point["params"]["f"])
            lead.append(max(z.real for z in ours))
    return [(f[k], f[k + 1]) for k in range(len(f) - 1) if lead[k] < 0 <= lead[k + 1]]


def main(out):
    out = Path(out)
    rows = []
    for name, label, kind, published in CROSSINGS:
        sweep = fila_petsc.open(out / name)
        lo, hi = brackets(sweep, kind)[0]
        f, lam = locate_crossing(fila_petsc.FilamentParams(**{**sweep.params, "f": lo}), lo, hi, kind)
        rows.append(f"| {label} | {kind} | [{lo:g}, {hi:g}] | {f:.3f} | {abs(lam.imag):.3f} | {published} | "
                    f"{100 * (f - published) / published:+.2f} % |")
    versions = fila_petsc.open(out / CROSSINGS[0][0]).summary["versions"]
    text = f"""# Study 4: steady spectra

Written by `studies/study4_spectra/run.sh` (fila_petsc {versions.get('fila_petsc', '?')}, PETSc
{versions.get('petsc', '?')}, SLEPc {versions.get('slepc', '?')}). N = 20, ΔL = 2.2a, rpy-wall, β = 1,
material frame; f in K_B/L², eigenvalues in 1/τ. The sweeps: `fila spectrum` over f = 0, 0.5, …, 60
(options/study4_spectrum_kappa0_*.opts, SLEPc Krylov–Schur, the four rightmost eigenvalues); each
crossing bracketed there and located to 1e-4 in f on the dense spectrum.

| κ0 | eigenvector class | sweep bracket | f at the crossing | Im λ [1/τ] | the paper | difference |
|---|---|---|---|---|---|---|
""" + "\n".join(rows) + """

At κ0 = 0 the crossing is a double Hopf point (two identical complex pairs, in-plane and off-plane);
at κ0 = 3π/4 the off-plane pair crosses first.

![κ0 = 0](spectrum_k0.png)
![κ0 = 3π/4](spectrum_k3pi4.png)
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study4")
