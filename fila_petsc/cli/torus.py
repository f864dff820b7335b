"""`fila torus`: a quasi-periodic state as an invariant circle of the time-T map (problems/torus.py),
from a trajectory near it (an IVP on a stable torus, a `fila bisect` edge trajectory near an unstable
one), a torus file, or an orbit file near a torus bifurcation (the branch grown out of the orbit); with
-cont_end, followed in the parameter by pseudo-arclength (continuation/arclength.py); each circle's
normal multipliers (spectra/torus.py).

Each point is written as it comes (PATH, atomically: a rerun with -torus_init_file PATH -o PATH goes on
along the branch from its last point, appending). Every rank runs the same solve, the nodes' flows
spread over the ranks."""
import json
import math
import os
import time
from dataclasses import dataclass, field, replace

import numpy as np
from mpi4py import MPI

from ..attractors.torus import torus_frequencies
from ..continuation.arclength import Continuation, CorrectorFailure, Start, param_scale
from ..integrate.bdf import ORDERS, StepFailure
from ..io.hdf5 import FileReadError, StateFileError, read_attrs, read_points, read_trajectory, versions, write_points
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..problems.torus import TorusProblem
from ..solvers import accuracy as accuracy_module
from ..solvers.accuracy import Accuracy
from ..spectra.torus import torus_stability
from ..states.torus import COLLAPSED, circle_radius, first_circle, measures, resampled, solve_circle
from .checks import model_differences, same_file
from .groups import CONT_OPTIONS
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError
from .signals import STOPPED, stop_request

TORUS_FORMAT_COMMAND = "torus"
NEAR_BIFURCATION = 0.05   # ||mu| - 1| of the pair an orbit start grows a torus from (at 126.40: 0.002)
# an unresolved circle's branch is not to be believed: with 15 nodes QP1* at (pi/4, 1) "folded" at
# f = 125.762 as its tail grew from 0.006 to 0.04; with 25 nodes (tail 0.003) it went on
STOPPED_NOTE = ("stopped by a signal: {path} holds every point so far; rerun with -torus_init_file {path} "
                "-o {path} to go on")
UNRESOLVED = ("the circle at {param} = {lam:.6g} is not resolved (Fourier tail {tail:.2g} above -torus_tail_max): "
              "more -torus_nodes")

_CONT = {o.name: o for o in CONT_OPTIONS}
TORUS_OPTIONS = [
    Opt("torus_init_file", str, "", "path", "fila trajectory (ivp, bisect), torus or orbit file",
        "the start: iterates of the time-T map read off a trajectory near the torus, a torus file's point, or "
        "an orbit near its torus bifurcation (the branch grows out of it along its complex pair, in whichever "
        "direction of the parameter the torus lies: -cont_end bounds it only if it lies that way)"),
    Opt("torus_init_point", int, -1, "-", ">= 0 within the torus file, or -1 (its last)",
        "the torus file's point to start from (the first step along the secant of it and the one before)"),
    Opt("torus_init_time", float, -1.0, "tau", ">= 0 within the trajectory, or -1",
        "the first iterate's time (-1: the trajectory's last -torus_iterates periods)"),
    Opt("torus_iterates", int, 16, "-", ">= 5",
        "iterates for the first circle (few: a period guess off by e moves the i-th along the flow by i e)"),
    Opt("torus_f1", float, 0.0, "1/tau", "> 0, or 0",
        "first frequency guess (0: the tip spectrum of the trajectory's second half)"),
    Opt("torus_fm", float, 0.0, "1/tau", "(0, f1/2], or 0", "modulation frequency guess (0: the tip spectrum)"),
    Opt("torus_nodes", int, 15, "-", "odd, >= 5", "nodes of the circle (its Fourier modes: nodes // 2)"),
    Opt("torus_steps", int, 100, "-", ">= 10", "steps of each node's flow over T"),
    Opt("torus_order", int, 5, "-", " | ".join(map(str, ORDERS)), "order of the flow's fixed-step BDF", ORDERS),
    Opt("torus_max_it", int, 20, "-", ">= 1", "Newton steps of the first circle"),
    Opt("torus_tail_max", float, 0.02, "-", "> 0",
        "the largest Fourier tail (the top quarter of the modes against the largest) of a resolved circle: "
        "a branch ends at the first point beyond it (more -torus_nodes)"),
    Opt("torus_stability", bool, True, "-", "true | false",
        "each circle's multipliers (one more Jacobian a point): its normal stability and unstable directions"),
    Opt("accuracy", float, 1e-9, "rad", accuracy_module.RANGE_TEXT,
        "Newton stops at |R|_2 <= A sqrt(unknowns); the steps inside are solved to A/100"),
    # the continuation options are fila continue's (its stepper), some with a torus's defaults
    _CONT["cont_param"],
    replace(_CONT["cont_end"], allowed="finite, != start (unset: one torus)", help="where the branch ends"),
    replace(_CONT["cont_ds"], help="first step (in (nodes [rad], rho, parameter / scale)); from a torus file's "
            "point with one before it, the file's last step instead"),
    replace(_CONT["cont_ds_min"], default=1e-3),
    replace(_CONT["cont_ds_max"], default=0.3),
    _CONT["cont_param_scale"],
    replace(_CONT["cont_max_points"], default=100),
]
OPTIONS = MODEL_OPTIONS + TORUS_OPTIONS + OUTPUT_OPTIONS
HELP_GROUPS = [("model", MODEL_OPTIONS), ("torus and its continuation (SNES under -torus_)", TORUS_OPTIONS),
               ("output", OUTPUT_OPTIONS)]
