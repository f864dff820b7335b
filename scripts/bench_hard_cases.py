#!/usr/bin/env python3
"""The hard cases run as a new user runs them, with nothing but the physical parameters and -accuracy,
side by side with expert options, in one run: the wall time of each command chain, what it found (or
the failure it named) and its error against an independent value: a finer, differently discretised run
(multiple shooting at twice the steps or more, its multipliers by LAPACK), or the dense spectrum.

    scripts/bench_hard_cases.py [--accuracy 1e-6] [--json FILE] [--write docs/hard_cases.md] [--only NAME]
                                [--edges DIR]

P3 and P4 start from their edge trajectories, which the first run tracks into DIR (default
results/hard_case_edges; about 25 and 27 min on one core) and later runs reuse.

--write replaces the section "## Defaults only" of that file (to its end) with the table."""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

K3 = 3 * np.pi / 4
K2 = np.pi / 2
SECTION = "## Defaults only"
REFERENCE_ACCURACY = 1e-9      # the independent run's: Newton to max(1e-11, 1e-10 (N/20)^2) rad


def fila(*args):
    """(exit status, wall s, stderr's last line) of one fila command."""
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "fila_petsc", *map(str, args)], capture_output=True, text=True,
                         env=env)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    return res.returncode, time.perf_counter() - t0, lines[-1] if lines else ""


def chain(*commands):
    """Run commands in turn until one fails: (status, total wall s, the failure's line)."""
    wall = 0.0
    for args in commands:
        status, w, last = fila(*args)
        wall += w
        if status:
            return status, wall, last
    return 0, wall, ""


def load(path):
    with open(path) as fh:
        return json.load(fh)


def multipliers(s, key="floquet_multipliers"):
    return np.array([complex(*z) for z in s.get(key, [])])


def leading(mu):
    """The largest multiplier that is not a unit one (|mu - 1| > 1e-3)."""
    rest = [z for z in mu if abs(z - 1) > 1e-3]
    return complex(max(rest, key=abs)) if rest else complex("nan")


class OrbitCase:
    """An orbit from an IVP's last frame. `model`: the physical parameters; `ivp_model`: the IVP's
    (a planar IVP for a 3D orbit); `expert`: fila orbit's options of the expert run (its IVP the
    fixed-step one of scripts/bench_orbit_engine.py); `reference`: the options of the independent run,
    from the defaults' orbit file."""

    def __init__(self, name, model, expert, reference, ivp_model=None):
        self.name, self.model, self.expert, self.reference = name, model, expert, reference
        self.ivp_model = ivp_model or model

    def run(self, d, A):
        ivp, orbit = os.path.join(d, "ivp.h5"), os.path.join(d, "orbit.h5")
        rows = {}
        status, wall, why = chain(["ivp", *self.ivp_model, "-accuracy", A, "-o", ivp, "-quiet"],
                                  ["orbit", *self.model, "-orbit_init_file", ivp, "-accuracy", A, "-o", orbit,
                                   "-summary", os.path.join(d, "defaults.json"), "-quiet"])
        rows["defaults"] = self.row(status, wall, why, os.path.join(d, "defaults.json"))
        fixed = os.path.join(d, "ivp_fixed.h5")
        status, wall, why = chain(["ivp", *self.ivp_model, "-ivp_t_final", 10, "-ivp_dt", 0.002, "-ivp_output_dt",
                                   0.005, "-o", fixed, "-quiet"],
                                  ["orbit", *self.model, "-orbit_init_file", fixed, *self.expert, "-summary",
                                   os.path.join(d, "expert.json"), "-quiet"])
        rows["expert"] = self.row(status, wall, why, os.path.join(d, "expert.json"))
        return referenced(rows, self.model, self.reference, orbit if os.path.exists(orbit) else fixed, d)

    @staticmethod
    def row(status, wall, why, summary):
        if status:
            return {"status": status, "wall_s": wall, "failure": why}
        s = load(summary)
        mu = leading(multipliers(s))
        row = {"status": 0, "wall_s": wall, "period": s["period"], "leading": [mu.real, mu.imag],
               "steps": s["steps"], "segments": s["segments"]}
        if "period_error_estimate" in s:
            k = int(np.argmin(np.abs(multipliers(s) - mu)))
            row.update(period_estimate=s["period_error_estimate"] / s["period"],
                       multiplier_estimate=s["multiplier_relative_error_estimate"][k],
                       roundoff_limited=len(s["multipliers_roundoff_limited"]))
        return row


