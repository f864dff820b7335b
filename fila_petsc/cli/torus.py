"""`fila torus`: a quasi-periodic state as an invariant circle of the time-T map (problems/torus.py),
from a trajectory near it (an IVP on a stable torus, a `fila bisect` edge trajectory near an unstable
one) or a torus file; with -cont_end, followed in the parameter by pseudo-arclength
(continuation/arclength.py).

Each point is written as it comes (PATH, atomically: a rerun from -torus_init_file PATH goes on from
its last point). Every rank runs the same solve, the nodes' flows spread over the ranks."""
import json
import math
import time
from dataclasses import replace

import h5py
import numpy as np
from mpi4py import MPI

from ..attractors.torus import torus_frequencies
from ..continuation.arclength import Continuation, CorrectorFailure, Start
from ..integrate.bdf import ORDERS
from ..io.hdf5 import StateFileError, read_points, versions, write_points
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..problems.torus import TorusProblem
from ..solvers import accuracy as accuracy_module
from ..solvers.accuracy import Accuracy
from ..states.torus import COLLAPSED, circle_radius, first_circle, measures, recentred, resampled, solve_circle
from .continue_ import CONT_OPTIONS, param_scale
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError
from .signals import STOPPED, stop_request

TORUS_FORMAT_COMMAND = "torus"
# an unresolved circle's branch is not to be believed: with 15 nodes QP1* at (pi/4, 1) "folded" at
# f = 125.762 as its tail grew from 0.006 to 0.04; with 25 nodes (tail 0.003) it went on
STOPPED_NOTE = ("stopped by a signal: {path} holds every point so far; rerun with -torus_init_file {path} "
                "to go on")
UNRESOLVED = ("the circle at {param} = {lam:.6g} is not resolved (Fourier tail {tail:.2g} above -torus_tail_max): "
              "more -torus_nodes")

