"""`fila orbit`: a periodic orbit by shooting from an IVP or orbit file, and its Floquet multipliers."""
import json
import time

import numpy as np

from ..integrate.bdf import ORDERS
from ..io.hdf5 import StateFileError, versions, write_points
from ..model.geometry import off_plane, onto_plane
from ..problems.periodic import HALVES, PeriodicProblem, fewest_segments
from ..solvers import accuracy as accuracy_module
from ..solvers.accuracy import Accuracy
from ..spectra.floquet import exponents, multipliers, split_multipliers, split_trivial, trivial_indices
from ..states.guess import initial_guess
from ..states.orbit import segments_needed, solve_orbit
from ..states.resolution import resolve_orbit
from .options import (DERIVATIVES_OPTION, MODEL_OPTIONS, OUTPUT_OPTIONS, PLANAR_SPLIT_OPTION, SYMMETRY_OPTION, Opt,
                      OptionError, planar_guess, symmetry_checks)

START_STEPS = 50      # the first level of -orbit_steps 0
# the map's order when the steps are chosen: BDF5 reached the whirling period to 1e-9 at 200 steps, where
# order 4 needed 800 and Richardson-extrapolated BDF2 1400 (docs/numerics.md)
CHOSEN_ORDER = 5
# Newton stops at |R|_inf <= A/100 rad (a residual r moves the period by ~r relative: far below the step
# error the estimates measure), but not below 1e-10 (N/20)^2: the steps inside are solved to a hundredth
# of it, and their residual's round-off grows with N (~1e-12 at N = 20, 2-3e-12 at N = 40)
NEWTON_SHARE, NEWTON_FLOOR = 0.01, 1e-10


def newton_target(v, p):
    return max(NEWTON_SHARE * v["accuracy"], NEWTON_FLOOR * max(1.0, (p.N / 20) ** 2))

FLOQUET_METHODS = ("slepc", "dense", "both", "none")
ORBIT_OPTIONS = [
    Opt("orbit_init_file", str, "", "path", "fila IVP, orbit or periodic branch file",
        "initial guess: the last frame of an IVP (period by recurrence over its last quarter), an orbit, or "
        "the point of a branch nearest the -fil_* value of its parameter"),
    Opt("orbit_init_time", float, -1.0, "tau", ">= 0 within the trajectory, or -1 (the last frame)",
        "start from the trajectory's frame nearest this time, the period guess its first return after it"),
    Opt("orbit_T", float, 0.0, "tau", "> 0 (0: from the file)", "period guess"),
    Opt("orbit_steps", int, 0, "-", ">= 10, or 0",
        "steps per period of the time-T map; 0: chosen from -accuracy, doubled from "
        f"{START_STEPS} until the estimated errors meet it; n > 0: fixed, and the time-step error then not "
        "controlled"),
    Opt("orbit_segments", int, 1, "-", ">= 0",
        "shooting segments (dividing -orbit_steps): 1 single shooting; M > 1 multiple shooting, whose "
        "perturbations grow over T/M only (orbits too unstable for one); 0: the fewest over which the "
        "guess's estimated growth per segment stays below 100"),
    Opt("orbit_max_it", int, 25, "-", ">= 1", "Newton steps"),
    Opt("orbit_max_steps", int, 6400, "-", ">= 10", "the most steps per period that -orbit_steps 0 may choose"),
    Opt("accuracy", float, 1e-6, "-", accuracy_module.RANGE_TEXT,
        "with -orbit_steps 0: the relative error of the period, the mean bending energy and every multiplier "
        "(relative to max(1, |mu|)) that the steps are chosen for, each estimated and reported; Newton stops "
        f"at |R|_inf <= max(A/100, {NEWTON_FLOOR:g} (N/20)^2) rad either way"),
    Opt("orbit_order", int, 0, "-", " | ".join(map(str, (0,) + ORDERS)),
        f"order of the time-T map's fixed-step BDF formula; 0: {CHOSEN_ORDER} when the steps are chosen, "
        "else 2", (0,) + ORDERS),
    DERIVATIVES_OPTION,
    PLANAR_SPLIT_OPTION,
    SYMMETRY_OPTION,
    Opt("floquet_method", str, "slepc", "-", " | ".join(FLOQUET_METHODS),
        "Floquet multipliers by SLEPc on the shell monodromy, the dense path, both, or none", FLOQUET_METHODS),
    Opt("floquet_fd_step", float, 1e-4, "rad", "(0, 0.01]", "central-difference step of monodromy products (-orbit_derivatives differences)"),
    Opt("eps_nev", int, 6, "-", ">= 1", "number of multipliers (SLEPc's own option)"),
]
OPTIONS = MODEL_OPTIONS + ORBIT_OPTIONS + OUTPUT_OPTIONS
HELP_GROUPS = [("model", MODEL_OPTIONS), ("orbit (SNES under -orbit_, SLEPc under -eps_)", ORBIT_OPTIONS),
               ("output", OUTPUT_OPTIONS)]