SOLVER_PREFIXES = ("torus_snes_", "torus_ksp_", "torus_pc_")
SWEEPABLE = ()
INIT_FILE = "torus_init_file"
# a rerun from a torus file with -o the same file appends to its branch (validate refuses any other file)
APPENDS = (("torus_init_file", "o"),)


def validate(v, plist):
    if not v["torus_init_file"]:
        raise OptionError("-torus_init_file PATH is required (a trajectory near the torus, a torus file, or an orbit "
                          "near its torus bifurcation)")
    if v["torus_nodes"] < 5 or v["torus_nodes"] % 2 == 0:
        raise OptionError(f"-torus_nodes {v['torus_nodes']} is out of range: allowed odd, >= 5")
    if v["torus_fm"] < 0 or (v["torus_f1"] and v["torus_fm"] > v["torus_f1"] / 2):
        raise OptionError(f"-torus_f1 {v['torus_f1']:g} -torus_fm {v['torus_fm']:g}: allowed f1 > 0 and "
                          "0 < fm <= f1/2, or 0 (from the spectrum)")
    if v["torus_init_time"] < 0 and v["torus_init_time"] != -1:
        raise OptionError(f"-torus_init_time {v['torus_init_time']:g} is out of range: allowed >= 0, or -1")
    end = v["cont_end"]
    try:        # a torus file's start is its chosen point, checked when read (torus_file_start)
        torus_file = os.path.isfile(v["torus_init_file"]) and file_command(v["torus_init_file"]) == TORUS_FORMAT_COMMAND
    except StateFileError:
        torus_file = False
    if not torus_file and not math.isnan(end) and end == getattr(plist[0], v["cont_param"]):
        raise OptionError(f"-cont_end {end:g} is out of range: allowed != the start")
    if not torus_file and same_file(v["o"], v["torus_init_file"]):
        raise OptionError(f"-o {v['o']} is the -torus_init_file, which is not a torus file: give another -o")


@dataclass
class CircleStart:
    """Where a branch of circles starts: the first circle (nodes `c` (K, ndof) in the chart about q_ref,
    T, rho at parameter value lam) and where it came from; how the first step leaves it: an orbit's
    birth (direction, the angle's phase vector), or a torus file's last `step` (the change of the
    unknowns in this chart and of the parameter from the point before, its length and Newton steps)
    for the secant; `kept`, the file's own points when the run appends to it."""
    q_ref: np.ndarray
    c: np.ndarray
    T: float
    rho: float
    lam: float
    origin: str
    birth: tuple = None
    step: tuple = None
    kept: list = field(default_factory=list)


