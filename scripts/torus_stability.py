"""The stability of stored invariant circles (fila torus files, also those written before `fila torus`
computed it): each chosen point's multipliers (spectra/torus.py) from its nodes as stored, without a
new solve, as a table and a JSON record.

  python scripts/torus_stability.py results/qp1star_down.h5 -points 0 10 -1 -o qp1star_down_stability.json

Columns: the parameter, T [tau], rho, the circle's radius [rad], its two own multipliers' distance from
the unit circle (the resolution), the unstable normal directions, the three largest normal |mu| and
the leading one's argument [deg]."""
import argparse
import json
import time

import numpy as np

from fila_petsc.io.hdf5 import read_points, versions
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.point import TorusPoint
from fila_petsc.problems.torus import TorusProblem
from fila_petsc.solvers.accuracy import Accuracy
from fila_petsc.spectra.torus import torus_stability
from fila_petsc.states.torus import circle_radius


def run_accuracy(options_text):
    """The run's -accuracy (fila torus's default 1e-9 where it was not given): the flows' inner tolerance."""
    words = options_text.split()
    return float(words[words.index("-accuracy") + 1]) if "-accuracy" in words else 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("torus_file")
    ap.add_argument("-points", type=int, nargs="*", help="indices into the file's points (default: all)")
    ap.add_argument("-param", default="f")
    ap.add_argument("-o", help="JSON record")
    a = ap.parse_args()
    attrs, points = read_points(a.torus_file)
    setting = json.loads(attrs["summary"])
    chosen = range(len(points)) if a.points is None else [k % len(points) for k in a.points]
    rows = []
    print(f"{a.param:>10} {'T':>11} {'rho':>9} {'radius':>7} {'own err':>8} {'unst':>4}  leading normal |mu| (arg)")
    for k in chosen:
        pt = points[k]
        params = FilamentParams(**pt["params"])
        nodes = pt["data"]["nodes"]
        problem = TorusProblem(params, pt["data"]["q_ref"], len(nodes), a.param, setting["steps"], setting["order"],
                               Accuracy(run_accuracy(attrs["options"])))
        point = TorusPoint(pt["data"]["q_ref"], nodes, float(pt["attrs"]["T"]), float(pt["attrs"]["rho"]),
                           float(pt["params"][a.param]))
        t0 = time.perf_counter()
        try:
            st = torus_stability(problem, point)
        except (ArithmeticError, np.linalg.LinAlgError) as err:
            print(f"{point.lam:10.5f}  not computed: {err}")
            continue
        normal = st["multipliers"][~st["own"]]
        row = {"index": k, a.param: point.lam, "T": point.T, "rho": point.rho,
               "radius": circle_radius(nodes), "fourier_tail": float(pt["attrs"]["fourier_tail"]),
               "own_modulus_error": st["own_error"], "stability_resolved": st["resolved"],
               "unstable": st["unstable"], "undecided": st["undecided"],
               "normal_multipliers": [[float(z.real), float(z.imag)] for z in normal],
               "wall_s": time.perf_counter() - t0}
        rows.append(row)
        print(f"{point.lam:10.5f} {point.T:11.8f} {point.rho:9.6f} {row['radius']:7.3f} "
              f"{st['own_error']:8.1e} {st['unstable'] if st['resolved'] else '-':>4}  "
              + ", ".join(f"{abs(z):.5f}" for z in normal[:3])
              + f" ({np.degrees(np.angle(normal[0])):.2f}), {row['wall_s']:.0f} s", flush=True)
        if a.o:
            with open(a.o, "w") as fh:
                json.dump({"file": a.torus_file, "points": rows, "versions": versions(),
                           "units": {"T": "tau", "radius": "rad", "normal_multipliers": "[re, im] over T",
                                     "wall_s": "s"}}, fh, indent=1)


if __name__ == "__main__":
    main()
