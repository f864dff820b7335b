"""`fila orbit`: a periodic orbit by shooting from an IVP or orbit file, and its Floquet multipliers."""
import json
import time

import h5py
import numpy as np

from ..integrate.bdf2 import BDF2Integrator
from ..io.hdf5 import StateFileError, read_state, versions, write_points
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..spectra.floquet import exponents, multipliers, split_trivial, trivial_count
from ..states.orbit import solve_orbit
from ..states.recurrence import estimate_period
from .options import check_accuracy, MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError

FLOQUET_METHODS = ("slepc", "dense", "both", "none")
ORBIT_OPTIONS = [
    Opt("orbit_init_file", str, "", "path", "fila IVP, orbit or periodic branch file",
        "initial guess: the last frame of an IVP (period by recurrence over its last quarter), an orbit, or "
        "the point of a branch nearest the -fil_* value of its parameter"),
    Opt("orbit_T", float, 0.0, "tau", "> 0 (0: from the file)", "period guess"),
    Opt("orbit_steps", int, 200, "-", ">= 10", "BDF2 steps per period of the time-T map"),
    Opt("orbit_max_it", int, 25, "-", ">= 1", "Newton steps"),
    Opt("accuracy", float, 1e-10, "rad", "(0, 1e-3]",
        "target |Phi_T(x) (-) x|_inf; Broyden tol = accuracy/100, FD step = sqrt(accuracy/100)"),
    Opt("floquet_method", str, "slepc", "-", " | ".join(FLOQUET_METHODS),
        "Floquet multipliers by SLEPc on the shell monodromy, the dense path, both, or none", FLOQUET_METHODS),
    Opt("floquet_fd_step", float, 1e-4, "rad", "(0, 0.01]", "central-difference step of monodromy products"),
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
    if v["orbit_T"] < 0:
        raise OptionError(f"-orbit_T {v['orbit_T']} is out of range: allowed > 0 (0: from the file)")
    if v["orbit_steps"] < 10:
        raise OptionError(f"-orbit_steps {v['orbit_steps']} is out of range: allowed >= 10")
    check_accuracy(v)
    if not 0 < v["floquet_fd_step"] <= 1e-2:
        raise OptionError(f"-floquet_fd_step {v['floquet_fd_step']} is out of range: allowed (0, 0.01]")
    try:
        initial_guess(v["orbit_init_file"], plist[0].N, v["orbit_T"], plist[0])
    except StateFileError as err:
        raise OptionError(f"-orbit_init_file {err}") from None


def initial_guess(path, N, T_option, params=None):
    """(q0, T0) from an orbit file (its state and period), a periodic branch file (its point nearest
    `params` in the branch's parameter, else its last) or an IVP file (last frame, recurrence)."""
    try:
        with h5py.File(path, "r") as fh:
            is_branch = "meta" in fh.attrs and "points" in fh
    except OSError as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err})") from None
    if is_branch:
        return nearest_branch_orbit(path, params)
    try:
        with h5py.File(path, "r") as fh:
            if fh.attrs.get("command") == "orbit":
                g = fh["points/000000"]
                return read_state(path, N), T_option or float(g.attrs["period"])
            t, tip = fh["trajectory/t"][()], fh["trajectory/tip"][()]
    except (OSError, KeyError) as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err})") from None
    q0 = read_state(path, N)
    if T_option:
        return q0, T_option
    last = t >= t[-1] - 0.25 * (t[-1] - t[0])
    T0 = estimate_period(t[last], tip[last])
    if T0 is None:
        raise StateFileError(f"{path}: the last quarter of the trajectory does not recur; "
                             "run the IVP longer or give -orbit_T")
    return q0, T0


def nearest_branch_orbit(path, params):
    from ..io.branch_file import read_branch
    meta, _, pts, _ = read_branch(path)
    if meta["branch"] != "periodic" or not pts:
        raise StateFileError(f"{path}: a start orbit needs a periodic branch with points (this one is "
                             f"{meta['branch']}, {len(pts)} points)")
    k = -1 if params is None else int(np.argmin([abs(p["lam"] - getattr(params, meta["param"])) for p in pts]))
    return pts[k]["q"], float(pts[k]["T"])


