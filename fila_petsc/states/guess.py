"""Start guesses (q0, T0) of periodic orbits from fila files: a trajectory (its last frame, or the frame
at a time asked for, the period by recurrence), an orbit, or a periodic branch (its point nearest a
parameter value); where in an edge trajectory to start (the stretch that returns most closely); and an
array's phase-locked guess from one filament's orbit with chosen lags (replicated)."""
import json

import numpy as np

from ..integrate.bdf import BDFIntegrator
from ..io.branch_file import FORMAT as BRANCH, read_branch
from ..io.hdf5 import FileReadError, StateFileError, read_attrs, read_points, read_state, read_trajectory
from .recurrence import estimate_period

CLOSURE = 0.05    # the largest relative return distance of an edge trajectory's stretch handed to the shooting


def initial_guess(path, N, T_option, params=None, at_time=None, M=None):
    """(q0, T0) from an orbit file (its state and period), a periodic branch file (its point nearest
    `params` in the branch's parameter, else its last) or a trajectory file: its last frame, the period by
    recurrence back over its last quarter; or, given `at_time` (tau), its frame nearest that time and the
    first return after it (an edge trajectory is nearest the edge state just after a refinement). An edge
    trajectory (`fila bisect`) without `at_time` starts where it returns most closely (edge_start). With M,
    an array's file of M filaments gives its state (M, N, 4), its period from every filament's tip."""
    try:
        attrs = read_attrs(path)
    except FileReadError as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err.problem})") from None
    if attrs.get("format") == BRANCH and at_time is None:
        return nearest_branch_orbit(path, params)
    if attrs.get("command") == "orbit" and at_time is None:
        return read_state(path, N, M=M), T_option or float(read_points(path)[1][0]["attrs"]["period"])
    try:
        trajectory = read_trajectory(path, ("t", "tip"))[1]
    except FileReadError as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err.problem})" if at_time is None
                             else f"{path}: a start time needs a trajectory file ({err.problem})") from None
    t, tip = trajectory["t"], trajectory["tip"]
    summary = json.loads(attrs.get("summary") or "{}")       # a trajectory file's command is its summary's
    if at_time is None and summary.get("command") == "bisect":
        start = edge_start(t, tip, summary.get("refinements", []))
        if start is None or start[2] > CLOSURE:
            raise StateFileError(f"{path}: the edge trajectory " + ("does not return after any refinement"
                                 if start is None else f"returns only to {start[2]:.2f} of its spread (more than "
                                 f"{CLOSURE:g})") + ": its edge state is not periodic, or give -orbit_init_time "
                                 "and -orbit_T")
        q0 = read_state(path, N, frame=int(np.argmin(np.abs(t - start[0]))), M=M)
        return q0, T_option or start[1]
    if at_time is None:
        q0 = read_state(path, N, M=M)
        if T_option:
            return q0, T_option
        T0 = last_quarter_period(t, tip)
        where = "the last quarter of the trajectory does not recur; run the IVP longer or give -orbit_T"
    else:
        if not t[0] <= at_time <= t[-1]:
            raise StateFileError(f"{path}: the start time {at_time:g} tau lies outside the trajectory's "
                                 f"[{t[0]:g}, {t[-1]:g}] tau")
        k = int(np.argmin(np.abs(t - at_time)))
        q0 = read_state(path, N, frame=k, M=M)
        if T_option:
            return q0, T_option
        T0 = first_return(t[k:], tip[k:])
        where = f"the trajectory does not return after t = {t[k]:g} tau; give -orbit_T"
    if T0 is None:
        raise StateFileError(f"{path}: {where}")
    return q0, T0


def last_quarter_period(t, tip):
    """The period (tau) of a trajectory by recurrence of its tip back over its last quarter, or None."""
    last = t >= t[-1] - 0.25 * (t[-1] - t[0])
    return estimate_period(t[last], tip[last])


def first_return(t, X):
    """The first return time of X after t[0], or None: the recurrence scanned forward over windows
    doubling from 1/32 of the span (a trajectory leaving an unstable orbit is its orbit early on, and
    its departure would set the scale of a longer window), the loosest threshold taken only if the
    stricter ones find none in that window."""
    span = t[-1] - t[0]
    for j in range(6):
        inside = t <= t[0] + span * 2.0 ** (j - 5)
        for threshold in (0.05, 0.1, 0.2):
            T = estimate_period(-t[inside][::-1], X[inside][::-1], threshold)
            if T is not None:
                return T
    return None


def closest_return(t, X, starts):
    """Of the stretches of a trajectory that begin at `starts` (each to the next), the one that returns
    most closely: (its start, its first return time, |X(start + T) - X(start)| / its spread), or None.
    An edge trajectory's refinements put it near the edge state again and again; where it returns best
    it passes nearest a periodic one."""
    best = None
    for begin, end in zip(starts, list(starts[1:]) + [t[-1]]):
        inside = (t >= begin - 1e-9) & (t <= end + 1e-9)
        T = first_return(t[inside], X[inside]) if inside.sum() >= 5 else None
        if T is None:
            continue
        back = np.array([np.interp(begin + T, t, x) for x in X.T])
        closure = float(np.linalg.norm(back - X[inside][0]) / np.ptp(X[inside], axis=0).max())
        if best is None or closure < best[2]:
            best = (float(begin), T, closure)
    return best


def edge_start(t, tip, refinements):
    """Where an edge trajectory (t tau, tip per frame) returns most closely after one of its `refinements`
    (the log of `fila bisect`): (start tau, first return tau, relative closure), or None (closest_return)."""
    return closest_return(t, tip, [entry["t"] for entry in refinements if "distance_after" in entry])


def nearest_branch_orbit(path, params):
    meta, _, pts, _ = read_branch(path)
    if meta["branch"] != "periodic" or not pts:
        raise StateFileError(f"{path}: a start orbit needs a periodic branch with points (this one is "
                             f"{meta['branch']}, {len(pts)} points)")
    k = -1 if params is None else int(np.argmin([abs(p.lam - getattr(params, meta["param"])) for p in pts]))
    return pts[k].q, float(pts[k].T)


def replicated(fil, q0, period, phases, mirrored=(), steps=200, order=2, tol=1e-10):
    """(M, N, 4): one filament's orbit guess, q0 at phase 0 and its period (code time units), sampled at
    each phase: filament m at phi_m period after q0, by the fixed-step BDF of `steps` steps per period;
    the filaments numbered in `mirrored` reflected (y -> -y in their frames: a whirl of the other sense)."""
    phases = np.asarray(phases, dtype=float)
    integ = BDFIntegrator(fil, period / steps, order, tol=tol)
    integ.start(q0)
    states = [integ.q]
    for _ in range(int(round(np.max(phases) * steps))):
        states.append(integ.step())
    picked = [states[int(round(phi * steps))] for phi in phases]
    return np.stack([fil.mirror(x) if m in mirrored else x for m, x in enumerate(picked)])
