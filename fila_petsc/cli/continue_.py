"""`fila continue`: pseudo-arclength continuation of steady or periodic branches, over MPI ranks.

Branches: one per point of the swept model options (e.g. -fil_kappa0 0,0.785,1.571,2.356). Ranks take
branches dynamically (first come, by an exclusive claim file next to the output), so that cheap and
expensive branches balance; each rank owns its branch, its state and its PETSc objects on
PETSC_COMM_SELF, and a failure ends that branch only. One HDF5 file per branch (-o PATH, or PATH_kNNN.h5
for several), written point by point; a rerun resumes from PATH.partial; SIGTERM stops cleanly.
"""
import sys
import time

import numpy as np

from ..continuation.branch import STOPPED_REASON, run_branch
from ..continuation.problems import PARAMS, PeriodicBranch, SteadyBranch
from ..io.branch_file import BranchWriter, read_branch, stored_fingerprint
from ..io.hdf5 import StateFileError
from ..io.identity import IdentityMismatch, check, fingerprint, solver_options
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..states.orbit import solve_orbit
from ..states.steady import solve_steady, steady_from_rest
from .checks import state_file
from .farm import BUSY, Farm
from .options import check_accuracy, MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError
from .signals import STOPPED, stop_request

BRANCHES = ("steady", "periodic")
CONT_OPTIONS = [
    Opt("cont_param", str, "f", "-", " | ".join(PARAMS), "continuation parameter", PARAMS),
    Opt("cont_end", float, float("nan"), "parameter's", "finite, != start", "where the branch ends (required)"),
    Opt("cont_bound", float, float("nan"), "parameter's", "finite (unset: the start)",
        "the range's other end: a branch may run away from -cont_end first (subcritical) and turn later"),
    Opt("cont_branch", str, "steady", "-", " | ".join(BRANCHES), "steady states or periodic orbits", BRANCHES),
    Opt("cont_init_file", str, "", "path", "fila state/orbit/IVP/branch file",
        "start state (steady: default the branch from the rest arc; periodic: required)"),
    Opt("cont_special", int, -1, "-", ">= 0",
        "with a branch file: start at its special point K (Hopf: the orbit; branch point: the other branch)"),
    Opt("cont_hopf_mode", str, "standing", "-", "standing | rotating",
        "orbit guess Re(v), or Re(v) + Im(R_z(90) v): the rotating wave (whirling) of the isotropic case",
        ("standing", "rotating")),
    Opt("cont_switch_side", int, 1, "-", "1 | -1", "at a branch point (-cont_special): which way along the null vector"),
    Opt("cont_ds", float, 0.05, "arclength", "> 0", "first step (in (state [rad], parameter / scale))"),
    Opt("cont_ds_min", float, 1e-4, "arclength", "> 0", "smallest step before the branch is ended"),
    Opt("cont_ds_max", float, 0.5, "arclength", ">= ds", "largest step"),
    Opt("cont_param_scale", float, 0.0, "parameter's", "> 0 (0: 10 for f, 1 else)", "parameter scale in the arclength"),
    Opt("cont_max_points", int, 200, "-", ">= 2", "points on a branch"),
    Opt("cont_nev", int, 6, "-", ">= 2", "eigenvalues or multipliers per point (doubled while all are unstable)"),
    Opt("cont_detect", bool, True, "-", "true | false", "detect, classify and locate bifurcations"),
    Opt("cont_locate_tol", float, 1e-3, "parameter's", "> 0", "bracket width of a located bifurcation"),
    Opt("orbit_steps", int, 200, "-", ">= 10", "BDF2 steps per period (periodic branches)"),
    Opt("cont_corrector_fd", str, "forward", "-", "forward | central",
        "periodic corrector's Jacobian products: forward (one time-T map) or central differences (two, "
        "for unstable orbits with large multipliers)", ("forward", "central")),
    Opt("accuracy", float, 1e-10, "rad/tau or rad", "(0, 1e-3]", "corrector target |G|_inf"),
]
OPTIONS = MODEL_OPTIONS + CONT_OPTIONS + OUTPUT_OPTIONS
HELP_GROUPS = [("model (swept options give one branch each)", MODEL_OPTIONS),
               ("continuation (corrector SNES under -cont_snes_, -cont_ksp_)", CONT_OPTIONS),
               ("output", OUTPUT_OPTIONS)]
