"""`fila bisect`: edge tracking between two attractors (drivers/edge.py), the edge trajectory written
as a fila trajectory file as it grows (PATH.partial, with the tracker's checkpoint after every segment:
`-bisect_resume` continues a stopped run bit for bit); a periodic edge state is then converged by `fila
orbit`'s shooting and its Floquet multipliers computed (PATH_orbit.h5)."""
import os
import sys
import time

import numpy as np

from ..attractors.edge import EdgeFailure, EdgeStopped, pack_progress, unpack_progress
from ..drivers.edge import END_NAMES, EdgeSettings, edge_orbit, edge_summary, end_state, track_edge
from ..io.hdf5 import StateFileError, TrajectoryWriter, read_trajectory
from ..io.identity import fingerprint
from ..io.storage import write_json
from ..model.filament import Filament
from ..model.tau import relaxation_time
from .checks import OVERWRITE_OPTION, state_file
from .farm import acquire_output
from .groups import ORBIT_OPTIONS, ORBIT_SOLVER_PREFIXES, orbit_settings
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError
from .signals import STOPPED, stop_request

BISECT_OPTIONS = [
    Opt("bisect_a", str, "", "path", "fila state file, or upright | arc", "first end state (required)"),
    Opt("bisect_b", str, "", "path", "fila state file, or upright | arc",
        "second end state, another attractor (required)"),
    Opt("bisect_horizon", float, 12.0, "tau", "> bisect_window",
        "least time a trial runs; it runs on until settled (two windows agree), up to 4 horizons"),
    Opt("bisect_window", float, 4.0, "tau", "> 0", "classified window of each trial (checked every half window)"),
    Opt("bisect_delta", float, 1e-6, "rad", "> 0", "bisection stops when the pair is this close"),
    Opt("bisect_segment", float, 1.0, "tau", "> 0", "edge time between refinements"),
    Opt("bisect_time", float, 10.0, "tau", ">= bisect_segment", "length of the edge trajectory"),
    Opt("bisect_orbit", bool, True, "-", "true | false", "converge a periodic edge state and its Floquet multipliers"),
    Opt("bisect_resume", bool, False, "-", "true | false", "continue from PATH.partial of a stopped run"),
    Opt("ivp_dt", float, 2e-3, "tau", "> 0", "fixed time step"),
    Opt("ivp_tol", float, 1e-10, "a, rad", "> 0", "Broyden tolerance |R|_inf of each step"),
]
EDGE_ORBIT_OPTIONS = [o for o in ORBIT_OPTIONS if o.name not in ("orbit_init_file", "orbit_init_time")]
OPTIONS = MODEL_OPTIONS + BISECT_OPTIONS + EDGE_ORBIT_OPTIONS + OUTPUT_OPTIONS + [OVERWRITE_OPTION]
HELP_GROUPS = [("model", MODEL_OPTIONS), ("edge tracking", BISECT_OPTIONS),
               ("edge orbit (fila orbit's options)", EDGE_ORBIT_OPTIONS),
               ("output", OUTPUT_OPTIONS + [OVERWRITE_OPTION])]
SOLVER_PREFIXES = ORBIT_SOLVER_PREFIXES
SWEEPABLE = ()
INIT_FILE = None
APPENDS = ()


def validate(v, plist):
    for name in ("bisect_a", "bisect_b", "o"):
        if not v[name]:
            raise OptionError(f"-{name} is required" + (" (the edge trajectory file)" if name == "o" else ""))
    for name in ("bisect_a", "bisect_b"):
        if v[name] not in END_NAMES:
            state_file(name, v[name], plist[0].N)


def edge_settings(v):
    """The EdgeSettings of the -bisect_* and -ivp_* options."""
    return EdgeSettings(dt=v["ivp_dt"], horizon=v["bisect_horizon"], window=v["bisect_window"],
                        delta=v["bisect_delta"], segment=v["bisect_segment"], total=v["bisect_time"], tol=v["ivp_tol"])


def output_identity(plist, v):
    """The fingerprint of the edge trajectory's file."""
    return fingerprint(plist[0], v)


def run(plist, v, options_text, world):
    p = plist[0]
    if world.Get_rank() != 0:
        return 0                   # serial: the trials depend on each other
    claim = acquire_output(v["o"])
    try:
        return edge_to_files(p, v, options_text, claim.verify)
    finally:
        claim.release()


# options that act only after the edge trajectory (its length, the orbit handed to the shooting): a
# resumed run may change them, the trajectory so far stays what it is
RESUME_EXEMPT = ("bisect_time", "bisect_orbit") + tuple(o.name for o in EDGE_ORBIT_OPTIONS)


