#!/usr/bin/env python3
"""Error and cost of the model levels (docs/models.md).

Levels: -fil_mobility rpy-wall | rpy | local in 3D, and the planar model (-fil_planar, with each
mobility for the planar state), each at -fil_N 10, 20, 40. -fil_dL stays at its default 2.2a: f is in
K_B/L^2 with L = N dL, kappa0 is the total turning angle and time is in the tau of the same N and
mobility, so the paper's (kappa0, beta, f) mean the same at every N; dL >= 2a forbids N = 40 at the
paper's L = 44a, so N also sets the slenderness L/a = 2.2 N.

Measurements, each by `fila` commands:
  hopf_k0    the Hopf point of the upright state, kappa0 = 0, beta = 1 (fila continue, f 30 -> 45)
  hopf_3pi4  the in-plane Hopf point at kappa0 = 3pi/4 (the Hopf point whose mode rotates about y)
  whirl      whirling at (0, 1, 40): fila ivp, then fila orbit -accuracy 1e-7 (3D levels only)
  beat       planar beating at (0, 1, 40): fila ivp of the planar model, then fila orbit in the planar
             model, or in 3D (-fil_planar false, -orbit_segments 0: it is unstable off the plane)
Each row's error is against rpy-wall at N = 40 (the planar model at N = 40 for beating, which is the
3D model's orbit to round-off), its cost against rpy-wall at N = 20 (3D), the project default.
The JSON is rewritten after every measurement; a rerun skips the rows it already holds.

    .venv/bin/python scripts/model_levels.py --json results/model_levels.json [--quick] [--table]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import h5py
import numpy as np

FILA = [sys.executable, "-m", "fila_petsc"]
LEVELS = {  # name: (3D?, options)
    "rpy-wall": (True, []),
    "rpy": (True, ["-fil_mobility", "rpy"]),
    "local": (True, ["-fil_mobility", "local"]),
    "planar": (False, ["-fil_planar"]),
    "planar rpy": (False, ["-fil_planar", "-fil_mobility", "rpy"]),
    "planar local": (False, ["-fil_planar", "-fil_mobility", "local"]),
}
# planar + rpy/local equals rpy/local in 3D on the planar steady states exactly, so the Hopf points
# are measured in the planar model with rpy-wall only
MEASUREMENTS = {
    "hopf_k0": ["rpy-wall", "rpy", "local", "planar"],
    "hopf_3pi4": ["rpy-wall", "rpy", "local", "planar"],
    "whirl": ["rpy-wall", "rpy", "local"],
    "beat": ["planar", "planar rpy", "planar local", "rpy-wall"],
}
HOPF, ORBIT = (("f_hopf", "K_B/L^2"), ("omega_hopf", "1/tau")), (("period", "tau"), ("energy", "K_B/L"))
QUANTITIES = {"hopf_k0": HOPF, "hopf_3pi4": HOPF, "whirl": ORBIT, "beat": ORBIT}
REFERENCE = {"hopf_k0": "rpy-wall", "hopf_3pi4": "rpy-wall", "whirl": "rpy-wall", "beat": "planar"}
# N = 40 last and in this order: the references first, the costliest (3D orbits) last
ORDER_40 = [("hopf_k0", "rpy-wall"), ("beat", "planar"), ("whirl", "rpy-wall"), ("hopf_3pi4", "rpy-wall"),
            ("hopf_k0", "planar"), ("hopf_3pi4", "planar"), ("beat", "planar rpy"), ("beat", "planar local"),
            ("hopf_k0", "rpy"), ("hopf_k0", "local"), ("hopf_3pi4", "rpy"), ("hopf_3pi4", "local"),
            ("whirl", "local"), ("whirl", "rpy"), ("beat", "rpy-wall")]
CHEAP_S = 20.0          # a measurement faster than this is repeated (3 runs, the median wall time)
# at N = 40 (L = 88a) the steady SNES's default target 1e-10 rad/tau stalls in its line search at
# kappa0 = 3pi/4 (|F| = 5e-11 reported as not converged), so N = 40 takes 1e-9 there; the orbits keep
# -accuracy 1e-7, and fail at N = 40: fila orbit runs its BDF2 steps to min(A, 1e-10)/100 = 1e-12 whatever
# A, below the steps' round-off (about 3e-12) at that length
ACCURACY = {"continue": lambda N: 1e-10 if N <= 20 else 1e-9}
IVP = ["-fil_f", 40, "-ivp_t_final", 6, "-ivp_dt", 0.002, "-ivp_output_dt", 0.005]


def command(args):
    return "fila " + " ".join(map(str, args))


def run(args):
    """One fila command; its wall time. Raises with the command's last error line on failure."""
    t = time.perf_counter()
    res = subprocess.run(FILA + [str(a) for a in args] + ["-quiet"], capture_output=True, text=True)
    wall = time.perf_counter() - t
    if res.returncode != 0:
        lines = (res.stderr or res.stdout).strip().splitlines()
        raise RuntimeError(f"status {res.returncode}: {lines[-1] if lines else ''}", command(args))
    return wall