def file_command(path):
    try:
        return read_attrs(path).get("command")
    except FileReadError:
        raise StateFileError(f"{path}: not an HDF5 file: neither a trajectory, an orbit nor a torus file") from None


def neimark_sacker_start(p, v, path, say):
    """The start of the torus born at a Neimark-Sacker point of the orbit in an orbit file (fila orbit,
    near that point): the orbit's circle collapsed onto its state (radius 0), left along the circle of
    its complex multiplier pair nearest the unit circle, e(theta) = Re(v e^{i theta}) with rho =
    arg(mu) / 2 pi (D Phi_T e(theta) = e(theta + arg mu) where |mu| = 1), e's angular derivative as the
    angle's phase vector. The first step grows the amplitude with the parameter free."""
    if math.isnan(v["cont_end"]):
        raise OptionError(f"-torus_init_file {path} is an orbit: a torus born at its Neimark-Sacker pair is a branch "
                          "(give -cont_end)")
    _, points = read_points(path)
    point = points[0]
    summary = json.loads(point["attrs"].get("summary", "{}"))
    if "floquet_vectors" not in point["data"] or summary.get("symmetry") != "none" \
            or summary.get("solved_in") != "3D model" or p.planar \
            or point["data"]["floquet_vectors"].shape[1] != p.ndof:
        raise StateFileError(f"{path}: an orbit of the 3D model with its Floquet vectors, shot over its whole period "
                             "(fila orbit -orbit_symmetry none -orbit_planar false) is needed for a torus's start")
    mu = point["data"]["floquet_multipliers"] @ np.array([1.0, 1j])
    V = point["data"]["floquet_vectors"]
    pair = [j for j in range(len(mu)) if mu[j].imag > 1e-6]
    if not pair:
        raise StateFileError(f"{path}: no complex Floquet multiplier among the {len(mu)} stored: no Neimark-Sacker "
                             "pair to start a torus from (more -eps_nev, an orbit nearer the torus bifurcation)")
    if (summary.get("steps"), summary.get("map_order")) != (v["torus_steps"], v["torus_order"]):
        say(f"fila torus: note: the orbit was shot with {summary.get('steps')} steps of order {summary.get('map_order')}, "
            f"the circles' map has {v['torus_steps']} of order {v['torus_order']}: the torus bifurcation moves by the "
            "maps' difference (fila orbit -orbit_steps/-orbit_order to match)")
    j = min(pair, key=lambda j: abs(abs(mu[j]) - 1))
    if abs(abs(mu[j]) - 1) > NEAR_BIFURCATION:
        raise StateFileError(f"{path}: its complex multiplier pair nearest the unit circle has |mu| = {abs(mu[j]):.4f}: "
                             f"the orbit is not near a torus bifurcation (allowed within {NEAR_BIFURCATION:g} of 1)")
    fil, K = Filament(p), v["torus_nodes"]
    theta = 2 * np.pi * np.arange(K) / K
    e = np.real(V[j][None, :] * np.exp(1j * theta)[:, None])
    de = np.real(1j * V[j][None, :] * np.exp(1j * theta)[:, None])
    scale = np.max(np.linalg.norm(e, axis=1))
    q, T, rho = fil.canonical(point["data"]["q"]), float(point["attrs"]["period"]), float(np.angle(mu[j]) / (2 * np.pi))
    lam = float(point["params"][v["cont_param"]])
    say(f"fila torus: from the orbit of {path} (T = {T:.6g} tau) along its multiplier pair {mu[j].real:+.5f}"
        f"{mu[j].imag:+.5f}i (|mu| = {abs(mu[j]):.5f}, rho = {rho:.5f})")
    origin = (f"{path}, its orbit's Neimark-Sacker pair |mu| = {abs(mu[j]):.6f}, "
              f"arg {np.degrees(np.angle(mu[j])):.3f} deg")
    return CircleStart(q, np.zeros((K, fil.p.ndof)), T, rho, lam, origin, birth=(e / scale, de / scale))


