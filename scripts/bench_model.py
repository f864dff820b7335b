#!/usr/bin/env python3
"""Speed of the model and integrator, side by side in one run (results: docs/benchmarks.md).

1. Per right-hand side and per mobility: compiled core against the NumPy reference, N = 10..80.
2. Per BDF2 step and per tau of simulated time, N = 10..80 (growth with N).
3. The pieces of a time step and of its derivative (N = 20, 3D and planar, whirling-sized steps of
   T/1400 from a moving state): the step, its residual, its frozen-mobility Jacobian (factored), its
   linearisation (once per recorded step) and one tangent direction through a recorded flow.
4. The core's dense factorisations with the LAPACK fila_petsc/linalg.py connects and with the built-in
   loops, switched in one process round by round (N = 20, a BDF5 step of the scipy benchmark's IVP):
   the step's frozen-mobility Jacobian (assembly and LU), the constrained velocities (their Cholesky),
   LAPACK's dgetrf alone at the step's size; and the BDF history's chart offsets, compiled against the
   NumPy quaternion arithmetic they replaced.
(At equal error against scipy.integrate.solve_ivp: scripts/bench_accuracy.py.)
Times are medians of repeats (this machine is noisy); ratios are what to compare.
"""
import argparse
import ctypes
import json
import platform
import time

import numpy as np

import fila_petsc
from fila_petsc import _core, linalg
from fila_petsc.integrate.bdf import BDFIntegrator
from fila_petsc.integrate.tangent import RecordedFlow
from fila_petsc.model import filament_ref, mobility_ref
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.quaternion import qconj, qlog, qmul
from fila_petsc.model.tau import relaxation_time


def median_time(fn, repeat, number):
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t) / number)
    return float(np.median(out))


def start_state(fil):
    rng = np.random.default_rng(3)
    return fil.perturb(fil.arc(turning=0.5), 0.002 * rng.standard_normal(fil.ndof))