SOLVER_PREFIXES = ("cont_snes_", "cont_ksp_", "cont_pc_", "steady_snes_", "steady_ksp_", "steady_pc_", "orbit_snes_",
                   "orbit_ksp_", "orbit_pc_", "eps_", "st_", "bv_", "ds_", "rg_")
SWEEPABLE = ("fil_f", "fil_kappa0", "fil_beta")
INIT_FILE = "cont_init_file"
# changing these continues the same branch exactly (a resumed branch may go on for more points)
RESUMABLE_CHANGES = ("cont_max_points",)


def validate(v, plist):
    if not np.isfinite(v["cont_end"]):
        raise OptionError("-cont_end is required: the parameter value where the branch ends")
    for name in ("cont_ds", "cont_ds_min", "cont_locate_tol"):
        if not v[name] > 0:
            raise OptionError(f"-{name} {v[name]} is out of range: allowed > 0")
    if v["cont_ds_max"] < v["cont_ds"] or v["cont_ds_min"] > v["cont_ds"]:
        raise OptionError("-cont_ds_min <= -cont_ds <= -cont_ds_max is required")
    if v["cont_max_points"] < 2 or v["cont_nev"] < 2:
        raise OptionError("-cont_max_points and -cont_nev must be >= 2")
    check_accuracy(v)
    if v["cont_switch_side"] not in (1, -1):
        raise OptionError(f"-cont_switch_side {v['cont_switch_side']} is out of range: allowed 1 | -1")
    if v["cont_branch"] == "periodic" and not v["cont_init_file"]:
        raise OptionError("-cont_branch periodic needs -cont_init_file (an IVP, orbit or branch file)")
    if len({getattr(p, v["cont_param"]) for p in plist}) > 1:
        raise OptionError(f"-fil_{v['cont_param']} is the continuation parameter: give one start value")
    if not v["o"]:
        raise OptionError("-o PATH is required: branches are written as they are computed")
    if v["cont_init_file"]:
        for p in plist:
            check_start_file(v, p)


def check_start_file(v, p):
    """The start file is of the kind the branch needs, before any work."""
    path = v["cont_init_file"]
    if v["cont_special"] >= 0:
        try:
            meta, _, _, special = read_branch(path)
        except (OSError, KeyError, ValueError) as err:
            raise OptionError(f"-cont_init_file {path}: not a readable fila branch file ({err}), as "
                              "-cont_special needs") from None
        if v["cont_special"] >= len(special):
            raise OptionError(f"-cont_special {v['cont_special']} is out of range: {path} has {len(special)} special "
                              f"point(s) (allowed 0..{len(special) - 1})")
        return
    if v["cont_branch"] == "steady":
        state_file("cont_init_file", path, p.N)
        return
    from .orbit import initial_guess
    try:
        initial_guess(path, p.N, 0.0, p)
    except StateFileError as err:
        raise OptionError(f"-cont_init_file {err}") from None


def output_paths(v, n):
    if n == 1:
        return [v["o"]]
    stem = v["o"][:-3] if v["o"].endswith(".h5") else v["o"]
    return [f"{stem}_k{k:03d}.h5" for k in range(n)]


def settings(v, p):
    param = v["cont_param"]
    scale = v["cont_param_scale"] or (10.0 if param == "f" else 1.0)
    return {"start": getattr(p, param), "end": v["cont_end"], "bound": v["cont_bound"], "ds": v["cont_ds"],
            "ds_min": v["cont_ds_min"], "ds_max": v["cont_ds_max"], "lam_scale": scale,
            "max_points": v["cont_max_points"], "nev": v["cont_nev"], "detect": v["cont_detect"],
            "locate_tol": v["cont_locate_tol"], "accuracy": v["accuracy"]}


