#!/usr/bin/env python3
"""Speed against error for periodic orbits (docs/orbit_convergence.md and .png).

Whirling at (kappa0, beta, f) = (0, 1, 40) and asymmetric in-plane beating at (3 pi/4, 2, 40): the period
and the leading non-trivial Floquet exponent against the BDF2 steps per period (50..800) and against
the accuracy option, each with its wall time (orbit + six multipliers by SLEPc). The reference is the
Richardson extrapolation (order 2) of the two finest step counts; the observed order is from
successive errors.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.periodic import PeriodicProblem
from fila_petsc.solvers.accuracy import Accuracy
from fila_petsc.spectra.floquet import multipliers
from fila_petsc.states.guess import initial_guess
from fila_petsc.states.orbit import solve_orbit

CASES = {
    "whirling (0, 1, 40)": (FilamentParams(f=40), ["-ivp_t_final", 6]),
    "asymmetric in-plane beating (3pi/4, 2, 40)": (FilamentParams(f=40, kappa0=3 * np.pi / 4, beta=2.0),
                                                   ["-ivp_t_final", 8, "-ivp_init", "steady"]),
}


def ivp_guess(p, extra, workdir):
    path = os.path.join(workdir, "ivp.h5")
    cmd = [sys.executable, "-m", "fila_petsc", "ivp", "-fil_f", p.f, "-fil_kappa0", p.kappa0, "-fil_beta", p.beta,
           "-ivp_dt", 0.002, "-ivp_output_dt", 0.005, "-quiet", "-o", path, *extra]
    subprocess.run([str(c) for c in cmd], check=True)
    return initial_guess(path, p.N, 0.0)


def leading_exponent(mu, T):
    nontrivial = [z for z in mu if abs(z - 1) > 1e-3]
    z = max(nontrivial, key=abs)
    return float(np.log(abs(z)) / T)


def measure(p, q, T, steps, accuracy):
    problem = PeriodicProblem(p, steps=steps, accuracy=Accuracy(accuracy))
    t0 = time.perf_counter()
    point, info = solve_orbit(problem, q, T)
    q, T = point.q, point.T
    t1 = time.perf_counter()
    mu, _, _ = multipliers(problem, point, nev=6)
    t2 = time.perf_counter()
    return q, T, {"steps": steps, "accuracy": accuracy, "period": T, "exponent": leading_exponent(mu, T),
                  "trivial_error": float(min(abs(z - 1) for z in mu)), "orbit_s": t1 - t0, "floquet_s": t2 - t1,
                  "newton": info["iterations"], "time_maps": info["time_maps"]}


def study(name, p, extra, steps_list, accuracies):
    with tempfile.TemporaryDirectory() as d:
        q, T = ivp_guess(p, extra, d)
    rows = []
    for steps in steps_list:
        q, T, row = measure(p, q, T, steps, 1e-10)
        rows.append(row)
        print(f"  {name}: {steps} steps, T = {T:.9f}, exponent {row['exponent']:+.6f}", flush=True)
    a, b = rows[-2], rows[-1]
    ref = {k: b[k] + (b[k] - a[k]) / 3 for k in ("period", "exponent")}
    for r in rows:
        r["period_err"] = abs(r["period"] - ref["period"]) / ref["period"]
        r["exponent_err"] = abs(r["exponent"] - ref["exponent"]) / abs(ref["exponent"])
    acc_rows = []
    q200 = None
    for acc in accuracies:
        q0 = q if q200 is None else q200
        q200, _, row = measure(p, q0, rows[2]["period"], steps_list[2], acc)
        acc_rows.append(row)
    best = acc_rows[-1]
    for r in acc_rows:
        r["period_diff"] = abs(r["period"] - best["period"]) / best["period"]
        r["exponent_diff"] = abs(r["exponent"] - best["exponent"]) / abs(best["exponent"])
    return {"name": name, "steps": rows, "reference": ref, "accuracy": acc_rows}


def write(results, path_md, path_png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lines = ["# Periodic orbits: speed against error", "",
             "From `scripts/orbit_convergence.py` (N = 20, rpy-wall). Reference: Richardson extrapolation "
             "(order 2) of the two finest step counts. Wall times: orbit from the previous row's orbit "
             "(the first from the IVP guess) and six multipliers by SLEPc; this machine is noisy.", ""]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for res in results:
        ref = res["reference"]
        lines += [f"## {res['name']}", "", f"Reference period {ref['period']:.9f} τ, leading non-trivial "
                  f"Floquet exponent {ref['exponent']:+.6f} /τ.", "",
                  "| steps/period | period [τ] | rel. error | exponent [1/τ] | rel. error | |μ−1| trivial "
                  "| Newton | orbit [s] | Floquet [s] |", "|---|---|---|---|---|---|---|---|---|"]
        rows = res["steps"]
        for k, r in enumerate(rows):
            lines.append(f"| {r['steps']} | {r['period']:.9f} | {r['period_err']:.2e} | {r['exponent']:+.6f} | "
                         f"{r['exponent_err']:.2e} | {r['trivial_error']:.1e} | {r['newton']} | {r['orbit_s']:.1f} "
                         f"| {r['floquet_s']:.1f} |")
        orders = [np.log2(rows[k]["period_err"] / rows[k + 1]["period_err"]) for k in range(len(rows) - 3)]
        lines += ["", "Observed order of the period: " + ", ".join(f"{o:.2f}" for o in orders), "",
                  "| accuracy [rad] | period [τ] | diff. to finest | exponent [1/τ] | diff. | Newton | orbit [s] "
                  "| Floquet [s] |", "|---|---|---|---|---|---|---|---|"]
        for r in res["accuracy"]:
            lines.append(f"| {r['accuracy']:.0e} | {r['period']:.9f} | {r['period_diff']:.1e} | "
                         f"{r['exponent']:+.6f} | {r['exponent_diff']:.1e} | {r['newton']} | {r['orbit_s']:.1f} | "
                         f"{r['floquet_s']:.1f} |")
        lines.append("")
        wall = [r["orbit_s"] + r["floquet_s"] for r in rows[:-2]]
        ax[0].loglog(wall, [r["period_err"] for r in rows[:-2]], "o-", label=res["name"])
        ax[1].loglog(wall, [r["exponent_err"] for r in rows[:-2]], "o-", label=res["name"])
    for a, what in zip(ax, ["period", "leading Floquet exponent"]):
        a.set_xlabel("wall time, orbit + Floquet [s]")
        a.set_ylabel(f"relative error of the {what}")
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    with open(path_md, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/orbit_convergence")
    a = ap.parse_args()
    steps_list = [50, 100, 200, 400, 800]
    accuracies = [1e-6, 1e-8, 1e-10, 1e-11]
    results = [study(name, p, extra, steps_list, accuracies) for name, (p, extra) in CASES.items()]
    with open(a.out + ".json", "w") as fh:
        json.dump(results, fh, indent=1)
    write(results, a.out + ".md", a.out + ".png")


if __name__ == "__main__":
    main()