def per_call(Ns, repeat):
    rows = []
    for N in Ns:
        p = FilamentParams(N=N, f=40)
        fil = Filament(p)
        q = start_state(fil)
        x = fil.positions(q)
        n_fast = max(5, 4000 // N**2)
        rows.append({
            "N": N,
            "rhs_compiled_us": 1e6 * median_time(lambda: fil.rhs(q), repeat, 20 * n_fast),
            "rhs_reference_us": 1e6 * median_time(lambda: filament_ref.rhs(p, q), repeat, n_fast),
            "mobility_compiled_us": 1e6 * median_time(lambda: fila_petsc.grand_mobility(x), repeat, 20 * n_fast),
            "mobility_reference_us": 1e6 * median_time(lambda: mobility_ref.grand_mobility(x), repeat, n_fast),
        })
    return rows


def per_step(Ns, dt_tau, repeat):
    rows = []
    for N in Ns:
        p = FilamentParams(N=N, f=40)
        fil = Filament(p)
        tau = relaxation_time(p)
        nsteps = 200
        times, its = [], []
        for _ in range(repeat):
            integ = BDFIntegrator(fil, dt_tau * tau)
            integ.start(start_state(fil))
            t = time.perf_counter()
            for _ in range(nsteps):
                integ.step()
            times.append((time.perf_counter() - t) / nsteps)
            its.append(integ.total_iters / nsteps)
        step = float(np.median(times))
        rows.append({"N": N, "dt_tau": dt_tau, "step_us": 1e6 * step, "s_per_tau": step / dt_tau,
                     "broyden_its_per_step": float(np.median(its))})
    return rows


def step_pieces(repeat, period_tau=0.4, steps=1400):
    rows = []
    for planar in (False, True):
        p = FilamentParams(N=20, f=40, planar=planar)
        fil = Filament(p)
        dt = period_tau * relaxation_time(p) / steps
        integ = BDFIntegrator(fil, dt)
        integ.start(fil.perturb(fil.upright(), 0.05 * np.random.default_rng(0).standard_normal(fil.ndof)))
        for _ in range(20):
            integ.step()
        flow = RecordedFlow(fil, integ.q, dt, 200)
        problem, z = flow.records[-1]
        n = len(z)
        R, J, Jq, piv = np.empty(n), np.empty((n, n)), np.empty((n, fil.ndof + 1)), np.empty(n, dtype=np.intc)
        dw = np.zeros((p.N, 3))
        dw[1:, 1] = 1e-3
        flow.apply(dw)                                   # linearised once, then each direction
        rows.append({
            "planar": planar, "N": p.N, "dt_over_T": 1 / steps,
            "step_us": 1e6 * median_time(integ.step, repeat, 100),
            "residual_us": 1e6 * median_time(lambda: _core.step_residual(fil.core_params, problem, z, R), repeat, 500),
            "frozen_jacobian_us": 1e6 * median_time(
                lambda: _core.step_factor(fil.core_params, problem, z, J, piv), repeat, 50),
            "linearisation_us": 1e6 * median_time(
                lambda: _core.step_linearise(fil.core_params, problem, z, J, piv, Jq), repeat, 50),
            "tangent_direction_us_per_step": 1e6 * median_time(lambda: flow.apply(dw), repeat, 10) / 200,
        })
    return rows


SECTIONS = ("calls", "steps", "pieces", "factorisations")


def quaternion_offsets(history, qn):
    """The chart offsets W_j = q^{n-j} (-) q^n as NumPy computed them before the core did (3D)."""
    r = qmul(history[..., 1:, :], qconj(qn[1:]))
    r *= np.where(r[..., :1] < 0, -1.0, 1.0)
    v = qlog(r)
    return v.reshape(v.shape[:-2] + (-1,))


def factorisations(repeat):
    p = FilamentParams(N=20, f=40)
    fil = Filament(p)
    tau = relaxation_time(p)
    integ = BDFIntegrator(fil, tau / 200, 5, tol=1e-10, start_steps=10)
    integ.start(start_state(fil))
    for _ in range(50):
        integ.step()
    problem, z0, _, _ = integ.formula_problem()
    n = len(z0)
    J, piv, U, lam = np.empty((n, n)), np.empty(n, dtype=np.intc), np.empty((p.N, 6)), np.empty(fil.nlam)
    A = np.random.default_rng(0).random((n, n)) + n * np.eye(n)
    B, ipiv, size, info = np.empty_like(A), np.empty(n, dtype=np.intc), ctypes.c_int(n), ctypes.c_int()
    getrf = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * 6)(linalg.routines(linalg.LAPACK)[0])

    def dgetrf():
        B[...] = A
        getrf(ctypes.addressof(size), ctypes.addressof(size), B.ctypes.data, ctypes.addressof(size),
              ipiv.ctypes.data, ctypes.addressof(info))
    addresses = {"lapack": linalg.routines(linalg.LAPACK), "loops": (0, 0)}
    times = {(k, name): [] for k in addresses for name in ("frozen_jacobian_us", "velocities_us")}
    try:
        for _ in range(repeat):
            for k, adr in addresses.items():
                _core.set_lapack(*adr)
                times[k, "frozen_jacobian_us"].append(1e6 * median_time(
                    lambda: _core.step_factor(fil.core_params, problem, z0, J, piv), 1, 100))
                times[k, "velocities_us"].append(1e6 * median_time(
                    lambda: _core.velocities(fil.core_params, integ.q, None, U, lam), 1, 1000))
    finally:
        linalg.connect()
    history = integ.history[1:6]
    return {"lapack": linalg.LAPACK, "n": n,
            **{f"{k}_{name}": float(np.median(v)) for (k, name), v in times.items()},
            "dgetrf_alone_us": 1e6 * median_time(dgetrf, repeat, 500),
            "offsets_compiled_us": 1e6 * median_time(lambda: fil.difference(history, integ.q), repeat, 1000),
            "offsets_numpy_us": 1e6 * median_time(lambda: quaternion_offsets(history, integ.q), repeat, 1000)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--N", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--json", default="")
    ap.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS)
    a = ap.parse_args()
    res = {"machine": platform.platform(), "python": platform.python_version(), "numpy": np.__version__}
    if "calls" in a.sections:
        res["per_call"] = per_call(a.N, a.repeat)
        print("N   rhs compiled [us]  rhs NumPy [us]  ratio   mobility compiled [us]  NumPy [us]  ratio")
        for r in res["per_call"]:
            print(f"{r['N']:<4d}{r['rhs_compiled_us']:>14.1f}{r['rhs_reference_us']:>16.1f}"
                  f"{r['rhs_reference_us'] / r['rhs_compiled_us']:>8.1f}{r['mobility_compiled_us']:>22.1f}"
                  f"{r['mobility_reference_us']:>13.1f}{r['mobility_reference_us'] / r['mobility_compiled_us']:>8.1f}")
    if "steps" in a.sections:
        res["per_step"] = per_step(a.N, 2e-3, max(3, a.repeat // 2))
        print("\nN   dt [tau]  BDF2 step [us]  Broyden its/step  wall per tau [s]")
        for r in res["per_step"]:
            print(f"{r['N']:<4d}{r['dt_tau']:>8.0e}{r['step_us']:>16.1f}{r['broyden_its_per_step']:>18.2f}"
                  f"{r['s_per_tau']:>18.3f}")
    if "pieces" in a.sections:
        res["step_pieces"] = step_pieces(a.repeat)
        print("\nN = 20, dt = T/1400    step [us]  residual [us]  frozen Jacobian [us]  linearisation [us]  "
              "tangent direction [us/step]")
        for r in res["step_pieces"]:
            print(f"{'planar' if r['planar'] else '3D':<22s}{r['step_us']:>10.1f}{r['residual_us']:>15.1f}"
                  f"{r['frozen_jacobian_us']:>22.1f}{r['linearisation_us']:>20.1f}"
                  f"{r['tangent_direction_us_per_step']:>29.2f}")
    if "factorisations" in a.sections:
        r = res["factorisations"] = factorisations(a.repeat)
        print(f"\nN = 20 (n = {r['n']}), LAPACK: {r['lapack']}")
        print(f"frozen Jacobian [us]: LAPACK {r['lapack_frozen_jacobian_us']:.1f}, loops "
              f"{r['loops_frozen_jacobian_us']:.1f}; velocities [us]: LAPACK {r['lapack_velocities_us']:.1f}, "
              f"loops {r['loops_velocities_us']:.1f}; dgetrf alone [us]: {r['dgetrf_alone_us']:.1f}")
        print(f"chart offsets of 5 sets [us]: compiled {r['offsets_compiled_us']:.1f}, "
              f"NumPy {r['offsets_numpy_us']:.1f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