def first_point(problem, p, v, say):
    """The branch's first point at the start parameter value."""
    fil, tau = Filament(p), problem.tau
    lam = getattr(p, problem.param)
    path = v["cont_init_file"]
    if v["cont_special"] >= 0:
        meta, _, _, special = read_branch(path)
        if v["cont_special"] >= len(special):
            raise OptionError(f"-cont_special {v['cont_special']}: {path} has {len(special)} special points")
        sp = special[v["cont_special"]]
        if sp["type"] == "branch point" and meta["branch"] == problem.kind:
            return branch_switch(problem, sp, v, say)
        if problem.kind == "periodic":
            if sp["type"] != "hopf" or meta["branch"] != "steady":
                raise OptionError(f"-cont_special {v['cont_special']} is a {sp['type']} of a {meta['branch']} "
                                  "branch: a periodic branch starts at a Hopf point of a steady branch or at a "
                                  "branch point of a periodic one")
            return hopf_orbit(problem, p, sp, v, say)
        return {"q": sp["q"], "T": None, "lam": float(sp["lam"])}
    if problem.kind == "steady":
        if path:
            q, _ = solve_steady(fil, state_file("cont_init_file", path, p.N), tau, accuracy=v["accuracy"])
        else:
            q, _ = steady_from_rest(fil, tau, accuracy=v["accuracy"])
        return {"q": q, "T": None, "lam": lam}
    from .orbit import initial_guess
    q0, T0 = initial_guess(path, p.N, 0.0, p)
    q, T, _ = solve_orbit(fil, q0, T0, tau, steps=problem.steps, accuracy=v["accuracy"])
    return {"q": q, "T": T, "lam": lam}


def branch_switch(problem, sp, v, say):
    """The new branch at a branch point leaves the old one along the critical (null) vector of the
    eigenvalue through 0 (steady) or multiplier through +1 (periodic): the first step's tangent is
    +-Re(v) in the state, with the period and the parameter held, so that the arclength row keeps the
    corrector off the old branch."""
    T = None if np.isnan(sp["T"]) else float(sp["T"])
    lam = float(sp.get("lam_state", sp["lam"]))           # files before lam_state: the bracket midpoint
    vec = np.real(sp["vector"])
    if problem.kind == "periodic":
        vec = null_direction(problem, {"q": sp["q"], "T": T, "lam": lam})
    vec = v["cont_switch_side"] * vec / np.linalg.norm(vec)
    say(f"  branch point at {problem.param} = {float(sp['lam']):.6f}: leaving along the null vector "
        f"(side {v['cont_switch_side']:+d})")
    extra = [0.0, 0.0] if problem.kind == "periodic" else [0.0]
    return {"q": sp["q"], "T": T, "lam": lam, "tangent_hint": np.append(vec, extra),
            "bracket": tuple(sorted(float(x) for x in sp["lam_bracket"]))}


def null_direction(problem, point, near=0.2):
    """The critical Floquet vector at a branch point of orbits: the real multiplier nearest 1 whose vector
    does not lie along a symmetry direction (time shift, rotation), whose multipliers are 1 too;
    recomputed, since a stored vector may be a symmetry's. `near`: the bracket of a located branch point
    can be wide, and its stored state that far from the crossing."""
    from ..spectra.floquet import symmetry_directions
    mu, V = problem.spectrum(point, max(problem.nev, 8))
    trivial = symmetry_directions(problem.filament(point["lam"]), point["q"])
    for k in np.argsort(np.abs(mu - 1)):
        if abs(mu[k] - 1) > near:
            break
        if abs(mu[k].imag) > 1e-6 * abs(mu[k]):
            continue
        x = np.real(V[:, k]) if abs(np.real(V[:, k])).max() > abs(np.imag(V[:, k])).max() else np.imag(V[:, k])
        x = x / np.linalg.norm(x)
        if max(abs(d @ x) for d in trivial) <= 0.9:
            return x
    raise OptionError(f"-cont_special: every real multiplier within {near} of 1 at this branch point belongs to a "
                      "symmetry (time shift, rotation about z): a drift along the symmetry, whose new state is not "
                      "periodic in the lab frame, so there is no periodic branch to switch to")