def referenced(rows, model, options, start, d):
    """`rows` with each successful row's errors against the independent run: fila orbit from `start` with
    the reference `options`, its Newton target far below the defaults' error (or it would take the
    defaults' orbit as it stands)."""
    status, wall, why = chain(["orbit", *model, "-orbit_init_file", start, *options, "-accuracy",
                               REFERENCE_ACCURACY, "-summary", os.path.join(d, "reference.json"), "-quiet"])
    if status:
        return {**rows, "reference_failure": why}
    ref = load(os.path.join(d, "reference.json"))
    ref_mu = leading(multipliers(ref, "dense_floquet_multipliers" if "dense_floquet_multipliers" in ref
                                 else "floquet_multipliers"))
    for row in rows.values():
        if row["status"] == 0:
            row["period_error"] = abs(row["period"] - ref["period"]) / ref["period"]
            row["multiplier_error"] = abs(complex(*row["leading"]) - ref_mu) / max(1.0, abs(ref_mu))
    rows["reference"] = {"period": ref["period"], "leading": [ref_mu.real, ref_mu.imag], "wall_s": wall}
    return rows


class EdgeOrbitCase:
    """A periodic edge state converged from its edge trajectory. The two end states (`ends`, commands
    with END for the edge directory) and the edge tracking (fila bisect with `bisect`) are those of
    docs/options.md (P3's tracked for 4 tau, not 8: it returns most closely at 3), run once into the
    --edges directory and kept there (tens of minutes each); the defaults' orbit is shot from the edge
    trajectory alone, the expert's from the start time, period guess and segments docs/options.md gives;
    fila bisect's own hand-off (its orbit options the defaults) is a row of its own."""

    def __init__(self, name, key, model, ends, bisect, expert, reference, edges):
        self.name, self.key, self.model, self.expert, self.reference = name, key, model, expert, reference
        self.ends = [[str(a).replace("END", edges) for a in c] for c in ends]
        self.bisect = [str(a).replace("END", edges) for a in bisect]
        self.edges = edges

    def run(self, d, A):
        edge = os.path.join(self.edges, f"{self.key}_edge.h5")
        edge_json = os.path.join(self.edges, f"{self.key}_edge.json")
        if not os.path.exists(edge):
            os.makedirs(self.edges, exist_ok=True)
            print(f"{self.name}: tracking its edge into {edge} (tens of minutes, kept for later runs)", flush=True)
            status, wall, why = chain(*self.ends, ["bisect", *self.model, *self.bisect, "-o", edge, "-summary",
                                                   edge_json, "-quiet"])
            if status:
                return {"defaults": {"status": status, "wall_s": wall, "failure": why}}
        rows = {}
        orbit = os.path.join(d, "orbit.h5")
        for label, extra in (("defaults", ["-accuracy", A, "-o", orbit]), ("expert", self.expert)):
            summary = os.path.join(d, f"{label}.json")
            status, wall, why = chain(["orbit", *self.model, "-orbit_init_file", edge, *extra, "-summary", summary,
                                       "-quiet"])
            rows[label] = OrbitCase.row(status, wall, why, summary)
        tracked = load(edge_json) if os.path.exists(edge_json) else {}
        if "edge_orbit" in tracked:
            s = tracked["edge_orbit"]
            mu = leading(multipliers(s))
            rows["bisect's hand-off"] = {"status": 0, "wall_s": float("nan"), "period": s["period"],
                                         "leading": [mu.real, mu.imag], "steps": s["steps"],
                                         "segments": s["segments"]}
        elif tracked:
            rows["bisect's hand-off"] = {"status": 1, "wall_s": float("nan"),
                                         "failure": tracked.get("edge_orbit_error", "no orbit sought")}
        return referenced(rows, self.model, self.reference, orbit if os.path.exists(orbit) else edge, d)


