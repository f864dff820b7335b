#!/usr/bin/env python3
"""Two asymmetric in-plane beaters (kappa0 = 3 pi/4, beta = 2, f = 40: the beating the paper shows the
anisotropy stabilises), side by side (bases along y, across the beat plane) and in tandem (bases along x,
in the beat plane): their in-phase and anti-phase locked states followed in the spacing from d = 8 L
inward, each an orbit of the full pair shot with one fixed map (BDF5, 100 steps per period), its
relative-phase multiplier and locking strength, and the state the pair's IVP from each filament's
steady state reaches at each d (studies/pairs.py): the comb plate's question of which locking the fluid
alone selects.

Writes OUT/locking.json, and from it OUT/README.md and OUT/locking_{side,tandem}.png (`report`: a report
made again from a stored locking.json with `--report`).

  python studies/pair_beat/locking.py OUT [--report]"""
import json
import math
import sys
import time
from pathlib import Path

import fila_petsc
from fila_petsc.model.array import ArrayLayout
from fila_petsc.model.params import FilamentParams

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pairs import command, figure, follow, reached, tables  # noqa: E402  what the pair studies share

P = FilamentParams(N=20, f=40.0, kappa0=3 * math.pi / 4, beta=2.0)
L = P.N * P.dL
SETTINGS = {"steps": 100, "order": 5}
SPACINGS = (8.0, 4.0, 2.0, 1.5, 1.0, 0.75, 0.5, 0.375)     # d / L, outward in
ARRANGEMENTS = {"side": ("side by side (bases along y, across the beat plane)", math.pi / 2),
                "tandem": ("in tandem (bases along x, in the beat plane)", 0.0)}
STATES = {"in phase": ((0.0, 0.0), ()), "anti-phase": ((0.0, 0.5), ())}
IVP_T_FINAL, IVP_INIT = 40.0, "steady"


def main(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    say = (lambda line: print(line, flush=True))
    alone = fila_petsc.orbit(P, fila_petsc.ivp(P, t_final=30, init=IVP_INIT), **SETTINGS)
    say(f"one filament: T = {alone.T:.9f} tau, multipliers {alone.summary['floquet_multipliers'][:3]}")
    data = {"params": P.as_dict(), "L": L, **SETTINGS, "single_period": alone.T,
            "single_multipliers": alone.summary["floquet_multipliers"], "ivp_t_final": IVP_T_FINAL,
            "ivp_init": IVP_INIT, "arrangements": {}, "versions": alone.summary["versions"],
            "units": {"spacing": "L", "period": "tau", "lag": "periods (filament 1's lead on filament 0)",
                      "locking_strength": "1/tau", "mean_bending_energy": "K_B/L", "wall_s": "s"}}
    for key, (title, direction) in ARRANGEMENTS.items():
        say(f"-- {title}")
        layouts = [(d, ArrayLayout.line(2, d * L, direction=direction)) for d in SPACINGS]
        rows = follow(P, alone, layouts, STATES, SETTINGS, say)
        ivps = reached(P, layouts, rows, IVP_T_FINAL, SETTINGS, say, init=IVP_INIT)
        data["arrangements"][key] = {"title": title, "direction": direction, "states": rows, "ivps": ivps}
    data["wall_s"] = time.perf_counter() - t0
    (out / "locking.json").write_text(json.dumps(data, indent=1))
    report(data, out)


def report(data, out):
    """OUT/README.md and OUT/locking_{side,tandem}.png from the study's record."""
    sections = []
    for key, arrangement in data["arrangements"].items():
        title, rows = arrangement["title"], arrangement["states"]
        # a planar beat is its own reflection: whether a filament's path is told reflected says nothing of its state
        figure(rows, STATES, out / f"locking_{key}.png", f"two beaters {title}, f = {P.f:g}, N = {P.N}", "in phase",
               sense=False)
        sections += [f"## {title[0].upper() + title[1:]}", ""]
        sections += tables(rows, STATES, SPACINGS, arrangement["ivps"], data["ivp_t_final"], data["ivp_init"],
                           sense=False)
        sections += ["", f"![relative-phase multipliers and locking strength against d](locking_{key}.png)", ""]
    lines = [
        "# Two asymmetric in-plane beaters: in-phase against anti-phase locking", "",
        f"Written by `studies/pair_beat/run.sh` (fila_petsc {data['versions']['fila_petsc']}, "
        f"{data['wall_s'] / 60:.0f} min on 1 core).",
        f"N = {P.N}, L = {L:g} a, κ0 = 3π/4, β = 2, f = {P.f:g} K_B/L², rpy-wall; the bases d apart, each "
        f"filament's rest plane (x, z); every orbit the full pair's, shot with BDF{SETTINGS['order']} at "
        f"{SETTINGS['steps']} steps per period (one filament alone: T = {data['single_period']:.9f} τ, stable). "
        f"Each state is followed inward from d = {SPACINGS[0]:g} L, the orbit at one d the guess at the next "
        "([docs/arrays.md](../../docs/arrays.md)); the lag is filament 1's lead on filament 0 in periods.", ""]
    lines += sections
    (out / "README.md").write_text("\n".join(lines))


if __name__ == "__main__":
    command(main, report, "results/pair_beat")
