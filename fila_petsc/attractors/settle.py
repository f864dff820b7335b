"""Run an initial-value problem until the state it has reached is settled, or a time cap.

Settled (documented in docs/attractors.md): from t_min on, every `check` tau the last `window` tau of
the tip path are classified; the run stops when two consecutive windows get the same label with
confidence >= min_confidence and agree: the same period to `period_tol` (relative), the same tip
spread to `spread_tol` (relative; for a steady state, the later spread no larger), and for P1 and P2,
which the mirror symmetry tells apart, the same mirror error to `mirror_tol` (of the spread): an
asymmetry still fading along a weakly damped mode is not yet a P2. A periodic path that nearly returns
after a fraction T/m of its period (classify.subperiod, within SUBPERIOD_NEAR of the spread) has not
settled while that return keeps closing, its error falling by more than `trend_tol` from one window to
the next: a slow spiral onto the orbit of period T/m (at (pi/4, 1, 126.3) one onto the tilted whirl,
a multiplier 0.997 a turn, returned within 3 % after eight turns and passed for an orbit of 0.79 tau).
"other" never settles. An array (model/array.py FilamentArray) is classified by its filaments' state
and their locking (array_state.py): two windows agree where both agree and the filaments lock the same
way, their lags within `lag_tol` of each other's; drifting never settles.
At t_max the last classification is kept and the point is marked unsettled. The first `start_time` tau
(which hold the perturbation) are integrated with a step `start_factor` times smaller: a state far from
equilibrium at large f is stiff for a moment.

A settled state can be the fixed time step's and not the model's (at (pi/4, 1, 125.4), dt = 2e-3 tau,
a rosette of ten petals, T = 1.0918 tau, read as in-plane beating; from it dt = 1e-3 settles into a
five-petal one read as P2, dt = 5e-4 into the tilted whirl). check_time_step continues a settled state
with the step halved until two successive steps settle into the same state.
"""
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from ..integrate.bdf import BDFIntegrator
from ..model.array import FilamentArray
from .array_state import LOCKING, ArrayClassification, agree_locking, classify_array
from .classify import classify, model_symmetry

SUBPERIOD_NEAR = 0.15       # a return at T/m within this (of the spread) is watched for its trend


@dataclass
class SettleSettings:
    dt: float = 2e-3                # tau
    t_min: float = 10.0             # tau
    t_max: float = 60.0             # tau
    check: float = 2.5              # tau between checks
    window: float = 5.0             # tau classified at each check
    sample_dt: float = 2e-3         # tau between stored tip samples
    min_confidence: float = 0.5
    period_tol: float = 0.01
    spread_tol: float = 0.02
    mirror_tol: float = 0.01        # of the spread: P1 and P2 windows' mirror errors agree to it
    trend_tol: float = 0.02         # relative fall of the return at T/m between windows that means a spiral
    tol: float = 1e-10             # Broyden tolerance per step
    maxit: int = 50
    start_time: float = 0.05        # tau integrated first with the step dt * start_factor
    start_factor: float = 0.1
    criteria: dict = None           # classifier thresholds overriding classify.CRITERIA
    locking: dict = field(default_factory=lambda: dict(LOCKING))   # an array's (array_state.py)


def agree(a, b, s):
    """Two consecutive classifications describe the same settled state."""
    if isinstance(a, ArrayClassification):
        lag_tol = {**LOCKING, **(s.locking or {})}["lag_tol"]
        return agree(a.filament, b.filament, s) and agree_locking(a, b, lag_tol)
    if a.label != b.label or a.label == "other" or min(a.confidence, b.confidence) < s.min_confidence:
        return False
    sa, sb = a.features["spread"], b.features["spread"]
    if a.label == "steady":
        return sb <= sa * (1 + s.spread_tol)
    if abs(sb - sa) > s.spread_tol * max(sa, sb):
        return False
    if a.label in ("P1", "P2") and abs(a.features["mirror_error"] - b.features["mirror_error"]) > s.mirror_tol:
        return False
    ea, eb = a.features.get("subperiod_error", np.inf), b.features.get("subperiod_error", np.inf)
    if eb < SUBPERIOD_NEAR and eb < (1 - s.trend_tol) * ea:
        return False
    return all(abs(pa - pb) <= s.period_tol * max(pa, pb) for pa, pb in zip(a.periods, b.periods))