_CONT = {o.name: o for o in CONT_OPTIONS}
TORUS_OPTIONS = [
    Opt("torus_init_file", str, "", "path", "fila trajectory (ivp, bisect) or torus file",
        "the start: iterates of the time-T map read off a trajectory near the torus, or a torus file's last point"),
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
    Opt("accuracy", float, 1e-9, "rad", accuracy_module.RANGE_TEXT,
        "Newton stops at |R|_2 <= A sqrt(unknowns); the steps inside are solved to A/100"),
    # the continuation options are fila continue's (its stepper), some with a torus's defaults
    _CONT["cont_param"],
    replace(_CONT["cont_end"], allowed="finite, != start (unset: one torus)", help="where the branch ends"),
    replace(_CONT["cont_ds"], help="first step (in (nodes [rad], rho, parameter / scale))"),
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


def validate(v, plist):
    if not v["torus_init_file"]:
        raise OptionError("-torus_init_file PATH is required (a trajectory near the torus, or a torus file)")
    if v["torus_nodes"] < 5 or v["torus_nodes"] % 2 == 0:
        raise OptionError(f"-torus_nodes {v['torus_nodes']} is out of range: allowed odd, >= 5")
    if v["torus_fm"] < 0 or (v["torus_f1"] and v["torus_fm"] > v["torus_f1"] / 2):
        raise OptionError(f"-torus_f1 {v['torus_f1']:g} -torus_fm {v['torus_fm']:g}: allowed f1 > 0 and "
                          "0 < fm <= f1/2, or 0 (from the spectrum)")
    if v["torus_init_time"] < 0 and v["torus_init_time"] != -1:
        raise OptionError(f"-torus_init_time {v['torus_init_time']:g} is out of range: allowed >= 0, or -1")
    end = v["cont_end"]
    if not math.isnan(end) and end == getattr(plist[0], v["cont_param"]):
        raise OptionError(f"-cont_end {end:g} is out of range: allowed != the start")


def is_torus_file(path):
    try:
        with h5py.File(path, "r") as fh:
            return fh.attrs.get("command") == TORUS_FORMAT_COMMAND
    except OSError:
        raise StateFileError(f"{path}: not an HDF5 file: neither a trajectory nor a torus file") from None


def start_point(p, v, say):
    """(q_ref, nodes (K, ndof), T, rho, parameter) of the first circle, and where it came from: a torus
    file's last point at its own parameter value, else the model's."""
    fil, tau, K = Filament(p), relaxation_time(p), v["torus_nodes"]
    path = v["torus_init_file"]
    if is_torus_file(path):
        _, points = read_points(path)
        last = points[-1]
        lam = float(last["params"][v["cont_param"]])
        q_ref, c = recentred(fil, last["data"]["q_ref"], resampled(last["data"]["nodes"], K))
        return q_ref, c, float(last["attrs"]["T"]), float(last["attrs"]["rho"]), lam, f"{path}, its last point"
    try:
        with h5py.File(path, "r") as fh:
            t, q, tip = fh["trajectory/t"][()], fh["trajectory/q"][()], fh["trajectory/tip"][()]
    except KeyError:
        raise StateFileError(f"{path}: neither a trajectory nor a torus file") from None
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
    return q_ref, c, T, rho, float(getattr(p, v["cont_param"])), f"{path}, {count} iterates from t = {start:.6g} tau"


def record(problem, point, extra):
    m = measures(problem, point)
    m.update(radius=circle_radius(point["c"]), **extra)
    return m


def run(plist, v, options_text, world):
    p = plist[0]
    rank0 = world.Get_rank() == 0
    quiet = v["quiet"] or not rank0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    wall0 = time.perf_counter()
    q_ref, c, T, rho, lam0, origin = start_point(p, v, say)
    param = v["cont_param"]
    p = p.with_(**{param: lam0})
    comm = world if world.Get_size() > 1 else None
    problem = TorusProblem(p, q_ref, v["torus_nodes"], param, v["torus_steps"], v["torus_order"],
                           Accuracy(v["accuracy"]), comm)
    point, info = solve_circle(problem, problem.point(np.concatenate([c.ravel(), [T, rho]]), lam0),
                               max_it=v["torus_max_it"])
    rows, entries = [], []               # the summary's records, the file's groups

    def keep(point, extra):
        rows.append({param: point["lam"], **record(problem, point, extra)})
        r = rows[-1]
        entries.append(file_entry(p.with_(**{param: point["lam"]}), problem, point, r))
        say(f"fila torus: {param} = {point['lam']:.6f}: T = {r['T']:.8f} tau, rho = {r['rho']:.6f} "
            f"(f1 = {r['f1']:.5f}, fm/f1 = {r['fm_over_f1']:.5f}), radius {r['radius']:.3f} rad, "
            f"Fourier tail {r['fourier_tail']:.1e}, {extra.get('newton')} Newton steps, "
            f"{time.perf_counter() - wall0:.0f} s")
        if rank0 and v["o"]:
            write(v["o"], problem, entries, options_text, origin)

    def unresolved():
        """Why the last point ends the branch for its resolution, or None."""
        r = rows[-1]
        return (UNRESOLVED.format(param=param, lam=r[param], tail=r["fourier_tail"])
                if r["fourier_tail"] > v["torus_tail_max"] else None)

    keep(point, {"newton": info["iterations"]})
    ended, stopped = unresolved() or "one torus", False
    if not unresolved() and not math.isnan(v["cont_end"]):
        cont = Continuation(problem, Start(point), v["cont_end"] - lam0, v["cont_ds"], v["cont_ds_min"],
                            v["cont_ds_max"], param_scale(param, v["cont_param_scale"]))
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
            if rows[-1]["radius"] < COLLAPSED * 1e3:
                ended = (f"the circle shrinks onto a periodic orbit near {param} = {point['lam']:.6g} (its torus "
                         "bifurcation)")
                break
    turns = turning_points([r[param] for r in rows])
    summary = {"command": "torus", "start": origin, "points": rows, "param": param, "ended": ended,
               "turns_between_points": turns, "node_flows": problem.maps, "wall_s": time.perf_counter() - wall0,
               "params": p.as_dict(), "versions": versions(),
               "units": {"T": "tau", "f1": "1/tau", "f2": "1/tau", "rho": "turns of the second angle over T",
                         "radius": "rad (chart distance of the nodes from their mean)", "tip_extent": "a",
                         "wall_s": "s"}}
    say(f"fila torus: {len(rows)} point(s), {ended}" + (f"; {param} turns at points {turns}" if turns else "")
        + f"; {problem.maps} node flows in {summary['wall_s']:.0f} s" + (f"; wrote {v['o']}" if v["o"] else ""))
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
                 {"start": origin, "nodes": problem.K, "steps": problem.steps, "order": problem.order,
                  "units": {"circle": "unit quaternions (K, N, 4) at the nodes", "nodes": "rad (chart about q_ref)",
                            "T": "tau"}})
