"""What the pair studies share: a pair's phase-locked states followed in the spacing, each an orbit of
the full pair shot with one fixed map (fila_petsc.orbit with a layout), its relative-phase multiplier and
locking strength; the state the pair's IVP from upright reaches at each spacing; and their tables and
figure.

A state starts at the first (largest) spacing from one filament's orbit replicated with its lags and
reflections, and is followed in d by taking the orbit at one spacing as the guess at the next."""
import json
import sys
from pathlib import Path

import numpy as np

import fila_petsc


def record(result):
    """What a study keeps of a pair's orbit (fila_petsc.OrbitResult)."""
    s = result.summary
    mu = [complex(*z) for z in s["phase_multipliers"]]
    return {"period": s["period"], "lag": s["phase_lags"][1], "mirrored": s["mirrored"][1],
            "phase_multiplier": [mu[0].real, mu[0].imag] if mu else None,
            "locking_strength": s["locking_strength"][0] if mu else None, "stable": s["stable"],
            "unit_multiplier_error": s["unit_multiplier_errors"][0] if s["unit_multiplier_errors"] else None,
            "multipliers": s["floquet_multipliers"], "mean_bending_energy": s["mean_bending_energy"],
            "wall_s": s["orbit_wall_s"] + s.get("floquet_slepc_wall_s", 0.0)}


def solve(params, guess, layout, settings, **replicate):
    """The pair's orbit from `guess`, or the first line of why it failed."""
    try:
        return fila_petsc.orbit(params, guess, layout=layout, **settings, **replicate)
    except (fila_petsc.SolveFailure, ArithmeticError) as err:
        return str(err).splitlines()[0]


def follow(params, alone, layouts, states, settings, log=print):
    """{state: [row per spacing]}: each state of `states` ({name: (phases, mirrored)}) at each (d, layout)
    of `layouts` in turn, from one filament's orbit `alone` at the first and the last orbit found after."""
    rows = {name: [] for name in states}
    last = {name: None for name in states}
    for d, layout in layouts:
        for name, (phases, mirrored) in states.items():
            result = (solve(params, alone, layout, settings, phases=phases, mirrored=mirrored) if last[name] is None
                      else solve(params, last[name], layout, settings))
            if isinstance(result, str):
                rows[name].append({"spacing": d, "failed": result})
                log(f"d = {d:g} L, {name}: not found ({result})")
                continue
            last[name] = result
            rows[name].append({"spacing": d, **record(result)})
            r = rows[name][-1]
            log(f"d = {d:g} L, {name}: T = {r['period']:.9f} tau, lag {r['lag']:.6f}, mu_phi {r['phase_multiplier']}, "
                f"stable {r['stable']} ({r['wall_s']:.0f} s)")
    return rows


def same_state(a, b):
    """Whether two orbit records are one state: the same sense, lag and period (to the map's accuracy)."""
    return (a["mirrored"] == b["mirrored"] and abs((a["lag"] - b["lag"] + 0.5) % 1.0 - 0.5) < 1e-3
            and abs(a["period"] - b["period"]) < 1e-5 * a["period"])


def reached(params, layouts, rows, t_final, settings, log=print, init="upright"):
    """At each spacing, the state the pair's IVP from `init` (fila ivp's -ivp_init; each filament perturbed
    by its own forces, t_final tau) reaches: its end shot as an orbit and named by the followed state it
    is, or "another"."""
    out = []
    for d, layout in layouts:
        result = solve(params, fila_petsc.ivp(params, layout=layout, t_final=t_final, init=init), layout, settings)
        entry = {"spacing": d, **({"failed": result} if isinstance(result, str) else record(result))}
        if "failed" not in entry:
            entry["state"] = next((name for name, r in rows.items() for x in r
                                   if x["spacing"] == d and "failed" not in x and same_state(x, entry)), "another")
        out.append(entry)
        log(f"d = {d:g} L, the IVP from upright reaches: {entry.get('state', entry.get('failed'))}")
    return out


def is_state(r, state, sense=True):
    """Whether the orbit of row r is the state (phases, mirrored) (its lag within 0.05 of the state's,
    circularly, and, with `sense`, filament 1 reflected or not alike: a whirl's sense; a planar beat is its
    own reflection, so that its flag tells nothing): following it in d may have carried the solve onto
    another state."""
    phases, mirrored = state
    gap = abs((r["lag"] - phases[1] + 0.5) % 1.0 - 0.5)
    return gap < 0.05 and (not sense or r["mirrored"] == (1 in mirrored))


def multiplier_cell(r, state, sense=True):
    """|mu_phi| of a row, marked s where the orbit is stable; – where no orbit was found; the lag found
    where the orbit is another state than `state` ((phases, mirrored); is_state)."""
    if "failed" in r:
        return "–"
    if not is_state(r, state, sense):
        return f"another state (lag {r['lag']:.3f}{', reflected' if r['mirrored'] else ''})"
    if not r["phase_multiplier"]:
        return "no relative-phase multiplier among those computed" + (" (s)" if r["stable"] else "")
    return f"{abs(complex(*r['phase_multiplier'])):.6f}" + (" s" if r["stable"] else "")