def previous_point(fil, q_ref, K, point):
    """A torus file's point as unknowns: its nodes resampled to K, in the chart about q_ref (taken as
    they are in their own chart when it is q_ref's: a chart coordinate beyond pi would not survive the
    round trip through the states); T, rho."""
    c = resampled(point["data"]["nodes"], K)
    if not np.array_equal(point["data"]["q_ref"], q_ref):
        c = fil.difference(np.array([fil.perturb(point["data"]["q_ref"], ck) for ck in c]), q_ref)
    return np.concatenate([c.ravel(), [float(point["attrs"]["T"]), float(point["attrs"]["rho"])]])


def torus_file_start(p, v, path, say):
    """A torus file's point -torus_init_point (its last by default) and, with a point before it in the
    same parameter, their secant as the first step: a rerun goes on along the branch (back along it
    where -cont_end lies behind and the branch never turned in the parameter). The first step of a
    branch started from a trajectory moves the parameter alone, which fails where the branch runs
    nearly across it (the whirl's torus at (pi/4, 1, 126.52), its radius rising 13 rad per unit f:
    every step down to -cont_ds_min)."""
    fil, K, param = Filament(p), v["torus_nodes"], v["cont_param"]
    attrs, points = read_points(path)
    appends = same_file(v["o"], path)       # its points kept, the new ones appended
    k = v["torus_init_point"]
    if not -1 <= k < len(points):
        raise OptionError(f"-torus_init_point {k} is out of range: {path} has {len(points)} points (allowed 0.."
                          f"{len(points) - 1}, or -1)")
    if appends and k not in (-1, len(points) - 1):
        raise OptionError(f"-o {v['o']} is the -torus_init_file: a branch is appended to from its last point only "
                          f"(-torus_init_point -1), not from point {k} (give another -o)")
    points = points[:k + 1] if k >= 0 else points
    last = points[-1]
    lam = float(last["params"][param])
    q_ref, c = last["data"]["q_ref"], resampled(last["data"]["nodes"], K)   # the branch's own chart
    start = CircleStart(q_ref, c, float(last["attrs"]["T"]), float(last["attrs"]["rho"]), lam,
                        f"{path}, its point {len(points) - 1}")
    if not math.isnan(v["cont_end"]) and v["cont_end"] == lam:
        raise OptionError(f"-cont_end {v['cont_end']:g} is out of range: allowed != the start ({param} of point "
                          f"{len(points) - 1} of {path})")
    if appends:
        stored = json.loads(attrs["summary"])
        if (stored["nodes"], stored["steps"], stored["order"]) != (K, v["torus_steps"], v["torus_order"]):
            raise OptionError(f"-o {v['o']} is the -torus_init_file, whose circles have {stored['nodes']} nodes of "
                              f"{stored['steps']} steps of order {stored['order']}: appending needs the same "
                              "-torus_nodes, -torus_steps, -torus_order (or give another -o)")
        differ = model_differences(last["params"], p, skip=(param,))
        if stored.get("param", param) != param:
            differ.append(f"-cont_param: the file's branch is in {stored['param']}, the command's in {param}")
        if differ:
            raise OptionError(f"-o {v['o']} is the -torus_init_file: appending needs its branch's parameter and model ("
                              + "; ".join(differ) + "; or give another -o)")
        start.kept = [{"params": p.with_(**pt["params"]), "attrs": pt["attrs"], "data": pt["data"]} for pt in points]
        start.origin = stored["start"]
    how = ""
    lam_prev = float(points[-2]["params"][param]) if len(points) > 1 else lam
    if lam_prev != lam and not math.isnan(v["cont_end"]):       # not a branch in another parameter
        X_prev = previous_point(fil, q_ref, K, points[-2])
        X_last = np.concatenate([c.ravel(), [start.T, start.rho]])
        X_prev[-1] = start.rho - ((start.rho - X_prev[-1] + 0.5) % 1.0 - 0.5)    # rho is stored mod 1
        back = ((v["cont_end"] - lam) * (lam - lam_prev) < 0
                and not turning_points([float(pt["params"][param]) for pt in points]))
        if back and start.kept:
            raise OptionError(f"-cont_end {v['cont_end']:g} lies behind the branch of {path}: going back along it "
                              "would retrace its points (give another -o)")
        sign = -1.0 if back else 1.0
        # the step's length in this run's norm: the nodes' part grows as sqrt(K) on a smooth circle
        ds = float(last["attrs"].get("ds", v["cont_ds"])) * math.sqrt(K / len(last["data"]["nodes"]))
        start.step = (sign * (X_last - X_prev), sign * (lam - lam_prev), ds, int(last["attrs"].get("newton", 3)))
        how = (f", the first step along the secant from point {len(points) - 2}"
               + (" (back along the branch: -cont_end lies behind it)" if back else ""))
    say(f"fila torus: from point {len(points) - 1} of {path}, at {param} = {lam:.8g}{how}"
        + (f"; appending to {path}" if start.kept else ""))
    return start