class HopfBranchCase:
    """The periodic branch of the upright state's second Hopf point, f from 162.142 (N = 20)."""
    name = "second Hopf branch (0, 1, 162.142), 3D"

    def run(self, d, A):
        steady = os.path.join(d, "steady.h5")
        status, wall_steady, why = chain(["continue", "-fil_f", 30, "-cont_end", 250, "-cont_nev", 8, "-o", steady,
                                          "-quiet"])
        if status:
            return {"defaults": {"status": status, "wall_s": wall_steady, "failure": why}}
        common = ["-fil_f", 162.142, "-cont_branch", "periodic", "-cont_init_file", steady, "-cont_special", 1,
                  "-cont_end", 170, "-cont_max_points", 5]
        rows = {}
        for label, extra in (("defaults", []), ("expert", ["-orbit_segments", 4, "-orbit_steps", 200])):
            out = os.path.join(d, f"{label}.h5")
            status, wall, why = chain(["continue", *common, *extra, "-o", out, "-quiet"])
            row = {"status": status, "wall_s": wall}
            if status:
                row["failure"] = why
            else:
                with h5py.File(out, "r") as fh:
                    row["points"] = len(fh["points"])
            rows[label] = row
        return rows


class SpectrumCase:
    """The steady state at f = 300 and its rightmost eigenvalues, against the dense spectrum."""
    name = "large force (0, 1, 300): steady state and spectrum"

    def run(self, d, A):
        rows = {}
        for label, extra in (("defaults", []), ("expert", ["-spectrum_transform", "sinvert", "-eps_target", 960])):
            path = os.path.join(d, f"{label}.json")
            status, wall, why = chain(["spectrum", "-fil_f", 300, *extra, "-summary", path, "-quiet"])
            rows[label] = {"status": status, "wall_s": wall, **({"failure": why} if status else
                                                                 {"leading": load(path)["eigenvalues"][0]})}
        path = os.path.join(d, "dense.json")
        status, wall, why = chain(["spectrum", "-fil_f", 300, "-spectrum_method", "dense", "-summary", path, "-quiet"])
        if status:
            return {**rows, "reference_failure": why}
        ref = complex(*load(path)["eigenvalues"][0])
        for row in rows.values():
            if row["status"] == 0:
                row["multiplier_error"] = abs(complex(*row["leading"]) - ref) / abs(ref)
        rows["reference"] = {"leading": [ref.real, ref.imag], "wall_s": wall}
        return rows


