#!/usr/bin/env python3
"""What the transition-zone additions cost (docs/model.md): the time per implicit step of one filament
(BDF2, dt = 2e-3 tau, whirling at f = 40) uniform, with a base zone's stiffness and anisotropy profiles,
and with a compliant base (a spring, and pinned), side by side in one run, interleaved in turn; the medians of
`-repeat` runs of `-steps` steps and their ratios to the uniform filament's.

  python scripts/bench_profiles.py [-o benchmarks/bench_profiles.json] [-N 20] [-steps 2000] [-repeat 5]
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.integrate.bdf import BDFIntegrator
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams, base_zone
from fila_petsc.model.tau import relaxation_time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", default="results/bench_profiles.json")
    ap.add_argument("-N", type=int, default=20)
    ap.add_argument("-steps", type=int, default=2000)
    ap.add_argument("-repeat", type=int, default=5)
    a = ap.parse_args()
    p = FilamentParams(N=a.N, f=40.0)
    stiffness, beta = base_zone(a.N, 0.2, 2.0, 2.0)
    cases = {"uniform": p, "zone (0.2 L, k = 2, b = 2)": p.with_(stiffness_profile=stiffness, beta_profile=beta),
             "spring base (K_base = 10)": p.with_(base="spring", base_stiffness=10.0),
             "pinned base": p.with_(base="pinned")}
    start = fila_petsc.ivp(p, t_final=2.0).q[-1]          # a whirling state, the same start for each
    walls = {name: [] for name in cases}
    iterations = {}
    names = list(cases)
    for r in range(a.repeat):
        # interleaved, each repeat starting one case later: the machine's drift and a first run's warm-up
        # shared alike
        for name in names[r % len(names):] + names[:r % len(names)]:
            params = cases[name]
            integ = BDFIntegrator(Filament(params), 2e-3 * relaxation_time(params), 2)
            integ.start(start)
            t0 = time.perf_counter()
            for _ in range(a.steps):
                integ.step()
            walls[name].append((time.perf_counter() - t0) / a.steps)
            iterations[name] = integ.total_iters / a.steps
    uniform = float(np.median(walls["uniform"]))
    rows = [{"case": name, "ms_per_step": 1e3 * float(np.median(w)), "ratio": float(np.median(w)) / uniform,
             "scatter": float(np.ptp(w) / np.median(w)), "broyden_iterations_per_step": iterations[name]}
            for name, w in walls.items()]
    out = {"N": a.N, "f": p.f, "steps": a.steps, "repeat": a.repeat, "rows": rows,
           "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
           "units": {"ms_per_step": "ms (median)", "scatter": "range over the median"}}
    Path(a.o).parent.mkdir(parents=True, exist_ok=True)
    Path(a.o).write_text(json.dumps(out, indent=1))
    for r in rows:
        print(f"{r['case']}: {r['ms_per_step']:.4f} ms per step ({r['ratio']:.3f} x uniform, scatter "
              f"{r['scatter']:.2f}; {r['broyden_iterations_per_step']:.2f} Broyden iterations)")
    print(f"wrote {a.o}")


if __name__ == "__main__":
    main()