def hopf(opts, N, kappa0, work, tag):
    """Steady branch f 30 -> 45 with its located Hopf points; the in-plane one (mode about y)."""
    out = os.path.join(work, f"{tag}.h5")
    cmds = [["continue", *opts, "-fil_kappa0", kappa0, "-fil_f", 30, "-cont_end", 45, "-cont_nev", 8,
             "-accuracy", ACCURACY["continue"](N), "-o", out]]
    if os.path.exists(out):     # a repeat: continue refuses to overwrite a finished branch
        os.remove(out)
    walls = [run(cmds[0])]
    with h5py.File(out, "r") as f:
        for key in sorted(f.get("special", {})):
            s = f["special"][key]
            if s.attrs["type"] != "hopf":
                continue
            v = s["vector"][()]
            frac = 1.0 if "-fil_planar" in opts else float(
                (np.abs(v.reshape(-1, 3)) ** 2)[:, 1].sum() / np.sum(np.abs(v) ** 2))
            if frac > 0.5 or kappa0 == 0:       # kappa0 = 0: a double point, both pairs at once
                ev = s["eigenvalues"][()]
                k = np.argmin(np.abs(ev[:, 0]))
                return cmds, walls, [float(s.attrs["lam"]), abs(float(ev[k, 1]))]
    raise RuntimeError("no in-plane Hopf point in f = 30..45")


def orbit(opts, planar_ivp, work, tag):
    """IVP at (0, 1, 40), then the orbit from it; period and mean bending energy."""
    ivp, summ = os.path.join(work, f"{tag}_ivp.h5"), os.path.join(work, f"{tag}.json")
    ivp_opts = ["-fil_planar"] + [o for o in opts if o != "-fil_planar"] if planar_ivp else opts
    cmds = [["ivp", *ivp_opts, *IVP, "-o", ivp],
            ["orbit", *opts, "-fil_f", 40, "-orbit_init_file", ivp, "-accuracy", 1e-7, "-floquet_method", "none",
             "-summary", summ]]
    if planar_ivp and "-fil_planar" not in opts:      # the planar guess in 3D: say so, solve it in 3D (not the
        cmds[1] += ["-fil_planar", "false", "-orbit_planar", "false", "-orbit_segments", 0]   # planar split)
    walls = [run(c) for c in cmds]
    with open(summ) as f:
        s = json.load(f)
    if not s["converged"]:
        raise RuntimeError("orbit not converged")
    return cmds, walls, [s["period"], s["mean_bending_energy"]]


def measure(name, level, N, work):
    opts = LEVELS[level][1] + ["-fil_N", N]
    tag = f"{name}_{level.replace(' ', '-')}_N{N}"
    if name == "hopf_k0":
        return hopf(opts, N, 0, work, tag)
    if name == "hopf_3pi4":
        return hopf(opts, N, 3 * np.pi / 4, work, tag)
    return orbit(opts, name == "beat", work, tag)