def start_point(p, v, say):
    """The first circle (CircleStart): a torus or orbit file's point at its own parameter value, else the
    circle through iterates of a trajectory at the model's."""
    fil, tau, K = Filament(p), relaxation_time(p), v["torus_nodes"]
    path = v["torus_init_file"]
    command = file_command(path)
    if command == TORUS_FORMAT_COMMAND:
        return torus_file_start(p, v, path, say)
    if v["torus_init_point"] != -1:
        raise OptionError(f"-torus_init_point {v['torus_init_point']}: {path} is not a torus file (the option "
                          "picks a point of one)")
    if command == "orbit":
        return neimark_sacker_start(p, v, path, say)
    try:
        trajectory = read_trajectory(path, ("t", "q", "tip"))[1]
    except FileReadError:
        raise StateFileError(f"{path}: neither a trajectory, an orbit nor a torus file") from None
    t, q, tip = trajectory["t"], trajectory["q"], trajectory["tip"]
    count = v["torus_iterates"]
    f1, fm = v["torus_f1"], v["torus_fm"]
    if not (f1 and fm):
        later = t >= 0.5 * (t[0] + t[-1])             # the trajectory's second half: past its transient
        spectrum = torus_frequencies(t[later], tip[later])
        if spectrum is None:
            raise StateFileError(f"{path}: its tip spectrum has no second independent frequency: no torus to start "
                                 "from (give -torus_f1 and -torus_fm)")
        f1, fm = f1 or spectrum["f1"], fm or spectrum["fm"]
    start = v["torus_init_time"] if v["torus_init_time"] >= 0 else t[-1] - (count - 1 + 0.5) / f1 * 1.01
    if start < t[0] or start + (count - 1) / f1 * 1.01 > t[-1]:
        raise StateFileError(f"{path}: {count} iterates of {1 / f1:.4g} tau from t = {start:g} do not fit in its "
                             f"trajectory [{t[0]:g}, {t[-1]:g}] tau (-torus_iterates, -torus_init_time)")
    q_ref, c, T, rho, err = first_circle(fil, tau, t, q, f1, fm, start, count, K)
    say(f"fila torus: {count} iterates of T = {T:.6g} tau from t = {start:.4g} tau of {path}: rho = {rho:.5f}, "
        f"fit to {err:.3f} of the circle (spectrum: f1 = {f1:.5g}, fm = {fm:.5g} /tau)")
    return CircleStart(q_ref, c, T, rho, float(getattr(p, v["cont_param"])),
                       f"{path}, {count} iterates from t = {start:.6g} tau")