SOLVER_PREFIXES = ("orbit_snes_", "orbit_ksp_", "orbit_pc_", "eps_", "st_", "bv_", "ds_", "rg_")
SWEEPABLE = ()
INIT_FILE = "orbit_init_file"


def validate(v, plist):
    if not v["orbit_init_file"]:
        raise OptionError("-orbit_init_file PATH is required (an IVP trajectory, an orbit or a branch file)")
    if v["orbit_steps"] and v["orbit_segments"] and v["orbit_steps"] % v["orbit_segments"]:
        raise OptionError(f"-orbit_segments {v['orbit_segments']} must divide -orbit_steps {v['orbit_steps']}")
    if v["orbit_T"] < 0:
        raise OptionError(f"-orbit_T {v['orbit_T']} is out of range: allowed > 0 (0: from the file)")
    if v["orbit_init_time"] < 0 and v["orbit_init_time"] != -1:
        raise OptionError(f"-orbit_init_time {v['orbit_init_time']:g} is out of range: allowed >= 0 within the "
                          "trajectory, or -1 (the last frame)")
    symmetry_checks(v, plist[0])
    try:
        q0, _ = initial_guess(v["orbit_init_file"], plist[0].N, v["orbit_T"], plist[0], start_time(v))
    except StateFileError as err:
        raise OptionError(f"-orbit_init_{'time' if start_time(v) is not None else 'file'} {err}") from None
    if v["orbit_symmetry"] == "mirror" and planar_guess(plist[0], q0):
        raise OptionError(f"-orbit_symmetry mirror: the guess of {v['orbit_init_file']} lies in the (x, z) plane, the "
                          "mirror plane itself (a planar orbit is its own reflection at every time, not half a "
                          "period later)")


def start_time(v):
    """The start frame's time asked for (tau), or None for the file's own start."""
    return None if v["orbit_init_time"] == -1 else v["orbit_init_time"]


def run(plist, v, options_text, world):
    solve_and_report(plist[0], v, options_text, world)
    return 0


def map_order(v):
    """-orbit_order, its 0 resolved: CHOSEN_ORDER when the steps are chosen from -accuracy, else 2."""
    return v["orbit_order"] or (CHOSEN_ORDER if v["orbit_steps"] == 0 else 2)


