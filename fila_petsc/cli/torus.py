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
import sys
from dataclasses import replace

import numpy as np

from ..drivers.continuation import StartError
from ..drivers.torus import (FORMAT_COMMAND, TorusSettings, circle_from_orbit, circle_from_torus_point,
                             circle_from_trajectory, follow_torus, turning_points, write_torus_file)
from ..integrate.bdf import ORDERS
from ..io.hdf5 import FileReadError, StateFileError, read_attrs, read_points, read_trajectory
from ..io.identity import fingerprint, solver_options
from ..io.storage import write_json
from ..model.tau import relaxation_time
from ..petsc_env import petsc
from ..problems.steady import PARAMS
from ..solvers import accuracy as accuracy_module
from .checks import OVERWRITE_OPTION, model_differences, same_file
from .farm import SharedOutput, output_claim
from .groups import CONT_OPTIONS
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError
from .signals import STOPPED, stop_request

STOPPED_NOTE = ("stopped by a signal: {path} holds every point so far; rerun with -torus_init_file {path} "
                "-o {path} to go on")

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
    replace(_CONT["cont_param"], allowed=" | ".join(PARAMS), help="continuation parameter", choices=PARAMS),
    replace(_CONT["cont_end"], allowed="finite, != start (unset: one torus)", help="where the branch ends"),
    replace(_CONT["cont_ds"], help="first step (in (nodes [rad], rho, parameter / scale)); from a torus file's "
            "point with one before it, the file's last step instead"),
    replace(_CONT["cont_ds_min"], default=1e-3),
    replace(_CONT["cont_ds_max"], default=0.3),
    _CONT["cont_param_scale"],
    replace(_CONT["cont_max_points"], default=100),
]
OPTIONS = MODEL_OPTIONS + TORUS_OPTIONS + OUTPUT_OPTIONS + [OVERWRITE_OPTION]
HELP_GROUPS = [("model", MODEL_OPTIONS), ("torus and its continuation (SNES under -torus_)", TORUS_OPTIONS),
               ("output", OUTPUT_OPTIONS + [OVERWRITE_OPTION])]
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
        torus_file = os.path.isfile(v["torus_init_file"]) and file_command(v["torus_init_file"]) == FORMAT_COMMAND
    except StateFileError:
        torus_file = False
    if not torus_file and not math.isnan(end) and end == getattr(plist[0], v["cont_param"]):
        raise OptionError(f"-cont_end {end:g} is out of range: allowed != the start")
    if not torus_file and same_file(v["o"], v["torus_init_file"]):
        raise OptionError(f"-o {v['o']} is the -torus_init_file, which is not a torus file: give another -o")


def file_command(path):
    try:
        return read_attrs(path).get("command")
    except FileReadError:
        raise StateFileError(f"{path}: not an HDF5 file: neither a trajectory, an orbit nor a torus file") from None


def orbit_file_start(p, settings, path, say):
    """The torus born at the Neimark-Sacker pair of the orbit in an orbit file (fila orbit, near that
    point): drivers/torus.py, circle_from_orbit."""
    if math.isnan(settings.end):
        raise OptionError(f"-torus_init_file {path} is an orbit: a torus born at its Neimark-Sacker pair is a branch "
                          "(give -cont_end)")
    _, points = read_points(path)
    point = points[0]
    data = point["data"]
    mu = data["floquet_multipliers"] @ np.array([1.0, 1j])
    try:
        return circle_from_orbit(p.with_(**{settings.param: float(point["params"][settings.param])}), settings,
                                 data["q"], float(point["attrs"]["period"]),
                                 json.loads(point["attrs"].get("summary", "{}")), mu, data.get("floquet_vectors"),
                                 label=path, log=say)
    except StartError as err:
        raise StateFileError(f"{path}: {err}") from None


def torus_file_start(p, v, settings, path, say):
    """A torus file's point -torus_init_point (its last by default) and, with a point before it in the
    same parameter, their secant as the first step: a rerun goes on along the branch (back along it
    where -cont_end lies behind and the branch never turned in the parameter); with -o the file itself,
    its points are kept and the new ones appended."""
    K, param = settings.nodes, settings.param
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
    if not math.isnan(settings.end) and settings.end == lam:
        raise OptionError(f"-cont_end {settings.end:g} is out of range: allowed != the start ({param} of point "
                          f"{len(points) - 1} of {path})")
    lam_prev = float(points[-2]["params"][param]) if len(points) > 1 else lam
    back = ((settings.end - lam) * (lam - lam_prev) < 0
            and not turning_points([float(pt["params"][param]) for pt in points]))
    if appends:
        stored = json.loads(attrs["summary"])
        if (stored["nodes"], stored["steps"], stored["order"]) != (K, settings.steps, settings.order):
            raise OptionError(f"-o {v['o']} is the -torus_init_file, whose circles have {stored['nodes']} nodes of "
                              f"{stored['steps']} steps of order {stored['order']}: appending needs the same "
                              "-torus_nodes, -torus_steps, -torus_order (or give another -o)")
        differ = model_differences(last["params"], p, skip=(param,))
        if stored.get("param", param) != param:
            differ.append(f"-cont_param: the file's branch is in {stored['param']}, the command's in {param}")
        if differ:
            raise OptionError(f"-o {v['o']} is the -torus_init_file: appending needs its branch's parameter and model ("
                              + "; ".join(differ) + "; or give another -o)")
        if back and lam_prev != lam and not math.isnan(settings.end):
            raise OptionError(f"-cont_end {settings.end:g} lies behind the branch of {path}: going back along it "
                              "would retrace its points (give another -o)")
    start = circle_from_torus_point(p, settings, points, label=path, back=back)
    if appends:
        start.kept = [{"params": p.with_(**pt["params"]), "attrs": pt["attrs"], "data": pt["data"]} for pt in points]
        start.origin = stored["start"]
    how = ""
    if start.step is not None:
        how = (f", the first step along the secant from point {len(points) - 2}"
               + (" (back along the branch: -cont_end lies behind it)" if back else ""))
    say(f"fila torus: from point {len(points) - 1} of {path}, at {param} = {lam:.8g}{how}"
        + (f"; appending to {path}" if start.kept else ""))
    return start


