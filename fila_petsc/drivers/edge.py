"""Edge tracking between two attractors in one call: the workflow of `fila bisect`.

    track = track_edge(FilamentParams(N=10, f=60), qa, qb, EdgeSettings(segment=0.5, total=1))
    track.t, track.tip, track.summary["edge"]["label"]
    orbit = edge_orbit(track.params, track.t, track.tip, track.q, track.refinements, track.summary)

The tracker (attractors/edge.py) bisects the pair, advances it segment by segment and hands each
segment's frames and its checkpoint to `report` as it goes (the command writes them to its file, so that
a stopped run resumes bit for bit); the frames are also held in memory. The edge trajectory's last window
is classified, and a periodic edge state is converged by the shooting of `fila orbit` from the stretch
of the trajectory that returns most closely."""
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..attractors.classify import classify, model_symmetry
from ..attractors.edge import EdgeSettings, EdgeTracker
from ..integrate.bdf import StepFailure
from ..io.hdf5 import read_state, versions
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..solvers.newton import SolveFailure
from ..states.guess import CLOSURE, edge_start
from .orbit import OrbitSettings, converged_line, periodic_orbit

__all__ = ["CLOSURE", "END_NAMES", "EdgeSettings", "EdgeTrack", "edge_classification", "edge_orbit", "edge_summary",
           "end_state", "track_edge"]

END_NAMES = ("upright", "arc")


@dataclass
class EdgeTrack:
    """An edge tracking: this run's edge frames (those after a resume's checkpoint: the earlier ones are
    in the run's file), t (tau from the first refinement), tip (n, 3) in a, q (n, N, 4) quaternions and
    centres (n, N, 3) in a; the two ends' classifications `ends` (a's, b's); the `refinements` log (each
    refinement's distances before and after, the segment taken, the final endings); the `trials` run and
    the tracking's `wall_s`. `summary` is what `fila bisect -summary` writes (edge_summary of these
    frames; None after a resume, whose whole trajectory is in its file), `orbit` the periodic edge state
    (an OrbitResult) where one was sought and converged."""
    params: object
    settings: EdgeSettings
    tau: float
    t: np.ndarray
    tip: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    centres: np.ndarray = field(repr=False)
    ends: tuple
    refinements: list = field(repr=False)
    trials: int
    wall_s: float
    summary: dict = field(default=None, repr=False)
    orbit: object = None


def end_state(params, end):
    """An end state of the bisected pair: "upright" or "arc" (the model's own), else a fila state file's
    last state or (N, 4) quaternions, made canonical (Filament.canonical)."""
    fil = Filament(params)
    if isinstance(end, str) and end in END_NAMES:
        return fil.upright() if end == "upright" else fil.arc()
    return fil.canonical(read_state(str(end), params.N) if isinstance(end, (str, os.PathLike)) else end)


def track_edge(params, qa, qb, settings=EdgeSettings(), report=None, resume=None, stop=None, log=None):
    """The edge trajectory of the model `params` between the states qa and qb, whose trajectories end in
    two different attractors, as `settings` say; returns an EdgeTrack. report(frames, progress) receives
    each segment's (t, tip, q, centres) frames and the tracker's progress (a checkpoint from which `resume`
    continues bit for bit; None with a lingering trial's frames); stop() is asked during trials. Raises
    attractors.edge.EdgeFailure where both end in one state or a trial ends in a third basin, EdgeStopped
    when stop() asked."""
    say = log or (lambda line: None)
    fil, tau = Filament(params), relaxation_time(params)
    tracker = EdgeTracker(fil, tau, settings, say, stop=stop or (lambda: False))
    frames = []

    def collect(new, progress):
        frames.extend(new)
        if report is not None:
            report(new, progress)

    wall0 = time.perf_counter()
    ends, refinements = tracker.track(qa, qb, collect, resume=resume)
    wall = time.perf_counter() - wall0
    empty = ((0,), (0, 3), (0, params.N, 4), (0, params.N, 3))
    t, tip, q, centres = (np.array(column) for column in zip(*frames)) if frames else map(np.zeros, empty)
    track = EdgeTrack(params=params, settings=settings, tau=tau, t=t, tip=tip, q=q, centres=centres, ends=ends,
                      refinements=refinements, trials=tracker.trials, wall_s=wall)
    if resume is None:
        track.summary = edge_summary(track, t, tip)
    return track


def edge_classification(params, t, tip, window):
    """The state the edge trajectory (t tau, tip (n, 3) a) lingers near: the classification of its last
    `window` tau (of its second half, if shorter)."""
    last = t >= t[-1] - min(window, 0.5 * t[-1])
    return classify(t[last], tip[last], params.N * params.dL, symmetry=model_symmetry(params))


def edge_summary(track, t, tip):
    """The record `fila bisect -summary` writes of `track`, the edge classified from the whole edge
    trajectory (t, tip: a resumed run's in its file): both attractors, the edge's state, whether the edge
    was held, trials, the refinement log, the edge time, units."""
    p, (ca, cb), refinements = track.params, track.ends, track.refinements
    edge = edge_classification(p, t, tip, track.settings.window)
    return {"command": "bisect", "attractor_a": ca.as_dict(), "attractor_b": cb.as_dict(), "edge": edge.as_dict(),
            "edge_held": refinements[-1].get("held"), "trials": track.trials, "refinements": refinements,
            "edge_time": float(t[-1]), "wall_s": track.wall_s, "tau": track.tau, "params": p.as_dict(),
            "versions": versions(),
            "units": {"edge_time": "tau", "periods": "tau", "distance": "rad (max orientation increment)",
                      "wall_s": "s (of this run; a resumed run counts its own)"}}


def edge_orbit(params, t, tip, q, refinements, summary, settings=OrbitSettings(), T=0.0, log=None):
    """The periodic edge state, shot from the refinement after which the edge trajectory (t tau, tip, q
    per frame) returns most closely, the return time the period guess unless T (tau) is given: the
    classifier's periods, of a window drifting along the edge, can be its slow wandering (3.83 tau for
    P3's 0.188), and the last refinement need not pass near the periodic edge state (for P3 it led Newton
    to the stable P1). Returns the OrbitResult, or None where no stretch returns to within CLOSURE of its
    spread or the orbit does not converge; records in `summary` where it started (edge_orbit_start) and
    the orbit's summary (edge_orbit) or why it failed (edge_orbit_error)."""
    say = log or (lambda line: None)
    start = edge_start(t, tip, refinements)
    summary["edge_orbit_start"] = None if start is None else {
        "t": start[0], "first_return": start[1], "relative_closure": start[2]}
    if start is None or start[2] > CLOSURE:
        say("fila bisect: the edge trajectory " + ("does not return" if start is None else
            f"returns only to {start[2]:.2f} of its spread (more than {CLOSURE:g})")
            + ": not periodic, no orbit sought")
        return None
    say(f"fila bisect: shooting from t = {start[0]:g} tau (returns after {start[1]:.5f} tau to "
        f"{start[2]:.3f} of its spread)")
    q0 = q[int(np.argmin(np.abs(t - start[0])))]      # the frame nearest the start
    try:
        result = periodic_orbit(params, q0, T or start[1], settings, log=say)
    except (SolveFailure, StepFailure, ArithmeticError) as err:
        summary["edge_orbit_error"] = str(err)   # the edge trajectory stands on its own
        say(f"fila bisect: the edge orbit did not converge: {err}")
        return None
    say(converged_line(result))
    summary["edge_orbit"] = result.summary
    return result