def solve_and_report(p, v, options_text, world):
    """Every rank runs the same orbit solve, the segments' integrations (multiple shooting) and the dense
    Floquet columns split over the ranks; rank 0 reports and writes. Returns the summary."""
    quiet = v["quiet"] or world.Get_rank() != 0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    q0, T0 = initial_guess(v["orbit_init_file"], p.N, v["orbit_T"], p, start_time(v))
    chosen, order = v["orbit_steps"] == 0, map_order(v)
    steps, segments = v["orbit_steps"] or START_STEPS, v["orbit_segments"]
    symmetry = v["orbit_symmetry"]
    halves = HALVES[symmetry]
    # a planar orbit of the 3D model: solved in the planar model, off-plane multipliers from their block
    split = v["orbit_planar"] == "auto" and planar_guess(p, q0)
    solved = p.with_(planar=True) if split else p
    if split:
        say(f"fila orbit: the guess lies in the (x, z) plane (to {off_plane(q0):.1e} rad): solved in the planar "
            "model, off-plane multipliers from the 3D linearisation's off-plane block (-orbit_planar false: 3D)")
        q0 = onto_plane(q0)
    if segments == 0:
        segments, growth, T0 = segments_needed(PeriodicProblem(solved, steps=v["orbit_steps"] or 200,
                                                               symmetry=symmetry), q0, T0)
        if chosen:
            segments = fewest_segments(growth ** (1 / halves))
        say(f"fila orbit: the guess grows perturbations by about {growth:.3g} per period: {segments} segment(s)")
    if chosen:          # the first level: at least 5 steps per segment, a multiple of the segments (x 2: mirror)
        unit = halves * segments
        steps = unit * -(-max(steps, 5 * unit) // unit)
    comm = world if world.Get_size() > 1 else None
    accuracy = Accuracy(newton_target(v, p))

    def problem_at(n, params=solved):
        return PeriodicProblem(params, steps=n, accuracy=accuracy, segments=segments, comm=comm,
                               derivatives=v["orbit_derivatives"], order=order, symmetry=symmetry)

    def newton_monitor(it, rn, T):
        say(f"  Newton {it:2d}: |R|_inf = {rn:.3e} rad, T = {T:.9f} tau")

    methods = {"slepc": ["slepc"], "dense": ["dense"], "both": ["slepc", "dense"], "none": []}[v["floquet_method"]]

    def spectrum(problem, point, method):
        solve = dict(h=v["floquet_fd_step"], nev=v["eps_nev"], method=method, column_comm=comm)
        if split:
            return split_multipliers(problem, problem_at(problem.steps, p), point, **solve)
        mu, V, finfo = multipliers(problem, point, **solve)
        mu, V = mu[:v["eps_nev"]], V[:, :v["eps_nev"]]
        if halves == 2:     # those of S Phi_{T/2}; the orbit's are their squares (same vectors, same order)
            finfo["half_period_multipliers"] = mu
            mu = mu ** 2
        return mu, V, finfo

    say(f"fila orbit: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g}; guess T = {T0:.6f} tau, "
        + (f"steps chosen for a relative accuracy {v['accuracy']:g} (order {order}, from {steps} per period)"
           if chosen else f"{steps} steps per period (order {order})")
        + (f" in {segments} segments" if segments > 1 else ""))
    t0 = time.perf_counter()
    resolution = None
    if chosen:
        def level_monitor(level, result):
            say(f"  level {level.steps} steps: T = {level.point['T']:.10f} tau, mean bending energy "
                f"{level.energy:.10g} K_B/L" + (f"; error estimates {result.period_error:.2e} tau, "
                                                f"{result.energy_error:.2e} K_B/L" if result else ""))
        first = (lambda problem, point: spectrum(problem, point, methods[0])) if methods else None
        resolution = resolve_orbit(problem_at, q0, T0, steps, v["accuracy"], v["orbit_max_steps"], spectrum=first,
                                   level_monitor=level_monitor, max_it=v["orbit_max_it"], monitor=newton_monitor)
        level = resolution.level
        problem, point, info, states, energy = level.problem, level.point, level.info, level.states, level.energy
    else:
        problem = problem_at(steps)
        point, info = solve_orbit(problem, q0, T0, max_it=v["orbit_max_it"], monitor=newton_monitor)
        states, energy = problem.one_period(problem.filament(), point)
    orbit_wall = time.perf_counter() - t0
    if info.get("period_divided_by", 1) > 1:
        say(f"fila orbit: the orbit first converged was traversed {info['period_divided_by']} times over the "
            f"period guessed: solved again over its own period")
    # the model's own problem at the finest level: the 3D one for a planar split (its symmetries, unit multipliers)
    model = problem_at(problem.steps, p) if split else problem
    fil, tau = model.filament(), problem.tau
    q, T = point["q"], point["T"]
    summary = {"command": "orbit", "converged": True, "residual": info["residual"],
               "relative_residual": info["relative_residual"], "period": T, "frequency": 1 / T,
               "mean_bending_energy": energy, "newton_iterations": info["iterations"],
               "time_maps": info["time_maps"], "orbit_wall_s": orbit_wall, "tau": tau,
               "steps": problem.steps, "segments": problem.segments, "map_order": problem.order,
               "derivatives": problem.derivatives, "resolution": "accuracy" if chosen else "fixed",
               "symmetry": symmetry, "period_divided_by": info.get("period_divided_by", 1),
               "solved_in": "planar model (off-plane block of the 3D linearisation)" if split else
               ("planar model" if p.planar else "3D model"),
               "params": p.as_dict(), "versions": versions(),
               "units": {"period": "tau", "frequency": "1/tau", "residual": "rad", "floquet_exponents": "1/tau",
                         "mean_bending_energy": "K_B/L", "orbit_wall_s": "s"}}
    if resolution is not None:
        summary.update(accuracy_target=v["accuracy"], period_error_estimate=resolution.period_error,
                       mean_bending_energy_error_estimate=resolution.energy_error,
                       estimates_asymptotic=resolution.asymptotic, period_extrapolated=resolution.period_extrapolated(),
                       levels=[{"steps": lv.steps, "period": lv.point["T"], "mean_bending_energy": lv.energy,
                                "newton_iterations": lv.info["iterations"]} for lv in resolution.levels])
        summary["units"].update(period_error_estimate="tau", period_extrapolated="tau",
                                mean_bending_energy_error_estimate="K_B/L", multiplier_error_estimate="-")
    data = {"q": q, "orbit_q": states}
    if problem.segments > 1:
        data["stations"] = point["stations"]
    for i, method in enumerate(methods):
        if i == 0 and resolution is not None:
            mu, V, finfo = resolution.level.spectrum
            summary["multiplier_error_estimate"] = [float(e) for e in resolution.multiplier_errors]
            summary["multipliers_resolved"] = resolution.multipliers_resolved
        else:
            mu, V, finfo = spectrum(problem, point, method)
        key = "floquet_multipliers" if i == 0 else "dense_floquet_multipliers"
        summary[key] = [[float(z.real), float(z.imag)] for z in mu]
        summary[f"floquet_{method}_wall_s"] = finfo["wall_s"]
        data[key] = np.array(summary[key])
        if key == "floquet_multipliers":
            summary["floquet_exponents"] = [[float(z.real), float(z.imag)] for z in exponents(mu, T)]
            if halves == 2:
                summary["half_period_multipliers"] = [[float(z.real), float(z.imag)]
                                                      for z in finfo["half_period_multipliers"]]
            if split:
                for block in ("in_plane", "off_plane"):
                    summary[f"{block}_multipliers"] = [[float(z.real), float(z.imag)] for z in finfo[block]]
            trivial, nontrivial = split_trivial(mu, model.trivial_count(fil, q),
                                                trivial_indices(mu, V, model.symmetry_directions(fil, q)))
            summary["unit_multipliers"] = len(trivial)
            summary["unit_multiplier_errors"] = [float(abs(z - 1)) for z in trivial]
            summary["trivial_multiplier_error"] = float(min(abs(z - 1) for z in mu))
            summary["stable"] = bool(all(abs(z) < 1 for z in nontrivial))
            data["floquet_vectors"] = V.T
        say(f"  Floquet ({method}, {finfo['wall_s']:.1f} s): " + ", ".join(f"{z.real:+.6f}{z.imag:+.6f}i"
                                                                           for z in mu))
    if world.Get_rank() != 0:
        return summary
    if v["o"]:
        attrs = {k: summary[k] for k in ("converged", "residual", "period", "mean_bending_energy")}
        attrs["summary"] = json.dumps(summary)
        write_points(v["o"], "orbit", tau, options_text, [{"params": p, "attrs": attrs, "data": data}], summary)
    if v["summary"]:
        with open(v["summary"], "w") as fh:
            json.dump(summary, fh, indent=1)
    say(f"fila orbit: converged, T = {T:.9f} tau, |R| = {info['residual']:.2e} rad (relative "
        f"{info['relative_residual']:.1e}), {orbit_wall:.1f} s" +
        (f"; period error estimate {summary['period_error_estimate']:.1e} tau" if resolution is not None else "") +
        (f"; {summary['unit_multipliers']} unit multiplier(s), {'stable' if summary['stable'] else 'unstable'}"
         if "stable" in summary else "") +
        (f", multipliers estimated within {v['accuracy']:g}" if "multipliers_resolved" in summary else ""))
    return summary
