#!/usr/bin/env python3
"""Two whirling filaments side by side (kappa0 = 0, beta = 1, f = 40; bases on a line along x, d apart):
every phase-locked state the symmetries give, followed from far apart (d = 8 L) inward to d = L/4, each
an orbit of the full pair shot with one fixed map (BDF5, STEPS steps per period), its relative-phase
multiplier and locking strength; and which of them the pair's IVP from upright reaches at each d
(studies/pairs.py).

The four states: co-rotating (both whirl the same way) in phase and in anti-phase, fixed by the exchange
of the bases by the turn by pi about the wall normal through their midpoint; counter-rotating (filament 1
reflected, y -> -y in its frame) with lags 0 and 1/2, fixed by the mirror x -> -x through the midpoint.

Writes OUT/locking.json, and from it OUT/README.md and OUT/locking.png (`report`: a report made again
from a stored locking.json with `--report`).

  python studies/pair_whirl/locking.py OUT [--report]"""
import json
import sys
import time
from pathlib import Path

import fila_petsc
from fila_petsc.model.array import ArrayLayout
from fila_petsc.model.params import FilamentParams

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pairs import command, figure, follow, reached, tables  # noqa: E402  what the pair studies share

P = FilamentParams(N=20, f=40.0)
L = P.N * P.dL
SETTINGS = {"steps": 100, "order": 5}
SPACINGS = (8.0, 6.0, 4.0, 3.0, 2.0, 1.5, 1.0, 0.75, 0.5, 0.375, 0.25)     # d / L, outward in
STATES = {"co-rotating, in phase": ((0.0, 0.0), ()), "co-rotating, anti-phase": ((0.0, 0.5), ()),
          "counter-rotating, lag 0": ((0.0, 0.0), (1,)), "counter-rotating, lag 1/2": ((0.0, 0.5), (1,))}
IVP_T_FINAL = 40.0     # tau, from upright


def main(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    say = (lambda line: print(line, flush=True))
    alone = fila_petsc.orbit(P, fila_petsc.ivp(P, t_final=15), **SETTINGS)
    say(f"one filament: T = {alone.T:.9f} tau")
    layouts = [(d, ArrayLayout.line(2, d * L)) for d in SPACINGS]
    rows = follow(P, alone, layouts, STATES, SETTINGS, say)
    ivps = reached(P, layouts, rows, IVP_T_FINAL, SETTINGS, say)
    data = {"params": P.as_dict(), "L": L, **SETTINGS, "single_period": alone.T,
            "single_multipliers": alone.summary["floquet_multipliers"], "states": rows, "ivp_t_final": IVP_T_FINAL,
            "ivps": ivps, "wall_s": time.perf_counter() - t0, "versions": alone.summary["versions"],
            "units": {"spacing": "L", "period": "tau", "lag": "periods (filament 1's lead on filament 0)",
                      "locking_strength": "1/tau", "mean_bending_energy": "K_B/L", "wall_s": "s"}}
    (out / "locking.json").write_text(json.dumps(data, indent=1))
    report(data, out)


def report(data, out):
    """OUT/README.md and OUT/locking.png from the study's record."""
    rows = data["states"]
    lines = [
        "# Two whirling filaments: their phase-locked states against the spacing", "",
        f"Written by `studies/pair_whirl/run.sh` (fila_petsc {data['versions']['fila_petsc']}, "
        f"{data['wall_s'] / 60:.0f} min on 1 core).",
        f"N = {P.N}, L = {L:g} a, κ0 = 0, β = 1, f = {P.f:g} K_B/L², rpy-wall; the bases at (±d/2, 0); every orbit "
        f"the full pair's, shot with BDF{SETTINGS['order']} at {SETTINGS['steps']} steps per period (one filament "
        f"alone: T = {data['single_period']:.9f} τ). Each state is followed inward from d = {SPACINGS[0]:g} L, the orbit "
        "at one d the guess at the next ([docs/arrays.md](../../docs/arrays.md)). Co-rotating: both whirl the same "
        "way; counter-rotating: filament 1 the other way (its path filament 0's reflected, y → −y in its frame); the "
        "lag is filament 1's lead on filament 0 (on the reflected path for counter-rotating states), 0 and 1/2 fixed "
        "by the pair's symmetries.", ""]
    lines += tables(rows, STATES, SPACINGS, data["ivps"], data["ivp_t_final"])
    lines += ["", "![relative-phase multipliers and locking strength against d](locking.png)", ""]
    (out / "README.md").write_text("\n".join(lines))
    figure(rows, STATES, out / "locking.png", f"two whirling filaments, f = {P.f:g}, N = {P.N}", "co-rotating, in phase")


if __name__ == "__main__":
    command(main, report, "results/pair_whirl")
