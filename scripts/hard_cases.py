#!/usr/bin/env python3
"""Hard cases for the state and spectrum solvers, and what happened (docs/hard_cases.md)."""
import time

import numpy as np

from fila_petsc.integrate.bdf import BDFIntegrator
from fila_petsc.model.params import FilamentParams
from fila_petsc.petsc_env import petsc
from fila_petsc.problems.periodic import PeriodicProblem
from fila_petsc.problems.steady import SteadyProblem
from fila_petsc.solvers.newton import SolveFailure
from fila_petsc.spectra.steady import dense_spectrum, rightmost
from fila_petsc.states.orbit import solve_orbit
from fila_petsc.states.steady import steady_from_rest


def spectra(p, nev=6):
    problem = SteadyProblem(p)
    fil = problem.filament()
    t0 = time.perf_counter()
    q, info = steady_from_rest(problem)
    t_state = time.perf_counter() - t0
    wd, _ = dense_spectrum(problem, fil, q)
    out = {"state_s": t_state, "residual": info["residual"], "dense": wd[:nev]}
    for tr in ("plain", "sinvert"):
        w, _, inf = rightmost(problem, fil, q, nev, transform=tr, target=max(10.0, wd[0].real + 10))
        k = min(len(w), nev)
        out[tr] = (w[:k], inf["wall_s"], inf["iterations"],
                   float(np.max(np.abs(w[:k] - wd[:k]) / np.abs(wd[:k]))) if k else np.nan)
    return out


def report_spectrum(title, p, nev=6):
    r = spectra(p, nev)
    print(f"### {title}\n")
    print(f"Steady state: |F| = {r['residual']:.1e} rad/τ in {r['state_s']:.2f} s. Dense rightmost: "
          + ", ".join(f"{z.real:+.6g}{z.imag:+.6g}i" for z in r["dense"][:4]) + "\n")
    for tr in ("plain", "sinvert"):
        w, wall, its, err = r[tr]
        print(f"- SLEPc {tr}: {len(w)} of {nev} converged, {its} restarts, {wall:.2f} s, max relative "
              f"difference to dense {err:.1e}")
    print()


def main():
    print("# Hard cases\n\nFrom `scripts/hard_cases.py` (N = 20, rpy-wall). Eigenvalues in 1/τ.\n")
    f_star = 35.2755
    report_spectrum(f"Near-critical: κ0 = 0, β = 1, f = {f_star} (leading real part ~1e-4)", FilamentParams(f=f_star))
    report_spectrum("Large force: κ0 = 0, β = 1, f = 300 (many unstable modes)", FilamentParams(f=300))
    report_spectrum("Strong anisotropy: κ0 = 0, β = 13.8, f = 100", FilamentParams(f=100, beta=13.8))
    report_spectrum("Curved and strongly driven: κ0 = 3π/4, β = 1, f = 200", FilamentParams(f=200, kappa0=3 * np.pi / 4))
    report_spectrum("Double Hopf: κ0 = 0, β = 1, f = 35.275 (two identical pairs)", FilamentParams(f=35.275), nev=8)

    print("### A deliberately poor orbit guess (whirling at (0, 1, 40))\n")
    p = FilamentParams(f=40)
    problem = PeriodicProblem(p, steps=200)
    fil, tau = problem.filament(), problem.tau
    PETSc = petsc()
    rng = np.random.default_rng(1)
    kick = 0.1 * p.KB / p.L**2 * rng.standard_normal((p.N, 3))
    kick[0] = 0
    integ = BDFIntegrator(fil, 0.002 * tau)
    integ.start(fil.upright())
    while integ.t < 2.0 * tau:                     # still growing: far from the orbit
        integ.step(kick if integ.t < 0.01 * tau else None)
    for T0, label in [(0.40, "state at t = 2 τ (amplitude still growing), T0 = 0.40"),
                      (0.50, "same state, T0 = 0.50 (25 % off)")]:
        for snes_type in ("newtonls", "newtontr"):
            PETSc.Options().setValue("orbit_snes_type", snes_type)
            t0 = time.perf_counter()
            try:
                point, info = solve_orbit(problem, integ.q, T0, max_it=25)
                q, T = point.q, point.T
                what = (f"converged in {info['iterations']} Newton steps, T = {T:.6f} τ, |R| = "
                        f"{info['residual']:.1e}, amplitude {np.linalg.norm(fil.difference(q, fil.upright())):.3f} rad")
            except SolveFailure as err:
                what = f"failed: {err}"
            print(f"- {label}, {snes_type}: {what} ({time.perf_counter() - t0:.1f} s)")
    PETSc.Options().delValue("orbit_snes_type")
    print()


if __name__ == "__main__":
    main()
