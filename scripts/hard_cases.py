#!/usr/bin/env python3
"""Hard cases for the state and spectrum solvers, and what happened (docs/hard_cases.md)."""
import time

import numpy as np

from fila_petsc.cli.states import jacobian_operator
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time
from fila_petsc.spectra.dense import dense_jacobian, sorted_eig
from fila_petsc.spectra.eps import PETSc, eigensolve
from fila_petsc.states.orbit import solve_orbit
from fila_petsc.states.steady import SolveFailure, make_shell, steady_from_rest
from fila_petsc.integrate.bdf2 import BDF2Integrator


def spectra(p, nev=6):
    fil, tau = Filament(p), relaxation_time(p)
    t0 = time.perf_counter()
    q, info = steady_from_rest(fil, tau)
    t_state = time.perf_counter() - t0
    ctx = jacobian_operator(fil, q, tau, 2e-4)
    eye = np.eye(fil.ndof)
    wd, _ = sorted_eig(dense_jacobian(lambda j: ctx.apply(eye[j]), fil.ndof))
    out = {"state_s": t_state, "residual": info["residual"], "dense": wd[:nev]}
    for tr in ("plain", "sinvert"):
        J = make_shell(ctx, fil.ndof, PETSc.COMM_SELF)
        w, _, inf = eigensolve(J, nev, "real", transform=tr, target=max(10.0, wd[0].real + 10))
        J.destroy()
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
    fil, tau = Filament(p), relaxation_time(p)
    rng = np.random.default_rng(1)
    kick = 0.1 * p.KB / p.L**2 * rng.standard_normal((p.N, 3))
    kick[0] = 0
    integ = BDF2Integrator(fil, 0.002 * tau)
    integ.start(fil.upright())
    while integ.t < 2.0 * tau:                     # still growing: far from the orbit
        integ.step(kick if integ.t < 0.01 * tau else None)
    for T0, label in [(0.40, "state at t = 2 τ (amplitude still growing), T0 = 0.40"),
                      (0.50, "same state, T0 = 0.50 (25 % off)")]:
        for snes_type in ("newtonls", "newtontr"):
            PETSc.Options().setValue("orbit_snes_type", snes_type)
            t0 = time.perf_counter()
            try:
                q, T, info = solve_orbit(fil, integ.q, T0, tau, steps=200, max_it=25)
                what = (f"converged in {info['iterations']} Newton steps, T = {T:.6f} τ, |R| = "
                        f"{info['residual']:.1e}, amplitude {np.linalg.norm(fil.difference(q, fil.upright())):.3f} rad")
            except SolveFailure as err:
                what = f"failed: {err}"
            print(f"- {label}, {snes_type}: {what} ({time.perf_counter() - t0:.1f} s)")
    PETSc.Options().delValue("orbit_snes_type")
    print()


if __name__ == "__main__":
    main()