def found(rows, state, sense=True):
    """The rows at which the state ((phases, mirrored)) was found as itself (is_state)."""
    return [r for r in rows if "failed" not in r and is_state(r, state, sense)]


def far_field_slope(rows, state, sense=True, count=3):
    """The slope of log |sigma| against log d over the `count` largest spacings the state was found at, or
    None where it was found at fewer."""
    far = [r for r in found(rows, state, sense) if r["locking_strength"]][:count]
    if len(far) < count:
        return None
    d, sigma = np.log([r["spacing"] for r in far]), np.log([abs(r["locking_strength"]) for r in far])
    return float(np.polyfit(d, sigma, 1)[0])


def tables(rows, states, spacings, ivps, ivp_t_final, init="upright", sense=True):
    """The markdown tables of a pair's followed states (`states`: {name: (phases, mirrored)}; `sense`, as
    is_state): |mu_phi| and the period against d, the stable states at each d with the IVP's, and the
    far-field slopes of the locking strength."""
    names = list(rows)
    head = ["| d / L | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    lines = ["The relative-phase multiplier |μ_φ| of each state (s: the orbit is stable, every multiplier but the "
             "unit one inside the unit circle; –: not found from the last spacing's orbit; another state: the solve "
             "from the last spacing's orbit converged onto an orbit of other lags, shown):", ""] + head
    lines += [f"| {d:g} | " + " | ".join(multiplier_cell(rows[n][k], states[n], sense) for n in names) + " |"
              for k, d in enumerate(spacings)]
    lines += ["", "Their periods [τ] (where found as themselves):", ""] + head
    lines += [f"| {d:g} | " + " | ".join(f"{rows[n][k]['period']:.7f}" if rows[n][k] in found(rows[n], states[n], sense)
                                         else "–" for n in names) + " |" for k, d in enumerate(spacings)]
    lines += ["", "The stable states at each spacing (more than one, separated by semicolons: bistable), and the "
              f"state the pair's IVP from {init} ({ivp_t_final:g} τ, each filament perturbed by its own forces) "
              "reaches:", "",
              f"| d / L | stable | IVP from {init} |", "|---|---|---|"]
    for k, (d, ivp) in enumerate(zip(spacings, ivps)):
        stable = [n for n in names if rows[n][k] in found(rows[n], states[n], sense) and rows[n][k]["stable"]]
        lines.append(f"| {d:g} | {'; '.join(stable) or 'none'} | "
                     f"{ivp.get('state', 'not resolved: ' + ivp.get('failed', '').replace('|', '/'))} |")
    lines += ["", "Far apart the locking strength σ = −ln|μ_φ| / T falls as a power of d: the slope of log |σ| "
              "against log d over the three largest spacings (the far field of a force parallel to a no-slip wall, "
              "and so the coupling, falls as d⁻³):", "", "| state | slope |", "|---|---|"]
    slopes = {n: far_field_slope(rows[n], states[n], sense) for n in names}
    lines += [f"| {n} | {'–' if slopes[n] is None else f'{slopes[n]:.3f}'} |" for n in names]
    return lines


def figure(rows, states, path, title, reference, sense=True):
    """|mu_phi| (filled where the orbit is stable) and |sigma| against d / L of each state where found as
    itself, with d^-3 through the reference state's farthest point."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for c, (name, state) in enumerate(rows.items()):
        ok = [r for r in found(state, states[name], sense) if r["phase_multiplier"]]
        d = np.array([r["spacing"] for r in ok])
        mu = np.array([abs(complex(*r["phase_multiplier"])) for r in ok])
        stable = np.array([r["stable"] for r in ok], dtype=bool)
        ax.semilogx(d, mu, "-", color=f"C{c}", label=name)
        ax.semilogx(d[stable], mu[stable], "o", color=f"C{c}")
        ax.semilogx(d[~stable], mu[~stable], "o", mfc="none", color=f"C{c}")
        bx.loglog(d, np.abs([r["locking_strength"] for r in ok]), "o-", color=f"C{c}", ms=4)
    far = found(rows[reference], states[reference], sense)[0]
    d = np.array([far["spacing"] / 4, far["spacing"]])
    bx.loglog(d, abs(far["locking_strength"]) * (d / far["spacing"]) ** -3, "k--", label="d⁻³")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel("d / L")
    ax.set_ylabel("|μ_φ| (filled: stable orbit)")
    ax.legend(fontsize=8)
    bx.set_xlabel("d / L")
    bx.set_ylabel("|σ| = |ln|μ_φ|| / T  [1/τ]")
    bx.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def command(main, report, default):
    """A pair study's command line: `locking.py [OUT] [--report]`: the study into OUT (default `default`),
    or with --report its README and figures made again from OUT/locking.json."""
    where = Path(next((a for a in sys.argv[1:] if not a.startswith("--")), default))
    if "--report" in sys.argv:
        report(json.loads((where / "locking.json").read_text()), where)
    else:
        main(where)
