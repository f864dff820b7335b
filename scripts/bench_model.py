#!/usr/bin/env python3
"""Speed of the model and integrator, side by side in one run (results: docs/benchmarks.md).

1. Per right-hand side and per mobility: compiled core against the NumPy reference, N = 10..80.
2. Per BDF2 step and per tau of simulated time, N = 10..80 (growth with N).
3. At equal error on the tip after 1 tau (N = 20, rpy-wall, f = 40, from a smooth bent state): the
   BDF2 integrator against scipy.integrate.solve_ivp (Radau, BDF) on the same compiled right-hand side.
Times are medians of repeats (this machine is noisy); ratios are what to compare.
"""
import argparse
import json
import platform
import time

import numpy as np

import fila_petsc
from fila_petsc.integrate.bdf2 import BDF2Integrator
from fila_petsc.model import filament_ref, mobility_ref
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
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
            integ = BDF2Integrator(fil, dt_tau * tau)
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


def equal_error(targets=(1e-3, 1e-4, 1e-6), repeat=3):
    from scipy.integrate import solve_ivp
    p = FilamentParams(N=20, f=40)
    fil = Filament(p)
    tau = relaxation_time(p)
    q0 = start_state(fil)
    T = tau

    def bdf2_tip(nsteps):
        integ = BDF2Integrator(fil, T / nsteps, tol=1e-12)
        integ.start(q0)
        for _ in range(nsteps):
            integ.step()
        return fil.tip(integ.q)

    # Reference: Richardson extrapolation of fine BDF2 runs (order 2).
    fine, finer = bdf2_tip(16000), bdf2_tip(32000)
    reference = finer + (finer - fine) / 3
    scale = np.linalg.norm(reference)

    def rel_err(tip):
        return float(np.linalg.norm(tip - reference) / scale)

    def scipy_tip(method, rtol):
        # State: Lie-algebra increments w about q0; dw/dt = dexp^{-1}_w(Omega) per segment.
        from fila_petsc.model.quaternion import dexpinv

        def f(_, w):
            q = fil.perturb(q0, w)
            om = fil.rhs(q).reshape(-1, 3)
            return dexpinv(w.reshape(-1, 3), om).ravel()
        sol = solve_ivp(f, (0, T), np.zeros(fil.ndof), method=method, rtol=rtol, atol=rtol * 1e-2)
        return fil.tip(fil.perturb(q0, sol.y[:, -1])), sol.nfev

    out = {"reference": "Richardson from BDF2 with 16000 and 32000 steps per tau", "targets": []}
    e1 = rel_err(bdf2_tip(400))                  # BDF2 error ~ C / n^2: the n for each target
    for target in targets:
        row = {"target_rel_err": target}
        n = max(20, int(np.ceil(400 * np.sqrt(e1 / target) * 1.05)))
        t = median_time(lambda: bdf2_tip(n), repeat, 1)
        row["bdf2"] = {"steps": n, "rel_err": rel_err(bdf2_tip(n)), "wall_s": t}
        for method in ("Radau", "BDF"):
            rtol, best = 1e-2, None
            for _ in range(16):
                tip, nfev = scipy_tip(method, rtol)
                err = rel_err(tip)
                if err <= target:
                    best = (rtol, err, nfev)
                    break
                rtol /= 3
            if best is None:
                row[method] = {"reached_target": False}
                continue
            rtol = best[0]
            t = median_time(lambda: scipy_tip(method, rtol), repeat, 1)
            row[method] = {"rtol": rtol, "rel_err": best[1], "nfev": best[2], "wall_s": t}
        out["targets"].append(row)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--N", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--skip-scipy", action="store_true")
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    res = {"machine": platform.platform(), "python": platform.python_version(), "numpy": np.__version__,
           "per_call": per_call(a.N, a.repeat), "per_step": per_step(a.N, 2e-3, max(3, a.repeat // 2))}
    print("N   rhs compiled [us]  rhs NumPy [us]  ratio   mobility compiled [us]  NumPy [us]  ratio")
    for r in res["per_call"]:
        print(f"{r['N']:<4d}{r['rhs_compiled_us']:>14.1f}{r['rhs_reference_us']:>16.1f}"
              f"{r['rhs_reference_us'] / r['rhs_compiled_us']:>8.1f}{r['mobility_compiled_us']:>22.1f}"
              f"{r['mobility_reference_us']:>13.1f}{r['mobility_reference_us'] / r['mobility_compiled_us']:>8.1f}")
    print("\nN   dt [tau]  BDF2 step [us]  Broyden its/step  wall per tau [s]")
    for r in res["per_step"]:
        print(f"{r['N']:<4d}{r['dt_tau']:>8.0e}{r['step_us']:>16.1f}{r['broyden_its_per_step']:>18.2f}"
              f"{r['s_per_tau']:>18.3f}")
    if not a.skip_scipy:
        res["equal_error"] = ee = equal_error()
        print(f"\nequal error: tip after 1 tau from a smooth bent state, f = 40 ({ee['reference']})")
        for row in ee["targets"]:
            b = row["bdf2"]
            print(f" target {row['target_rel_err']:.0e}: BDF2 {b['steps']:>6d} steps  err {b['rel_err']:.2e}  "
                  f"wall {b['wall_s']:.3f} s")
            for m in ("Radau", "BDF"):
                r = row[m]
                if r.get("reached_target") is False:
                    print(f"   {m:<6} did not reach the target")
                    continue
                print(f"   {m:<6} rtol {r['rtol']:.1e}  nfev {r['nfev']:>6d}  err {r['rel_err']:.2e}  "
                      f"wall {r['wall_s']:.3f} s  (scipy / BDF2 wall = {r['wall_s'] / b['wall_s']:.2f})")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