def settle(fil, tau, q0, settings, forces=None, t_forces=0.0, stop=lambda: False, integrator=None):
    """Integrate from q0 (forces (N, 3) applied for t < t_forces, in tau) until settled or t_max.

    With `integrator` (a BDFIntegrator at q0) that trajectory is continued instead, times counted from
    where it is. Returns (classification, info, frames): info has t_end [tau], settled, steps,
    broyden_iterations;
    frames the (t, q, tip, centres, energy) samples of the last window, or None if stopped by `stop`.
    """
    s = settings
    if integrator is not None:       # a trajectory continued where it is (q0 its state), times from here
        integ = integrator
        t_origin, n_origin = integ.t, integ.n
    else:
        if s.start_time > 0:         # the first moments from a state far from equilibrium are stiff
            fine = BDFIntegrator(fil, s.dt * s.start_factor * tau, tol=s.tol, maxit=s.maxit)
            fine.start(q0)
            while fine.t < s.start_time * tau * (1 - 1e-9):
                fine.step(forces if fine.t < t_forces * tau else None)
            q0 = fine.q
        integ = BDFIntegrator(fil, s.dt * tau, tol=s.tol, maxit=s.maxit)
        integ.start(q0, s.start_time * tau if s.start_time > 0 else 0.0)
        t_origin, n_origin = 0.0, 0
    every = max(1, int(round(s.sample_dt / s.dt)))
    per_check = max(1, int(round(s.check / s.dt)))
    keep = int(round(s.window / s.sample_dt)) + 1
    frames = deque(maxlen=keep)
    L = fil.p.N * fil.p.dL
    symmetry = model_symmetry(fil.p)
    nmax = int(round((s.t_max - s.start_time) / s.dt))
    previous = current = None
    settled = False

    def classified():
        t, tips = np.array([fr[0] for fr in frames]), np.array([fr[2] for fr in frames])
        if isinstance(fil, FilamentArray):
            return classify_array(fil.layout, t, tips, L, s.criteria, symmetry, s.locking)
        return classify(t, tips, L, s.criteria, symmetry)

    def sample():
        frames.append(((integ.t - t_origin) / tau, integ.q.copy(), fil.tip(integ.q), integ.Y.copy(),
                       fil.curvature_energy(integ.q)))

    sample()
    while integ.n - n_origin < nmax:
        integ.step(forces if integ.t - t_origin < t_forces * tau else None)
        n = integ.n - n_origin
        if n % every == 0:
            sample()
        if stop():
            return None, None, None
        if n % per_check == 0 and (integ.t - t_origin) / tau >= s.t_min - 1e-12:
            current = classified()
            if previous is not None and agree(previous, current, s):
                settled = True
                break
            previous = current
    if current is None:
        current = classified()
    info = {"t_end": (integ.t - t_origin) / tau, "settled": settled, "steps": integ.n - n_origin,
            "broyden_iterations": integ.total_iters}
    return current, info, list(frames)


UNCHECKED = ("steady", "other")    # an equilibrium is one at any step; "other" never settles


def same_state(a, b, tol):
    """Settled classifications at dt and dt/2 of one state: the same label and periods within tol
    (relative; the BDF2 period error at dt = 2e-3 tau is 2 % for P1 at (3pi/4, 1, 200))."""
    return (a.label == b.label and len(a.periods) == len(b.periods)
            and all(abs(pa - pb) <= tol * max(pa, pb) for pa, pb in zip(a.periods, b.periods)))


def run_record(dt, c, info):
    """One run of check_time_step: its step [tau], state, periods [tau], whether it settled, and its own
    duration [tau] and step count."""
    return {"dt": dt, "label": c.label, "periods": list(c.periods), "settled": info["settled"],
            "duration": info["t_end"], "steps": info["steps"]}


def check_time_step(fil, tau, result, settings, halvings, tol, stop=lambda: False):
    """Continue a settled state (settle's result at settings.dt) with the step halved, up to `halvings`
    times, until the state at dt/2^k is settled and the same (same_state) as at dt/2^(k-1).

    Returns (classification, info, frames, checks) of the finest run, or None if stopped; frames' times
    and info's t_end, steps and broyden_iterations run on from the first run's; info["time_step_resolved"]
    says whether the last two steps agreed (None: not checked, for an unsettled or UNCHECKED state);
    checks lists every run's record (run_record)."""
    c, info, frames = result
    checks = [run_record(settings.dt, c, info)]
    info = {**info, "time_step_resolved": None}
    if halvings == 0 or not info["settled"] or c.label in UNCHECKED:
        return c, info, frames, checks
    s = replace(settings, t_min=settings.window, start_time=0.0)
    resolved = False
    for _ in range(halvings):
        s = replace(s, dt=s.dt / 2)
        integ = BDFIntegrator(fil, s.dt * tau, tol=s.tol, maxit=s.maxit)
        integ.start(frames[-1][1])
        finer, more, finer_frames = settle(fil, tau, None, s, stop=stop, integrator=integ)
        if finer is None:
            return None
        checks.append(run_record(s.dt, finer, more))
        resolved = more["settled"] and same_state(c, finer, tol)
        t0 = info["t_end"]
        info = {"t_end": t0 + more["t_end"], "settled": more["settled"], "steps": info["steps"] + more["steps"],
                "broyden_iterations": info["broyden_iterations"] + more["broyden_iterations"]}
        c, frames = finer, [(t + t0, *rest) for t, *rest in finer_frames]
        if resolved or not more["settled"]:
            break
    info["time_step_resolved"] = resolved
    return c, info, frames, checks