def one_period(fil, q, T, tau, steps, inner_tol):
    """States over one period (steps + 1, N, 4) and the mean of the curvature energy (K_B/L)."""
    integ = BDF2Integrator(fil, T * tau / steps, tol=inner_tol)
    integ.start(q)
    states = [integ.q]
    for _ in range(steps):
        states.append(integ.step())
    energy = np.mean([fil.curvature_energy(s) for s in states[:-1]])   # periodic: the rectangle rule
    return np.array(states), float(energy)


def run(plist, v, options_text, world):
    return solve_and_report(plist[0], v, options_text, world)


def solve_and_report(p, v, options_text, world):
    """Every rank solves the orbit (cheap, identical); the dense Floquet columns are split over ranks;
    rank 0 reports and writes."""
    quiet = v["quiet"] or world.Get_rank() != 0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    fil = Filament(p)
    tau = relaxation_time(p)
    q0, T0 = initial_guess(v["orbit_init_file"], p.N, v["orbit_T"], p)
    say(f"fila orbit: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g}; guess T = {T0:.6f} tau, "
        f"{v['orbit_steps']} steps per period")
    t0 = time.perf_counter()
    q, T, info = solve_orbit(fil, q0, T0, tau, steps=v["orbit_steps"], accuracy=v["accuracy"],
                             max_it=v["orbit_max_it"],
                             monitor=lambda it, rn, T: say(f"  Newton {it:2d}: |R|_inf = {rn:.3e} rad, "
                                                           f"T = {T:.9f} tau"))
    orbit_wall = time.perf_counter() - t0
    inner = v["accuracy"] / 100
    states, energy = one_period(fil, q, T, tau, v["orbit_steps"], inner)
    summary = {"command": "orbit", "converged": True, "residual": info["residual"],
               "relative_residual": info["relative_residual"], "period": T, "frequency": 1 / T,
               "mean_bending_energy": energy, "newton_iterations": info["iterations"],
               "time_maps": info["time_maps"], "orbit_wall_s": orbit_wall, "tau": tau,
               "params": p.as_dict(), "versions": versions(),
               "units": {"period": "tau", "frequency": "1/tau", "residual": "rad", "floquet_exponents": "1/tau",
                         "mean_bending_energy": "K_B/L", "orbit_wall_s": "s"}}
    data = {"q": q, "orbit_q": states}
    methods = {"slepc": ["slepc"], "dense": ["dense"], "both": ["slepc", "dense"], "none": []}
    for i, method in enumerate(methods[v["floquet_method"]]):
        mu, V, finfo = multipliers(fil, q, T, tau, steps=v["orbit_steps"], inner_tol=inner,
                                   h=v["floquet_fd_step"], nev=v["eps_nev"], method=method,
                                   column_comm=world if world.Get_size() > 1 else None)
        mu, V = mu[:v["eps_nev"]], V[:, :v["eps_nev"]]
        key = "floquet_multipliers" if i == 0 else "dense_floquet_multipliers"
        summary[key] = [[float(z.real), float(z.imag)] for z in mu]
        summary[f"floquet_{method}_wall_s"] = finfo["wall_s"]
        data[key] = np.array(summary[key])
        if key == "floquet_multipliers":
            summary["floquet_exponents"] = [[float(z.real), float(z.imag)] for z in exponents(mu, T)]
            trivial, nontrivial = split_trivial(mu, trivial_count(fil, q))
            summary["unit_multipliers"] = len(trivial)
            summary["unit_multiplier_errors"] = [float(abs(z - 1)) for z in trivial]
            summary["trivial_multiplier_error"] = float(min(abs(z - 1) for z in mu))
            summary["stable"] = bool(all(abs(z) < 1 for z in nontrivial))
            data["floquet_vectors"] = V.T
        say(f"  Floquet ({method}, {finfo['wall_s']:.1f} s): " + ", ".join(f"{z.real:+.6f}{z.imag:+.6f}i"
                                                                           for z in mu))
    if world.Get_rank() != 0:
        return 0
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
    return 0