def cases(edges):
    planar3d = ["-fil_planar", "false"]
    return [
        OrbitCase("whirling (0, 1, 40), 3D", ["-fil_f", 40],
                  ["-orbit_steps", 400, "-orbit_order", 5],
                  ["-orbit_steps", 1600, "-orbit_order", 6, "-orbit_segments", 4, "-floquet_method", "dense"]),
        OrbitCase("planar beating (0, 1, 40), planar model", ["-fil_f", 40, "-fil_planar"],
                  ["-orbit_steps", 400, "-orbit_order", 5],
                  ["-orbit_steps", 1600, "-orbit_order", 6, "-orbit_segments", 4, "-floquet_method", "dense"]),
        OrbitCase("asymmetric beating (3π/4, 2, 40), planar model",
                  ["-fil_kappa0", K3, "-fil_beta", 2, "-fil_f", 40, "-fil_planar"],
                  ["-orbit_steps", 400, "-orbit_order", 5],
                  ["-orbit_steps", 1600, "-orbit_order", 6, "-orbit_segments", 4, "-floquet_method", "dense"]),
        OrbitCase("asymmetric beating (3π/4, 1, 40), 3D", ["-fil_kappa0", K3, "-fil_f", 40, *planar3d],
                  ["-orbit_steps", 400, "-orbit_order", 5, "-orbit_segments", 8, "-floquet_method", "both"],
                  ["-orbit_steps", 1600, "-orbit_order", 5, "-orbit_segments", 8, "-floquet_method", "dense"],
                  ivp_model=["-fil_kappa0", K3, "-fil_f", 40, "-fil_planar"]),
        OrbitCase("asymmetric beating (3π/4, 2, 40), 3D", ["-fil_kappa0", K3, "-fil_beta", 2, "-fil_f", 40, *planar3d],
                  ["-orbit_steps", 400, "-orbit_order", 5, "-orbit_segments", 8, "-floquet_method", "both"],
                  ["-orbit_steps", 1600, "-orbit_order", 5, "-orbit_segments", 8, "-floquet_method", "dense"],
                  ivp_model=["-fil_kappa0", K3, "-fil_beta", 2, "-fil_f", 40, "-fil_planar"]),
        EdgeOrbitCase("P4, the edge at (0, 1.2, 120), from its edge trajectory", "p4",
                      ["-fil_beta", 1.2, "-fil_f", 120],
                      [["sweep", "-fil_beta", 1.2, "-fil_f", 100, "-o", "END/p4_s100.h5", "-quiet"],
                       ["ivp", "-fil_beta", 1.2, "-fil_f", 120, "-ivp_init", "file", "-ivp_init_file",
                        "END/p4_s100.h5.points/p00000.h5", "-ivp_perturb", 0, "-ivp_t_final", 20, "-o",
                        "END/p4_whirl.h5", "-quiet"],
                       ["sweep", "-fil_beta", 1.2, "-fil_f", 120, "-o", "END/p4_s120.h5", "-quiet"]],
                      ["-bisect_a", "END/p4_whirl.h5", "-bisect_b", "END/p4_s120.h5.points/p00000.h5",
                       "-bisect_delta", 1e-7, "-bisect_time", 8],
                      ["-orbit_init_time", 3.0, "-orbit_T", 0.12472, "-orbit_segments", 4],
                      ["-orbit_steps", 1600, "-orbit_order", 6, "-orbit_segments", 4, "-floquet_method", "dense"],
                      edges),
        EdgeOrbitCase("P3, the edge at (π/2, 1, 80), from its edge trajectory", "p3",
                      ["-fil_kappa0", K2, "-fil_f", 80],
                      [["sweep", "-fil_kappa0", K2, "-fil_f", 80, "-o", "END/settle80.h5", "-quiet"],
                       ["sweep", "-fil_kappa0", K2, "-fil_f", 100, "-o", "END/settle100.h5", "-quiet"],
                       ["ivp", "-fil_kappa0", K2, "-fil_f", 80, "-ivp_init", "file", "-ivp_init_file",
                        "END/settle100.h5.points/p00000.h5", "-ivp_t_final", 15, "-ivp_output_dt", 0.01, "-o",
                        "END/p1_f80.h5", "-quiet"]],
                      ["-bisect_a", "END/settle80.h5.points/p00000.h5", "-bisect_b", "END/p1_f80.h5",
                       "-bisect_delta", 1e-7, "-bisect_time", 4, "-bisect_segment", 0.5],
                      ["-orbit_init_time", 3.0, "-orbit_T", 0.18938, "-orbit_segments", 4],
                      ["-orbit_steps", 1600, "-orbit_order", 6, "-orbit_segments", 4, "-floquet_method", "dense"],
                      edges),
        HopfBranchCase(),
        SpectrumCase(),
    ]


