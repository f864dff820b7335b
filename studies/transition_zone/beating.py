#!/usr/bin/env python3
"""Whether an anisotropic base alone stabilises the paper's asymmetric in-plane beating (kappa0 = 3 pi/4):
the paper needs beta = 2 along the whole filament. For a zone of anisotropy b over the links within
length l of the base (beta = 1 beyond it), the largest off-plane Floquet multiplier of the planar orbit:
below 1 the beating is stable in 3D. The orbit itself is the planar model's, which the anisotropy does not
touch, so it is the same for every zone; its off-plane multipliers come from the off-plane block of the
3D linearisation (fila orbit's planar split), with tangent-linear products (multipliers up to 1e9
resolved). For each b and f the zone's shortest stabilising length is bracketed between two link
counts. Writes OUT/beating.json and OUT/beating.png, and appends its section to OUT/README.md (onsets.py
writes the rest; run.sh runs both).

  python studies/transition_zone/beating.py OUT"""
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.model.params import FilamentParams, base_zone

N = 20
FORCES = (40.0, 60.0)
ANISOTROPY = (1.5, 2.0, 4.0)
LENGTHS = tuple(j / N for j in range(N))       # a step zone of j links (j = N - 1: every link)
SETTINGS = {"steps": 100, "order": 5}


def off_plane(result):
    """The largest off-plane multiplier's modulus."""
    return float(max(abs(complex(*z)) for z in result.summary["off_plane_multipliers"]))


def main(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    base = FilamentParams(N=N, kappa0=3 * math.pi / 4)
    rows, orbits = [], {}
    for f in FORCES:
        p = base.with_(f=f)
        beating = fila_petsc.ivp(p.with_(planar=True), t_final=30, init="arc")
        uniform = fila_petsc.orbit(p, beating, **SETTINGS)
        orbits[f] = {"period": uniform.T, "uniform_off_plane": off_plane(uniform),
                     "whole_beta2_off_plane": off_plane(fila_petsc.orbit(p.with_(beta=2.0), uniform, **SETTINGS))}
        print(f"f = {f:g}: T = {uniform.T:.9f} tau, largest off-plane multiplier {orbits[f]['uniform_off_plane']:.4g} "
              f"(beta = 2 throughout: {orbits[f]['whole_beta2_off_plane']:.4g})", flush=True)
        for b in ANISOTROPY:
            for length in LENGTHS:
                stiffness, beta = base_zone(N, length, 1.0, b)
                result = fila_petsc.orbit(p.with_(stiffness_profile=stiffness, beta_profile=beta), uniform, **SETTINGS)
                rows.append({"f": f, "b": b, "length": length, "links": int(round(length * N)), "period": result.T,
                             "off_plane": off_plane(result), "stable": result.summary["stable"]})
                print(f"  b = {b:g}, {rows[-1]['links']} links: largest off-plane multiplier {rows[-1]['off_plane']:.4g}",
                      flush=True)
    record = {"script": "studies/transition_zone/beating.py", "N": N, "kappa0": 3 * math.pi / 4, **SETTINGS,
              "orbits": {str(f): o for f, o in orbits.items()}, "rows": rows, "wall_s": time.perf_counter() - t0,
              "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
              "units": {"length": "L (the zone: links within it of the base)", "f": "K_B/L^2", "period": "tau",
                        "off_plane": "modulus of the largest off-plane Floquet multiplier"}}
    (out / "beating.json").write_text(json.dumps(record, indent=1))
    figure(rows, out / "beating.png")
    with open(out / "README.md", "a") as fh:
        fh.write(report(record))


def shortest(rows, f, b):
    """(links, length) of the shortest stabilising zone for (f, b), or None where none does."""
    stable = [r for r in rows if r["f"] == f and r["b"] == b and r["off_plane"] < 1]
    return min(((r["links"], r["length"]) for r in stable), default=None)


def report(record):
    rows, orbits = record["rows"], record["orbits"]
    head = "| b | " + " | ".join(f"f = {float(f):g}" for f in orbits) + " |"
    cells = []
    for b in ANISOTROPY:
        out = []
        for f in orbits:
            s = shortest(rows, float(f), b)
            out.append("none" if s is None else f"{s[0]} links ({s[1]:.2f} L)")
        cells.append(f"| {b:g} | " + " | ".join(out) + " |")
    columns = ["| links | l / L | " + " | ".join(f"b = {b:g}, f = {float(f):g}" for f in orbits for b in ANISOTROPY)
               + " |",
               "|---" * (2 + len(orbits) * len(ANISOTROPY)) + "|"]
    for j in range(len(LENGTHS)):
        values = [next(r["off_plane"] for r in rows if r["f"] == float(f) and r["b"] == b and r["links"] == j)
                  for f in orbits for b in ANISOTROPY]
        columns.append(f"| {j} | {j / N:.2f} | " + " | ".join(f"{v:.3g}" for v in values) + " |")
    whole = ", ".join(f"{o['whole_beta2_off_plane']:.3g} at f = {float(f):g}" for f, o in orbits.items())
    # the profile's check: b = 2 over every link is beta = 2 throughout
    check = max(abs(next(r["off_plane"] for r in rows if r["f"] == float(f) and r["b"] == 2.0
                         and r["links"] == len(LENGTHS) - 1) / o["whole_beta2_off_plane"] - 1) for f, o in orbits.items())
    uniform = ", ".join(f"{o['uniform_off_plane']:.3g} at f = {float(f):g} (T = {o['period']:.6f} τ)"
                        for f, o in orbits.items())
    return f"""
## An anisotropic base and the asymmetric in-plane beating

Written by `studies/transition_zone/beating.py` ({record['wall_s']:.0f} s). κ0 = 3π/4, N = {record['N']}: the
asymmetric in-plane beating, the planar model's orbit (BDF{record['order']}, {record['steps']} steps per
period), is unstable in 3D at β = 1, its largest off-plane Floquet multiplier {uniform}, and stable with
β = 2 along the whole filament (the paper's case: {whole}; the zone of b = 2 over every link below gives
the same to {check:.1e} relative, the profile's check). The planar orbit does not depend on β; a zone of
anisotropy b over the links within l of the base (β = 1 beyond) changes only its off-plane multipliers
(the off-plane block of the 3D linearisation). The shortest zone that makes the beating stable in 3D
(its largest off-plane multiplier below 1), to one link (0.05 L):

{head}
|---{"|---" * len(orbits)}|
{chr(10).join(cells)}

The largest off-plane multiplier against the zone's length (0 links: β = 1 throughout; {len(LENGTHS) - 1}
links: every link):

{chr(10).join(columns)}

![the largest off-plane multiplier against the zone length](beating.png)
"""


def figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for c, b in enumerate(ANISOTROPY):
        for f, style in zip(FORCES, ("-", "--")):
            sel = [r for r in rows if r["b"] == b and r["f"] == f]
            ax.semilogy([r["length"] for r in sel], [r["off_plane"] for r in sel], style, marker="o", ms=3,
                        color=f"C{c}", label=f"b = {b:g}, f = {f:g}")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_xlabel("zone length / L")
    ax.set_ylabel("largest off-plane multiplier |μ|")
    ax.set_title("asymmetric in-plane beating, κ0 = 3π/4: a base zone of anisotropy b", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/transition_zone")