def fill_errors(rows):
    """Relative error against the reference level at N = 40, cost ratio against rpy-wall at N = 20."""
    by = {(r["measurement"], r["level"], r["N"], r["quantity"]): r for r in rows}
    for r in rows:
        ref = by.get((r["measurement"], REFERENCE[r["measurement"]], 40, r["quantity"]))
        default = by.get((r["measurement"], "rpy-wall", 20, r["quantity"]))
        ok = lambda o: o is not None and o["value"] is not None and r["value"] is not None
        r["error"] = (r["value"] - ref["value"]) / ref["value"] if ok(ref) else None
        r["diff_default"] = (r["value"] - default["value"]) / default["value"] if ok(default) else None
        r["cost_ratio"] = r["wall_s"] / default["wall_s"] if default and r["wall_s"] and default["wall_s"] else None


def plan(quick):
    rows = [(m, lev, N) for N in (10, 20) for m, levels in MEASUREMENTS.items() for lev in levels]
    return rows if quick else rows + [(m, lev, 40) for m, lev in ORDER_40]


def table(rows):
    print("| measurement | quantity | level | N | value | units | error vs N = 40 | vs rpy-wall N = 20 | wall [s] | cost ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    pct = lambda x: "–" if x is None else f"{100 * x:+.3f} %"
    for r in sorted(rows, key=lambda r: (list(MEASUREMENTS).index(r["measurement"]), r["quantity"],
                                         list(LEVELS).index(r["level"]), r["N"])):
        v = "failed (note in the JSON)" if r["value"] is None else f"{r['value']:.6g}"
        c = "–" if r["cost_ratio"] is None else f"{r['cost_ratio']:.2g}"
        w = "–" if r["wall_s"] is None else f"{r['wall_s']:.1f}"
        print(f"| {r['measurement']} | {r['quantity']} | {r['level']} | {r['N']} | {v} | {r['units']} "
              f"| {pct(r['error'])} | {pct(r['diff_default'])} | {w} | {c} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True, help="rows (read to resume, rewritten after each measurement)")
    ap.add_argument("--quick", action="store_true", help="N = 10 and 20 only (a smoke check)")
    ap.add_argument("--table", action="store_true", help="only print the markdown table of the JSON")
    args = ap.parse_args()
    rows = json.load(open(args.json)) if os.path.exists(args.json) else []
    if not args.table:
        work = os.path.splitext(args.json)[0] + "_files"
        os.makedirs(work, exist_ok=True)
        done = {(r["measurement"], r["level"], r["N"]) for r in rows}
        for name, level, N in plan(args.quick):
            if (name, level, N) in done:
                continue
            print(f"{name} {level} N={N} ...", flush=True)
            walls, note, cmd = [], None, ""
            try:
                while True:     # repeat cheap ones; the values are deterministic, so the last is kept
                    cmds, w, values = measure(name, level, N, work)
                    walls.append(sum(w))
                    cmd = " && ".join(map(command, cmds))
                    if walls[0] > CHEAP_S or len(walls) == 3:
                        break
            except RuntimeError as e:   # e.g. no whirling at f = 40 where f* > 40: a row that says so
                note, values = e.args[0], [None] * len(QUANTITIES[name])
                cmd = e.args[1] if len(e.args) > 1 else cmd
            for (q, u), v in zip(QUANTITIES[name], values):
                rows.append({"measurement": name, "level": level, "N": N, "quantity": q, "value": v,
                             "units": u, "wall_s": statistics.median(walls) if walls else None,
                             "repeats": len(walls), "note": note,
                             "command": cmd})
            fill_errors(rows)
            with open(args.json + ".tmp", "w") as f:
                json.dump(rows, f, indent=1)
            os.replace(args.json + ".tmp", args.json)
            print(f"  {values} wall {walls} {note or ''}", flush=True)
    fill_errors(rows)
    table(rows)


if __name__ == "__main__":
    main()