def record(problem, point, extra, stability):
    m = measures(problem, point)
    m.update(radius=circle_radius(point["c"]), **extra)
    if stability:
        try:
            st = torus_stability(problem, point)
        except (ArithmeticError, StepFailure, np.linalg.LinAlgError) as err:
            m.update(stability_resolved=False, stability_failed=str(err))
            return m
        normal = ~st["own"]
        if st["resolved"]:
            m.update(unstable=st["unstable"], undecided=st["undecided"])
        m.update(stability_resolved=st["resolved"], leading_normal_modulus=st["leading_normal"],
                 own_modulus_error=st["own_error"], normal_moduli=st["moduli"][normal].tolist(),
                 normal_exponents=st["exponents"][normal].tolist(),
                 leading_normal_multiplier=[float(st["multipliers"][normal][0].real),
                                            float(st["multipliers"][normal][0].imag)])
    return m


def stability_text(r):
    if "stability_resolved" not in r:
        return ""
    if "stability_failed" in r:
        return f", stability not computed ({r['stability_failed']})"
    if not r["stability_resolved"]:
        return (f", stability not resolved (an own |mu| {r['own_modulus_error']:.1g} off the unit circle: more "
                "-torus_nodes)")
    kind = "stable" if r["unstable"] == 0 else f"{r['unstable']} unstable direction(s)"
    return (f", {kind} (leading normal |mu| {r['leading_normal_modulus']:.5f}, own |mu| within "
            f"{r['own_modulus_error']:.0e} of 1" + (f", {r['undecided']} undecided" if r["undecided"] else "") + ")")


