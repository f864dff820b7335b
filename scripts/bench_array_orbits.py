#!/usr/bin/env python3
"""The cost of phase-locked orbits of arrays, side by side in one run (docs/arrays.md):

- one filament's whirling orbit with its multipliers at the defaults (-accuracy 1e-6: steps chosen,
  BDF5), the reference;
- a pair L apart in anti-phase at the same defaults, from that orbit;
- a ring of M whirling filaments (neighbours about L apart), the wave k = 1: by its symmetry (1/M of the
  period shot, -orbit_symmetry wave) and whole (M segments of 1/M, the same discrete map), each with
  its multipliers, at a fixed map (BDF5, `-steps` per period).

Wall times are medians of `-repeat` runs; every ratio is to the one filament's orbit of the same run.

  python scripts/bench_array_orbits.py [-o benchmarks/bench_array_orbits.json] [-N 20] [-M 8] [-steps 96]
      [-repeat 1]
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.model.array import ArrayLayout
from fila_petsc.model.params import FilamentParams


def timed(repeat, solve):
    walls, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = solve()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", default="results/bench_array_orbits.json")
    ap.add_argument("-N", type=int, default=20)
    ap.add_argument("-f", type=float, default=40.0)
    ap.add_argument("-M", type=int, default=8)
    ap.add_argument("-steps", type=int, default=96)
    ap.add_argument("-repeat", type=int, default=1)
    a = ap.parse_args()
    p = FilamentParams(N=a.N, f=a.f)
    L = p.N * p.dL
    guess = fila_petsc.ivp(p, t_final=15)
    rows = []

    def row(name, wall, result, **extra):
        s = result.summary
        rows.append({"case": name, "wall_s": wall, "period": result.T, "steps": s["steps"], "map_order": s["map_order"],
                     "segments": s["segments"], "time_maps": s["time_maps"],
                     "multipliers": s.get("floquet_multipliers"), "phase_lags": s.get("phase_lags"), **extra})
        print(f"{name}: {wall:.1f} s, T = {result.T:.9f} tau ({s['steps']} steps, BDF{s['map_order']})", flush=True)

    wall, alone = timed(a.repeat, lambda: fila_petsc.orbit(p, guess))
    row("one filament, defaults", wall, alone)
    pair = ArrayLayout.line(2, L)
    wall, result = timed(a.repeat, lambda: fila_petsc.orbit(p, alone, layout=pair, phases=(0.0, 0.5)))
    row("pair L apart, anti-phase, defaults", wall, result)
    radius = L / (2 * np.sin(np.pi / a.M))
    ring = ArrayLayout.ring(a.M, radius)
    fixed = dict(steps=a.steps, order=5)
    wall, reduced = timed(a.repeat, lambda: fila_petsc.orbit(p, alone, layout=ring, symmetry="wave", wave=1, **fixed))
    row(f"ring of {a.M}, wave 1, by symmetry", wall, reduced, radius=radius)
    wall, whole = timed(a.repeat, lambda: fila_petsc.orbit(p, alone, layout=ring, phases=tuple(np.arange(a.M) / a.M),
                                                            segments=a.M, **fixed))
    row(f"ring of {a.M}, wave 1, whole ({a.M} segments)", wall, whole, radius=radius,
        period_difference=abs(whole.T - reduced.T))
    reference = rows[0]["wall_s"]
    for r in rows:
        r["ratio_to_one_filament"] = r["wall_s"] / reference
    out = {"params": p.as_dict(), "L": L, "M": a.M, "repeat": a.repeat, "rows": rows,
           "versions": alone.summary["versions"], "units": {"wall_s": "s", "period": "tau", "radius": "a"}}
    Path(a.o).parent.mkdir(parents=True, exist_ok=True)
    Path(a.o).write_text(json.dumps(out, indent=1))
    print("\n".join(f"{r['case']}: {r['wall_s']:.1f} s ({r['ratio_to_one_filament']:.1f}x)" for r in rows))
    print(f"wrote {a.o}")


if __name__ == "__main__":
    main()
