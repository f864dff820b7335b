#!/usr/bin/env python3
"""Study 7's table: per curvature frame, where the off-plane pair crosses (located on the dense spectrum,
fila_petsc.spectra.crossing), the rightmost eigenvalue at f = 25, and the rate at which the off-plane part
of mu grows or decays in the IVP from the perturbed steady state (a least-squares fit of its logarithm:
over the first 0.5 tau where it grows, after 1.5 tau where it decays); written into OUT/README.md."""
import sys
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.cli.plot import material_mu
from fila_petsc.spectra.crossing import locate_crossing

K3 = 3 * np.pi / 4
PUBLISHED = {"material": 17.8, "lab": 36.7}      # the off-plane crossing in f, K_B/L^2
BRACKETS = {"material": (16, 19), "lab": (35, 38)}


def off_plane_rate(trajectory):
    """(rate 1/tau, over which times) of max over segments of |mu - (mu . y) y| in the IVP."""
    t, q = trajectory.measures["t"], trajectory.states
    mu = material_mu(q)
    off = np.hypot(mu[..., 0], mu[..., 2]).max(axis=1)
    growing = off.max() > 10 * off[t > 0.02][0]
    window = (t > 0.02) & (t <= 0.5) if growing else t > 1.5
    return float(np.polyfit(t[window], np.log(off[window]), 1)[0]), ("0.02-0.5 τ" if growing else "after 1.5 τ")


def main(out):
    out = Path(out)
    rows = []
    for frame in ("material", "lab"):
        params = fila_petsc.FilamentParams(kappa0=K3, f=25.0, frame=frame)
        crossing, _ = locate_crossing(params, *BRACKETS[frame], "off-plane")
        steady = fila_petsc.steady(params, spectrum=fila_petsc.SpectrumSettings(nev=2))
        lam = steady.eigenvalues[0]
        fraction = steady.spectrum["in_plane_fraction"][0]
        rate, window = off_plane_rate(fila_petsc.open(out / f"ivp_{frame}.h5"))
        published = PUBLISHED[frame]
        rows.append(f"| {frame} | {crossing:.3f} | {published} | {100 * (crossing - published) / published:+.2f} % | "
                    f"{lam.real:+.6f}{lam.imag:+.6f}i | {'off' if fraction < 0.5 else 'in'}-plane | {rate:+.6f} "
                    f"({window}) | {'leaves the plane' if rate > 0 else 'returns to the plane'} |")
    versions = fila_petsc.open(out / "ivp_lab.h5").summary["versions"]
    text = f"""# Study 7: the curvature frame

Written by `studies/study7_frame/run.sh` (fila_petsc {versions.get('fila_petsc', '?')}). (κ0, β) = (3π/4, 1),
N = 20, ΔL = 2.2a, rpy-wall; f in K_B/L², eigenvalues and rates in 1/τ. The IVPs start from the steady
state at f = 25, perturbed (`fila ivp -ivp_init steady`, 8 τ, BDF2 at Δt = 1e-3 τ); the rate is that
of the off-plane part of μ (max over segments of |μ − (μ·ŷ)ŷ|), fitted to its logarithm.

| frame | off-plane crossing f | the paper | difference | rightmost λ at f = 25 | its eigenvector | off-plane μ rate | the IVP |
|---|---|---|---|---|---|---|---|
""" + "\n".join(rows) + """

In the material frame f = 25 lies past the off-plane crossing: the rest plane is unstable and the
filament leaves it (a complex pair: the growth rate of the fit is near Re λ, modulated by the pair's
frequency); in the lab frame it lies before it, and the off-plane part of μ decays at the rightmost
(real, off-plane) eigenvalue.

![the off-plane part of mu](mu.png)
"""
    (out / "README.md").write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study7")