def cell(row):
    if row is None:
        return "–", "–", "–"
    wall = "–" if np.isnan(row["wall_s"]) else f"{row['wall_s']:.1f}"
    if row["status"]:
        return wall, f"failed (exit {row['status']}): {row['failure']}", "–"
    found = []
    if "period" in row:
        found.append(f"T = {row['period']:.9f} τ")
    if "leading" in row:
        z = complex(*row["leading"])
        found.append(f"μ or λ = {z.real:.6g}" + (f"{z.imag:+.4g}i" if abs(z.imag) > 1e-9 * abs(z) else ""))
    if "points" in row:
        found.append(f"{row['points']} points")
    if "steps" in row:
        segments = f" in {row['segments']} segments" if row.get("segments", 1) > 1 else ""
        found.append(f"{row['steps']} steps{segments}")
    errors = []
    if "period_error" in row:
        errors.append(f"T {row['period_error']:.1e}" + (f" (est. {row['period_estimate']:.1e})"
                                                        if "period_estimate" in row else ""))
    if "multiplier_error" in row:
        errors.append(f"leading {row['multiplier_error']:.1e}" + (f" (est. {row['multiplier_estimate']:.1e})"
                                                                  if "multiplier_estimate" in row else ""))
    return wall, "; ".join(found), "; ".join(errors) or "–"


def table(results, A):
    lines = [SECTION, "",
             f"From `scripts/bench_hard_cases.py --accuracy {A:g}` (N = 20, rpy-wall), one run on 2 cores with "
             "nothing else running: each case with nothing "
             f"but its physical parameters and `-accuracy {A:g}` (IVP and orbit) beside expert options (a fixed-step "
             "IVP, the orbit's steps, order, segments and Floquet method fixed). Errors are relative (a multiplier's "
             "to max(1, |μ|)) against an independent run: multiple shooting on a finer fixed map from the defaults' "
             "orbit, its multipliers by LAPACK on the lifted matrix; for the spectrum, the dense path. "
             "Walls include the IVPs. P3 and P4 start from their edge trajectories (fila bisect between the end "
             "states of docs/options.md, made once and not timed here): the defaults' orbit from the trajectory "
             "alone, the expert's from the start time, period guess and segments docs/options.md gives, and "
             "fila bisect's own hand-off at its end (its wall in the tracking's). The planar orbit at (3π/4, 1 or 2, 40) is one orbit (β stiffens bending out "
             "of its plane only); in 3D β = 2 makes it stable out of the plane, β = 1 leaves it a multiplier 3.2e9 "
             "there. tests/test_hard_cases.py, tests/test_orbit.py and tests/test_continuation.py check these runs "
             "from the defaults against independent values.", "",
             "| case | run | wall [s] | result | error (estimate) |", "|---|---|---|---|---|"]
    for name, rows in results.items():
        for label in ("defaults", "expert", "bisect's hand-off"):
            if label not in rows and label != "expert":
                continue
            wall, found, error = cell(rows.get(label))
            lines.append(f"| {name if label == 'defaults' else ''} | {label} | {wall} | {found} | {error} |")
        if "reference_failure" in rows:
            lines.append(f"| | reference | – | failed: {rows['reference_failure']} | – |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--accuracy", type=float, default=1e-6)
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--write", help="replace the section '## Defaults only' of this markdown file")
    ap.add_argument("--only", help="run the cases whose name contains this")
    ap.add_argument("--edges", default="results/hard_case_edges",
                    help="where the edge trajectories of P3 and P4 are made once and kept (default %(default)s)")
    args = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as work:
        for k, case in enumerate(cases(os.path.abspath(args.edges))):
            if args.only and args.only not in case.name:
                continue
            d = os.path.join(work, str(k))
            os.makedirs(d)
            results[case.name] = case.run(d, args.accuracy)
            print(case.name, json.dumps(results[case.name]), flush=True)
    text = table(results, args.accuracy)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"accuracy": args.accuracy, "results": results}, fh, indent=1)
    if args.write:
        with open(args.write) as fh:
            doc = fh.read()
        head = doc.split(SECTION)[0].rstrip("\n")
        with open(args.write, "w") as fh:
            fh.write(head + "\n\n" + text)


if __name__ == "__main__":
    main()
