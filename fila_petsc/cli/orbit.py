"""`fila orbit`: a periodic orbit by shooting from an IVP or orbit file, and its Floquet multipliers."""
import json
import time

import numpy as np

from ..io.hdf5 import StateFileError, versions, write_points
from ..problems.periodic import PeriodicProblem
from ..solvers.accuracy import Accuracy
from ..spectra.floquet import exponents, multipliers, split_trivial
from ..states.guess import initial_guess
from ..states.orbit import refine_in_steps, segments_needed, solve_orbit
from .options import ACCURACY_OPTION, DERIVATIVES_OPTION, MODEL_OPTIONS, ORDER_OPTION, OUTPUT_OPTIONS, Opt, OptionError

FLOQUET_METHODS = ("slepc", "dense", "both", "none")
ORBIT_OPTIONS = [
    Opt("orbit_init_file", str, "", "path", "fila IVP, orbit or periodic branch file",
        "initial guess: the last frame of an IVP (period by recurrence over its last quarter), an orbit, or "
        "the point of a branch nearest the -fil_* value of its parameter"),
    Opt("orbit_T", float, 0.0, "tau", "> 0 (0: from the file)", "period guess"),
    Opt("orbit_steps", int, 200, "-", ">= 10", "BDF2 steps per period of the time-T map"),
    Opt("orbit_segments", int, 1, "-", ">= 0",
        "shooting segments (dividing -orbit_steps): 1 single shooting; M > 1 multiple shooting, whose "
        "perturbations grow over T/M only (orbits too unstable for one); 0: the fewest over which the "
        "guess's estimated growth per segment stays below 100"),
    Opt("orbit_max_it", int, 25, "-", ">= 1", "Newton steps"),
    Opt("orbit_period_rtol", float, 0.0, "-", "[0, 0.01]",
        "0: the orbit at -orbit_steps; else the steps are doubled until the Richardson estimate of the "
        "period's error (of the map's order, -orbit_order) is at most this times T, and the estimate is "
        "reported"),
    Opt("orbit_max_steps", int, 6400, "-", ">= 10", "the most steps per period -orbit_period_rtol may use"),
    ACCURACY_OPTION,
    ORDER_OPTION,
    DERIVATIVES_OPTION,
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
    if v["orbit_segments"] and v["orbit_steps"] % v["orbit_segments"]:
        raise OptionError(f"-orbit_segments {v['orbit_segments']} must divide -orbit_steps {v['orbit_steps']}")
    if v["orbit_T"] < 0:
        raise OptionError(f"-orbit_T {v['orbit_T']} is out of range: allowed > 0 (0: from the file)")
    try:
        initial_guess(v["orbit_init_file"], plist[0].N, v["orbit_T"], plist[0])
    except StateFileError as err:
        raise OptionError(f"-orbit_init_file {err}") from None


def run(plist, v, options_text, world):
    solve_and_report(plist[0], v, options_text, world)
    return 0


def solve_and_report(p, v, options_text, world):
    """Every rank runs the same orbit solve, the segments' integrations (multiple shooting) and the dense
    Floquet columns split over the ranks; rank 0 reports and writes. Returns the summary."""
    quiet = v["quiet"] or world.Get_rank() != 0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    q0, T0 = initial_guess(v["orbit_init_file"], p.N, v["orbit_T"], p)
    segments = v["orbit_segments"]
    if segments == 0:
        segments, growth, T0 = segments_needed(PeriodicProblem(p, steps=v["orbit_steps"]), q0, T0)
        say(f"fila orbit: the guess grows perturbations by about {growth:.3g} per period: {segments} segment(s)")
    # every rank runs the same solve; the segments' integrations are spread over the ranks
    problem = PeriodicProblem(p, steps=v["orbit_steps"], accuracy=Accuracy(v["accuracy"]),
                              segments=segments, comm=world if world.Get_size() > 1 else None,
                              derivatives=v["orbit_derivatives"], order=v["orbit_order"])
    fil, tau = problem.filament(), problem.tau
    say(f"fila orbit: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g}; guess T = {T0:.6f} tau, "
        f"{v['orbit_steps']} steps per period" + (f" in {problem.segments} segments" if problem.segments > 1 else ""))
    t0 = time.perf_counter()
    point, info = solve_orbit(problem, q0, T0, max_it=v["orbit_max_it"],
                              monitor=lambda it, rn, T: say(f"  Newton {it:2d}: |R|_inf = {rn:.3e} rad, "
                                                            f"T = {T:.9f} tau"))
    estimate = None
    if v["orbit_period_rtol"] > 0:
        def problem_at(n):
            return PeriodicProblem(p, steps=n, accuracy=problem.accuracy, segments=problem.segments, comm=problem.comm,
                                   derivatives=problem.derivatives, order=problem.order)
        point, info, problem, estimate = refine_in_steps(
            problem_at, point, v["orbit_steps"], v["orbit_period_rtol"], v["orbit_max_steps"], max_it=v["orbit_max_it"],
            monitor=lambda n, T, e: say(f"  {n} steps: T = {T:.9f} tau, error estimate {e:.2e} tau"))
    orbit_wall = time.perf_counter() - t0
    q, T = point["q"], point["T"]
    states, energy = problem.one_period(fil, point)
    summary = {"command": "orbit", "converged": True, "residual": info["residual"],
               "relative_residual": info["relative_residual"], "period": T, "frequency": 1 / T,
               "mean_bending_energy": energy, "newton_iterations": info["iterations"],
               "time_maps": info["time_maps"], "orbit_wall_s": orbit_wall, "tau": tau,
               "steps": problem.steps, "segments": problem.segments, "map_order": problem.order,
               "derivatives": problem.derivatives,
               "params": p.as_dict(), "versions": versions(),
               "units": {"period": "tau", "frequency": "1/tau", "residual": "rad", "floquet_exponents": "1/tau",
                         "mean_bending_energy": "K_B/L", "orbit_wall_s": "s"}}
    if estimate is not None:
        summary.update(period_error_estimate=estimate["period_error"],
                       period_extrapolated=estimate["period_extrapolated"], periods_by_steps=estimate["periods"])
        summary["units"].update(period_error_estimate="tau", period_extrapolated="tau")
    data = {"q": q, "orbit_q": states}
    if problem.segments > 1:
        data["stations"] = point["stations"]
    methods = {"slepc": ["slepc"], "dense": ["dense"], "both": ["slepc", "dense"], "none": []}
    for i, method in enumerate(methods[v["floquet_method"]]):
        mu, V, finfo = multipliers(problem, point, h=v["floquet_fd_step"], nev=v["eps_nev"], method=method,
                                   column_comm=world if world.Get_size() > 1 else None)
        mu, V = mu[:v["eps_nev"]], V[:, :v["eps_nev"]]
        key = "floquet_multipliers" if i == 0 else "dense_floquet_multipliers"
        summary[key] = [[float(z.real), float(z.imag)] for z in mu]
        summary[f"floquet_{method}_wall_s"] = finfo["wall_s"]
        data[key] = np.array(summary[key])
        if key == "floquet_multipliers":
            summary["floquet_exponents"] = [[float(z.real), float(z.imag)] for z in exponents(mu, T)]
            trivial, nontrivial = split_trivial(mu, problem.trivial_count(fil, q))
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
        (f"; {summary['unit_multipliers']} unit multiplier(s), {'stable' if summary['stable'] else 'unstable'}"
         if "stable" in summary else ""))
    return summary