def hopf_orbit(problem, p, sp, v, say):
    """The periodic branch at a Hopf point starts at the steady state itself, a trivial orbit of period
    2 pi / omega, and leaves it along the critical mode: the first step's tangent is w (amplitude only)
    and its phase condition the mode's time derivative (F vanishes there). w = Re(v) for a standing
    wave; for the degenerate pairs of the isotropic case, Re(v) + Im(R v), R the rotation by 90
    degrees about z that maps one pair onto the other, gives the rotating wave (whirling)."""
    k = int(np.argmin(np.abs(sp["eigenvalues"].real)))
    omega = abs(sp["eigenvalues"][k].imag)
    vec = sp["vector"] / np.linalg.norm(sp["vector"])
    direction, phase = vec.real, vec.imag
    if v["cont_hopf_mode"] == "rotating":
        if p.planar:
            raise OptionError("-cont_hopf_mode rotating needs the 3D model")
        r = vec.reshape(-1, 3)
        turned = np.stack([-r[:, 1], r[:, 0], r[:, 2]], 1).ravel()      # R_z(90 degrees) per segment
        direction, phase = vec.real + turned.imag, vec.imag - turned.real
    say(f"  Hopf at {problem.param} = {float(sp['lam']):.6f}: omega = {omega:.6f}/tau, T = {2 * np.pi / omega:.6f} tau")
    hint = np.append(direction / np.linalg.norm(direction), [0.0, 0.0])
    return {"q": sp["q"], "T": 2 * np.pi / omega, "lam": float(sp["lam"]), "tangent_hint": hint,
            "phase_vector": phase / np.linalg.norm(phase)}


def run(plist, v, options_text, world):
    from petsc4py import PETSc
    rank = world.Get_rank()
    paths = output_paths(v, len(plist))
    solvers = solver_options(PETSc.Options(), SOLVER_PREFIXES)
    identities = [fingerprint(p, v, solvers) for p in plist]
    farm = Farm(world, paths)
    farm.check_finished(lambda k: check(stored_fingerprint(paths[k]), identities[k], paths[k], RESUMABLE_CHANGES))
    stop = stop_request()
    failures = 0
    for k, claim in farm.take(stop):
        say = (lambda *a: None) if v["quiet"] else (lambda msg, k=k: print(f"[rank {rank}, branch {k}] {msg}",
                                                                              flush=True))
        failures += run_one(plist[k], v, paths[k], options_text, say, stop, identities[k], claim)
    failures = world.allreduce(failures)            # also waits for every rank's branches
    elsewhere = farm.unfinished_elsewhere(lambda k: f"fila continue: branch {k} ({paths[k]})")
    if stop.requested:
        return STOPPED
    return 1 if failures else BUSY if elsewhere else 0


def run_one(p, v, path, options_text, say, stop, identity, claim):
    """One branch into `path`; returns 1 if it could not start: its partial file made with other
    settings or damaged (left as it is), or no first point (nothing of it is left on disk then)."""
    from ..states.steady import SolveFailure
    kind = v["cont_branch"]
    problem = (SteadyBranch(p, v["cont_param"], nev=v["cont_nev"]) if kind == "steady"
               else PeriodicBranch(p, v["cont_param"], steps=v["orbit_steps"], accuracy=v["accuracy"],
                                   corrector_fd=v["cont_corrector_fd"],
                                   nev=v["cont_nev"]))
    s = settings(v, p)
    meta = {"branch": kind, "param": v["cont_param"], "start": s["start"], "end": s["end"],
            "init_file": v["cont_init_file"], "special": v["cont_special"], "orbit_steps": v["orbit_steps"],
            "hopf_mode": v["cont_hopf_mode"]}
    if np.isfinite(s["bound"]):          # only when set: NaN is no value to store
        meta["bound"] = s["bound"]
    try:
        writer = BranchWriter(path, meta, p, options_text, relaxation_time(p), identity, RESUMABLE_CHANGES)
    except (IdentityMismatch, StateFileError) as err:          # this branch ends alone, the others go on
        print(f"fila continue: error: {err}", file=sys.stderr)
        return 1
    try:
        resumed = writer.resumed_points
        t0 = time.perf_counter()
        if len(resumed) > 1:
            first = resumed[0]
        else:
            try:
                first = first_point(problem, p, v, say)
            except SolveFailure as err:
                say(f"no first point: {err}")
                print(f"fila continue: {path}: no first point: {err}", file=sys.stderr)
                writer.discard()
                return 1
        if resumed:
            first["n_unstable"] = resumed[0]["n_unstable"]
        else:
            s["start"] = first["lam"]
        reason = run_branch(problem, first, s, writer, say, stop=lambda: stop.requested, resumed=resumed)
        say(f"branch ended: {reason} ({time.perf_counter() - t0:.1f} s)")
        if reason == STOPPED_REASON:
            writer.close()
        else:
            claim.verify()
            writer.finish(reason)
    except BaseException:
        writer.close()
        raise
    return 0