def run(plist, v, options_text, world):
    p = plist[0]
    rank0 = world.Get_rank() == 0
    quiet = v["quiet"] or not rank0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    wall0 = time.perf_counter()
    first = start_point(p, v, say)
    lam0, param = first.lam, v["cont_param"]
    p = p.with_(**{param: lam0})
    comm = world if world.Get_size() > 1 else None
    problem = TorusProblem(p, first.q_ref, v["torus_nodes"], param, v["torus_steps"], v["torus_order"],
                           Accuracy(v["accuracy"]), comm)
    point = problem.point(np.concatenate([first.c.ravel(), [first.T, first.rho]]), lam0)
    if first.birth is None:
        point, info = solve_circle(problem, point, max_it=v["torus_max_it"])
        start = Start(point)
    else:               # the orbit's collapsed circle is no torus: not kept, only left along the pair's circle
        start = Start(point, tangent=np.concatenate([first.birth[0].ravel(), [0.0, 0.0, 0.0]]),
                      phase_vector=first.birth[1])
    rows, entries = [], list(first.kept)       # the summary's records, the file's groups

    def keep(point, extra, to_file=True):
        rows.append({param: point["lam"], **record(problem, point, extra, v["torus_stability"])})
        r = rows[-1]
        say(f"fila torus: {param} = {point['lam']:.6f}: T = {r['T']:.8f} tau, rho = {r['rho']:.6f} "
            f"(f1 = {r['f1']:.5f}, fm/f1 = {r['fm_over_f1']:.5f}), radius {r['radius']:.3f} rad, "
            f"Fourier tail {r['fourier_tail']:.1e}{stability_text(r)}, {extra.get('newton')} Newton steps, "
            f"{time.perf_counter() - wall0:.0f} s")
        if to_file:
            entries.append(file_entry(p.with_(**{param: point["lam"]}), problem, point, r))
            if rank0 and v["o"]:
                write(v["o"], problem, entries, options_text, first.origin)

    def unresolved():
        """Why the last point ends the branch for its resolution, or None."""
        r = rows[-1]
        return (UNRESOLVED.format(param=param, lam=r[param], tail=r["fourier_tail"])
                if r["fourier_tail"] > v["torus_tail_max"] else None)

    if first.birth is None:     # a point appended to its own file is there already
        keep(point, {"newton": info["iterations"]}, to_file=not first.kept)
    ended, stopped = (unresolved() if rows else None) or "one torus", False
    if not (rows and unresolved()) and not math.isnan(v["cont_end"]):
        cont = Continuation(problem, start, v["cont_end"] - lam0, v["cont_ds"], v["cont_ds_min"],
                            v["cont_ds_max"], param_scale(param, v["cont_param_scale"]))
        if first.step is not None:      # the file's last step, taken back from the re-solved start
            dX, dlam, ds, newton = first.step
            cont.points = [problem.point(problem.unknowns(point) - dX, point["lam"] - dlam), point]
            cont.ds = cont.next_ds(ds, newton)
        ended = f"{v['cont_max_points']} points"
        stop = stop_request()
        while len(rows) < v["cont_max_points"]:
            # a stop (SIGTERM, SIGINT) is taken between points, every rank alike; the file holds them all
            stopped = world.allreduce(stop.requested, op=MPI.LOR)
            if stopped:
                ended = STOPPED_NOTE.format(path=v["o"] or "-o PATH")
                break
            try:
                point = cont.step()
            except CorrectorFailure as err:
                ended = f"stopped: {err}"
                break
            keep(point, {"newton": point["newton"], "ds": point["ds"]})
            if (point["lam"] - v["cont_end"]) * (lam0 - v["cont_end"]) <= 0:
                ended = f"reached -cont_end {v['cont_end']:g}"
                break
            if unresolved():
                ended = unresolved()
                break
            if rows[-1]["radius"] < COLLAPSED * 1e3 and len(rows) > 1 and rows[-1]["radius"] < rows[-2]["radius"]:
                ended = (f"the circle shrinks onto a periodic orbit near {param} = {point['lam']:.6g} (its torus "
                         "bifurcation)")
                break
    turns = turning_points([r[param] for r in rows])
    summary = {"command": "torus", "start": first.origin, "points": rows, "param": param, "ended": ended,
               "turns_between_points": turns, "node_flows": problem.maps, "wall_s": time.perf_counter() - wall0,
               "params": p.as_dict(), "versions": versions(),
               "units": {"T": "tau", "f1": "1/tau", "f2": "1/tau", "rho": "turns of the second angle over T",
                         "radius": "rad (chart distance of the nodes from their mean)", "tip_extent": "a",
                         "normal_moduli": "|multiplier| over T, the circle's normal directions (> 1: unstable)",
                         "normal_exponents": "1/tau (log|multiplier| / T)",
                         "wall_s": "s"}}
    say(f"fila torus: {len(rows)} point(s), {ended}" + (f"; {param} turns at points {turns}" if turns else "")
        + f"; {problem.maps} node flows in {summary['wall_s']:.0f} s"
        + (f"; wrote {v['o']}" if v["o"] and len(entries) > len(first.kept) else ""))
    if rank0 and v["summary"]:
        with open(v["summary"], "w") as fh:
            json.dump(summary, fh, indent=1)
    return STOPPED if stopped else 0


def turning_points(lams):
    """Indices k where the parameter turns between points k-1, k, k+1 (a fold of the branch, if its
    circles are resolved there)."""
    d = np.diff(lams)
    return [k + 1 for k in range(len(d) - 1) if d[k] * d[k + 1] < 0]


def file_entry(params, problem, point, record):
    """The torus file's group of one point (write_points)."""
    states = problem.states(point)
    return {"params": params, "attrs": {k: (json.dumps(x) if isinstance(x, list) else x) for k, x in record.items()},
            "data": {"q": states[0], "circle": states, "nodes": point["c"], "q_ref": point["q_ref"]}}


def write(path, problem, entries, options_text, origin):
    write_points(path, TORUS_FORMAT_COMMAND, problem.tau, options_text, entries,
                 {"start": origin, "param": problem.param, "nodes": problem.K, "steps": problem.steps,
                  "order": problem.order,
                  "units": {"circle": "unit quaternions (K, N, 4) at the nodes", "nodes": "rad (chart about q_ref)",
                            "T": "tau"}})
