"""Confusion of the state classifier on labelled states: every point of periodic branches whose state is
known by construction (named on the command line), integrated from the branch's converged orbit for
three periods (stable or not) and classified as a sweep would classify it.

  python scripts/classifier_confusion.py results/study3_whirling_k0.h5=whirling \
      results/study3_planar_k0.h5="in-plane beating" results/study3_periodic_k3.h5=P1 -o benchmarks/classifier_confusion.json
"""
import argparse
import dataclasses
import json
import time

import numpy as np

from fila_petsc.attractors.classify import LABELS, classify, model_symmetry
from fila_petsc.integrate.bdf import BDFIntegrator
from fila_petsc.io.branch_file import read_branch
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time


def branch_params(params, lam, param):
    names = {f.name for f in dataclasses.fields(FilamentParams)}
    kw = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in params.items() if k in names}
    kw.update(N=int(kw["N"]), planar=bool(kw["planar"]), **{param: float(lam)})
    return FilamentParams(**kw)


def sampled_orbit(fil, q, T, tau, periods=3, steps=200):
    """The tip over a few periods, with the time step the orbit was converged with (an unstable orbit
    integrated with another step drifts off it)."""
    integ = BDFIntegrator(fil, T * tau / steps)
    integ.start(q)
    t, tip = [0.0], [fil.tip(q)]
    for _ in range(periods * steps):
        integ.step()
        t.append(integ.t / tau)
        tip.append(fil.tip(integ.q))
    return np.array(t), np.array(tip)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("labelled", nargs="+", help="BRANCH.h5=label")
    ap.add_argument("-o", default="")
    ap.add_argument("--every", type=int, default=1, help="use every k-th point")
    a = ap.parse_args()
    rows, t0 = [], time.perf_counter()
    for item in a.labelled:
        path, expected = item.split("=", 1)
        assert expected in LABELS, expected
        meta, params, pts, _ = read_branch(path)
        for pt in pts[1::a.every]:                     # the first point of a Hopf branch is the steady state
            p = branch_params(params, pt.lam, meta["param"])
            fil = Filament(p)
            t, tip = sampled_orbit(fil, pt.q, pt.T, relaxation_time(p), steps=meta["orbit_steps"])
            c = classify(t, tip, p.N * p.dL, symmetry=model_symmetry(p))
            rows.append({"file": path, "expected": expected, "label": c.label, "confidence": c.confidence,
                         "lam": pt.lam, "T_branch": pt.T,
                         "T_classifier": c.periods[0] if c.periods else None,
                         "spread": c.features["spread"]})
    labels = sorted({r["expected"] for r in rows} | {r["label"] for r in rows}, key=LABELS.index)
    table = {e: {g: sum(r["expected"] == e and r["label"] == g for r in rows) for g in labels}
             for e in labels if any(r["expected"] == e for r in rows)}
    wrong = [r for r in rows if r["label"] != r["expected"]]
    per_err = [abs(r["T_classifier"] / r["T_branch"] - 1) for r in rows if r["T_classifier"]]
    out = {"points": len(rows), "correct": len(rows) - len(wrong), "confusion": table, "misclassified": wrong,
           "period_rel_error_max": max(per_err) if per_err else None,
           "period_rel_error_median": float(np.median(per_err)) if per_err else None,
           "wall_s": time.perf_counter() - t0}
    print("expected \\ classified: " + ", ".join(labels))
    for e, row in table.items():
        print(f"  {e:<18} " + "  ".join(f"{row[g]:>4d}" for g in labels))
    print(f"{out['correct']}/{out['points']} correct; period error median {out['period_rel_error_median']:.1e}, "
          f"max {out['period_rel_error_max']:.1e}")
    for r in wrong:
        print(f"  wrong: {r['file']} at {r['lam']:.3f}: {r['label']} (confidence {r['confidence']:.2f})")
    if a.o:
        with open(a.o, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