def torus_settings(v):
    """TorusSettings from the options (validated)."""
    return TorusSettings(nodes=v["torus_nodes"], steps=v["torus_steps"], order=v["torus_order"],
                         accuracy=v["accuracy"], max_it=v["torus_max_it"], tail_max=v["torus_tail_max"],
                         stability=v["torus_stability"], param=v["cont_param"], end=v["cont_end"], ds=v["cont_ds"],
                         ds_min=v["cont_ds_min"], ds_max=v["cont_ds_max"], param_scale=v["cont_param_scale"],
                         max_points=v["cont_max_points"])


def start_point(p, v, settings, say):
    """The first circle (CircleStart): a torus or orbit file's point at its own parameter value, else the
    circle through iterates of a trajectory at the model's."""
    path = v["torus_init_file"]
    command = file_command(path)
    if command == FORMAT_COMMAND:
        return torus_file_start(p, v, settings, path, say)
    if v["torus_init_point"] != -1:
        raise OptionError(f"-torus_init_point {v['torus_init_point']}: {path} is not a torus file (the option "
                          "picks a point of one)")
    if command == "orbit":
        return orbit_file_start(p, settings, path, say)
    try:
        trajectory = read_trajectory(path, ("t", "q", "tip"))[1]
    except FileReadError:
        raise StateFileError(f"{path}: neither a trajectory, an orbit nor a torus file") from None
    try:
        return circle_from_trajectory(p, settings, trajectory["t"], trajectory["q"], trajectory["tip"],
                                      v["torus_iterates"], v["torus_f1"], v["torus_fm"], v["torus_init_time"],
                                      label=path, log=say)
    except StartError as err:
        raise StateFileError(f"{path}: {err}") from None


def output_identity(plist, v):
    """The fingerprint the torus file stores; None for a file this run appends to (its own checks)."""
    if same_file(v["o"], v["torus_init_file"]):
        return None
    return fingerprint(plist[0], v, solver_options(petsc().Options(), SOLVER_PREFIXES))


def run(plist, v, options_text, world):
    """One job writes an -o at a time: rank 0 claims it (OutputBusy, exit 75 on every rank, if another
    job holds it), then every rank follows the branch."""
    with output_claim(world, v["o"]) as claim:
        return follow(plist, v, options_text, world, claim)


def follow(plist, v, options_text, world, claim=None):
    p = plist[0]
    rank0 = world.Get_rank() == 0
    quiet = v["quiet"] or not rank0
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    settings = torus_settings(v)
    identity = output_identity(plist, v)
    first = start_point(p, v, settings, say)
    p = p.with_(**{settings.param: first.lam})
    tau = relaxation_time(p)

    def write(branch):
        if rank0 and v["o"]:
            claim.verify()              # still this job's: a job that lost it writes nothing
            write_torus_file(v["o"], tau, settings, branch.entries, options_text, first.origin, identity)

    # a write that fails on rank 0 stops every rank at the next point's stop check, or at the end
    request, shared = stop_request(), SharedOutput(world)
    branch = follow_torus(p, first, settings, world, log=say, on_point=shared.held(write),
                          stop=lambda: shared.stop_asked(request.requested))
    if branch.stopped:
        branch.ended = branch.summary["ended"] = STOPPED_NOTE.format(path=v["o"] or "-o PATH")

    def save_summary():
        if v["summary"]:
            write_json(v["summary"], branch.summary, indent=1)
    shared.settle(save_summary)
    turns, summary = branch.turns, branch.summary
    say(f"fila torus: {len(branch.rows)} point(s), {branch.ended}" + (f"; {settings.param} turns at points {turns}"
                                                                        if turns else "")
        + f"; {summary['node_flows']} node flows in {summary['wall_s']:.0f} s"
        + (f"; wrote {v['o']}" if v["o"] and len(branch.entries) > len(first.kept) else ""))
    if branch.collapsed:
        if rank0:
            print(f"fila torus: error: {branch.ended}", file=sys.stderr)
        return 1
    return STOPPED if branch.stopped else 0