def edge_to_files(p, v, options_text, fence=None):
    """The edge tracking (drivers/edge.py) written to -o as it grows (continued from PATH.partial with
    -bisect_resume), the edge orbit to PATH_orbit.h5 and the summary; returns the exit status. fence: the
    check of the job's claim of -o, made before every write (PartialWriter)."""
    say = (lambda *a: None) if v["quiet"] else (lambda msg: print(msg, flush=True))
    fil, tau = Filament(p), relaxation_time(p)
    s = edge_settings(v)
    path = v["o"]
    partial = path + ".partial"
    if os.path.exists(partial) and not v["bisect_resume"]:
        raise StateFileError(f"{partial} holds a stopped edge tracking: continue it with -bisect_resume, or remove "
                             "it to start afresh")
    meta = {k: x for k, x in v.items() if k.startswith(("bisect_", "ivp_"))}
    identity = output_identity([p], v)
    writer, resume = None, None
    if v["bisect_resume"] and os.path.exists(partial):
        writer = TrajectoryWriter(path, p, meta, options_text, tau, identity, resume=True, exempt=RESUME_EXEMPT,
                                  fence=fence)
        resume = unpack_progress(writer.checkpoint())
        if resume["t"] > s.total + 1e-12:
            writer.close()
            raise StateFileError(f"{partial} is already at edge t = {resume['t']:g} tau, beyond -bisect_time "
                                 f"{s.total:g}")
    elif v["bisect_resume"]:
        print(f"fila bisect: -bisect_resume: no {partial} to resume, starting afresh", file=sys.stderr)
    qa, qb = end_state(p, v["bisect_a"]), end_state(p, v["bisect_b"])
    say(f"fila bisect: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g}; a = {v['bisect_a']}, "
        f"b = {v['bisect_b']}, trials of {s.horizon:g} to {4 * s.horizon:g} tau")
    wall0 = time.perf_counter()
    stop = stop_request()
    saved_t = resume["t"] if resume else None      # edge time of the newest checkpoint

    def report(frames, progress):
        """Frames and checkpoint written as they come (the checkpoint after the frames it follows)."""
        nonlocal writer, saved_t
        if writer is None:
            writer = TrajectoryWriter(path, p, meta, options_text, tau, identity, fence=fence)
        if frames:
            t, tip, q, centres = (np.array(column) for column in zip(*frames))
            writer.extend(t, np.rint(t / s.dt).astype(int), q, centres, tip, [fil.curvature_energy(x) for x in q])
        if progress is not None:
            writer.save_checkpoint(pack_progress(progress, s.dt))
            saved_t = progress["t"]

    try:
        track = track_edge(p, qa, qb, s, report, resume=resume, stop=lambda: stop.requested, log=say)
    except (EdgeFailure, EdgeStopped) as err:
        kept = writer is not None
        if kept:
            writer.close()
        if isinstance(err, EdgeStopped):
            print(f"fila bisect: {err} by a signal after {time.perf_counter() - wall0:.0f} s; " +
                  (f"{partial} holds the edge trajectory to t = {saved_t:g} tau and the tracker's state: rerun "
                   "with -bisect_resume to continue" if kept else "nothing written (the ends were not yet "
                   "classified)"), file=sys.stderr)
            return STOPPED
        print(f"fila bisect: {err}" + (f" (the edge trajectory so far is in {partial})" if kept else ""),
              file=sys.stderr)
        return 1
    except BaseException:
        if writer is not None:
            writer.close()
        raise
    traj = writer.fh["trajectory"]        # the whole edge trajectory: a resumed run's earlier frames are only here
    t, tip = traj["t"][()], traj["tip"][()]
    summary = track.summary if resume is None else edge_summary(track, t, tip)
    edge = summary["edge"]
    say(f"fila bisect: edge trajectory of {t[-1]:.2f} tau ({track.trials} trials): {edge['label']} "
        f"(confidence {edge['confidence']:.2f}, periods {np.round(edge['periods'], 5).tolist()} tau); wrote {path}")
    writer.finish(summary)
    if v["bisect_orbit"]:
        q = read_trajectory(path, ("q",))[1]["q"]
        orbit = edge_orbit(p, t, tip, q, track.refinements, summary, orbit_settings(v), T=v["orbit_T"], log=say)
        if orbit is not None:
            stem = path[:-3] if path.endswith(".h5") else path
            orbit.save(stem + "_orbit.h5", options_text)
            write_json(stem + "_orbit.json", orbit.summary, indent=1)
    if v["summary"]:
        write_json(v["summary"], summary, indent=1)
    return 0
