"""Edge tracking (Skufca, Yorke & Eckhardt 2006): the trajectory on the boundary between two attractors.

Two states a and b whose trajectories end in different attractors are bisected along the segment
a (+) s (b (-) a) (Lie-algebra increments of the orientations), each trial classified by where it ends
(run until settled as in a sweep, from `horizon` to 4 horizons), until they are `delta` apart (max
increment, rad). The pair is then integrated for `segment` tau side by side (for half of it, and so
on, where the whole segment parts them by more than `max_apart`); the mean of the two is the edge
trajectory; the pair is bisected again where it has drifted apart, for `total` tau of edge trajectory
in all. Each member's integrator is continued, never restarted: a member's trajectory is then
the very one its trial classified (a trial starts where the member starts, with the same fixed steps),
whereas a restart's own start error (backward Euler, then BDF2) can exceed the member's distance to the
edge and move it across (it did: pairs refined at 1, 2, 3 tau both ended in one attractor). At the end
both members are classified once more, their trajectories continued: the edge was held if they still
end in the two attractors. A trial that settles into neither, nor into any periodic or steady state,
within four horizons lingers on the edge state itself; the edge trajectory then follows that trial.

The tracker reports as it goes: after the two ends are classified and after every segment it hands its
caller the new frames and a `progress` record (the ends' labels, the log, the trial count and both
members' integrator states), from which `track(..., resume=progress)` continues bit for bit.
"""
import copy
import json
from dataclasses import dataclass

import numpy as np

from ..integrate.bdf import BDFIntegrator
from .classify import Classification
from .settle import SettleSettings, settle


@dataclass
class EdgeSettings:
    dt: float = 2e-3          # tau
    horizon: float = 12.0     # tau a trial runs at least (and at most 4 horizons, until settled)
    window: float = 4.0       # tau classified, every half window
    sample_dt: float = 2e-3   # tau
    delta: float = 1e-6       # rad: bisection stops when the pair is this close
    segment: float = 1.0      # tau between refinements
    total: float = 10.0       # tau of edge trajectory
    tol: float = 1e-10
    maxit: int = 50
    max_apart: float = 0.5    # rad: a pair farther apart after a segment is advanced again over half of it
    halvings: int = 4         # at most, per segment


FINER_STEPS = (2, 4)          # a trial's time step divided by these before its third state is believed


class EdgeFailure(RuntimeError):
    pass


class EdgeStopped(Exception):
    """The run's stop request (SIGTERM, SIGINT) arrived during a trial."""


class OnEdge(Exception):
    """A trial that has not settled into either attractor, nor any other, after the longest run: it
    lingers near the edge state itself (a saddle with a small unstable manifold)."""

    def __init__(self, q, classification):
        super().__init__(classification.label)
        self.q, self.classification = q, classification


class EdgeTracker:
    def __init__(self, fil, tau, settings, say=lambda *_: None, stop=lambda: False):
        self.fil, self.tau, self.s, self.say, self.stop = fil, tau, settings, say, stop
        self.trials = 0

    def member(self, q):
        """A member of the bisected pair at q: an integrator started there, as a trial from q starts."""
        integ = BDFIntegrator(self.fil, self.s.dt * self.tau, tol=self.s.tol, maxit=self.s.maxit)
        integ.start(q)
        return integ

    def restored(self, state):
        """A member continued from its integrator state (`BDFIntegrator.state`)."""
        integ = BDFIntegrator(self.fil, self.s.dt * self.tau, tol=self.s.tol, maxit=self.s.maxit)
        integ.restore(state)
        return integ

    def advance(self, member, duration):
        """The member `duration` tau later, its integrator continued."""
        for _ in range(int(round(duration / self.s.dt))):
            member.step()
        return member

    def integrate(self, q, duration, sample=False):
        """State after `duration` tau (and the (t, tip, q, centres) samples, t from 0, if asked)."""
        s = self.s
        integ = self.member(q)
        every = max(1, int(round(s.sample_dt / s.dt)))
        frames = [(0.0, self.fil.tip(q), q.copy(), integ.Y.copy())] if sample else []
        for n in range(1, int(round(duration / s.dt)) + 1):
            integ.step()
            if sample and n % every == 0:
                frames.append((integ.t / self.tau, self.fil.tip(integ.q), integ.q.copy(), integ.Y.copy()))
        return integ.q, frames

    def ending(self, q, extensions=3, member=None, divisor=1):
        """Where the trajectory from q ends (a member's own, continued, if given): its state once settled
        (two windows agree, as in a sweep), after at least `horizon` tau and at most (1 + extensions)
        horizons; a trial near the edge lingers, and a label taken before it has settled can be the wrong
        attractor. divisor: the trial's time step is dt / divisor (third_state)."""
        self.trials += 1
        s = self.s
        settings = SettleSettings(dt=s.dt / divisor, t_min=s.horizon, t_max=(1 + extensions) * s.horizon,
                                  check=s.window / 2, window=s.window, sample_dt=s.sample_dt, tol=s.tol,
                                  maxit=s.maxit, start_time=0.0)
        c, _, _ = settle(self.fil, self.tau, q, settings, stop=self.stop, integrator=member)
        if c is None:
            raise EdgeStopped(f"stopped during trial {self.trials}")
        return c

    def between(self, qa, qb, x):
        return self.fil.perturb(qa, x * self.fil.difference(qb, qa))

    def distance(self, qa, qb):
        return float(np.abs(self.fil.difference(qb, qa)).max())

    def third_state(self, q, c, labels):
        """A trial from q that settled into a state c other than the two attractors (`labels`) and the
        edge's, run again with the time step halved and then quartered: a state that only the fixed
        step makes is no basin (at (pi/4, 1, 125.4) a rosette of 1.092 tau at dt = 2e-3 tau, one of
        0.544 tau at 1e-3, the whirl at 5e-4; accurate shooting finds no orbit near the first). The
        first finer run that ends in one of the attractors decides, else the finest's state."""
        for divisor in FINER_STEPS:
            finer = self.ending(q, divisor=divisor)
            self.say(f"  a trial ended in {c.label} (periods {np.round(c.periods, 5).tolist()} tau) with the time "
                     f"step dt, in {finer.label} with dt/{divisor}")
            if finer.label in labels:
                break
        return finer

    def refine(self, a, b, label_a, label_b):
        """Bisect until the members a, b (ending in label_a, label_b) are delta apart."""
        while self.distance(a.q, b.q) > self.s.delta:
            qm = self.between(a.q, b.q, 0.5)
            c = self.ending(qm)
            if c.label not in (label_a, label_b, "quasi-periodic", "other"):
                c = self.third_state(qm, c, (label_a, label_b))
            if c.label == label_a:
                a = self.member(qm)
            elif c.label == label_b:
                b = self.member(qm)
            elif c.label in ("quasi-periodic", "other"):
                raise OnEdge(qm, c)
            else:
                raise EdgeFailure(f"a trial between the two ends in a third state ({c.label}, periods {c.periods}), "
                                  f"also with the time step divided by {FINER_STEPS[-1]}: the segment crosses another "
                                  "basin; choose other end states")
        return a, b

    def lingering(self, edge, log, t0, report):
        """The rest of the edge trajectory from a trial that stays near the edge state."""
        c = edge.classification
        log.append({"t": t0, "lingering": c.label, "periods": c.periods, "trials": self.trials, "held": None})
        self.say(f"  at t = {t0:.2f} tau a trial stays {c.label} (periods {np.round(c.periods, 5).tolist()} tau) "
                 f"for {4 * self.s.horizon:g} tau without settling: it is on the edge; following it")
        _, seg = self.integrate(edge.q, self.s.total - t0, sample=True)
        report([(t0 + t, tip, q, Y) for t, tip, q, Y in (seg if t0 == 0 else seg[1:])], None)

    def track(self, qa, qb, report=lambda frames, progress: None, resume=None):
        """The edge trajectory, handed to `report(frames, progress)` segment by segment: frames are
        (t, tip, q, centres) samples, t in tau from the first refinement, and `progress` what `resume`
        continues from (None with a lingering trial's frames: that trial is followed to the end in one
        go). Returns the two attractors' classifications and the refinement log."""
        if resume is None:
            ca, cb = self.ending(qa), self.ending(qb)
            if ca.label == cb.label:
                raise EdgeFailure(f"both states end in the same state ({ca.label}): nothing to bisect")
            self.say(f"  a ends in {ca.label} (T = {ca.periods}), b in {cb.label} (T = {cb.periods})")
            log, t0 = [], 0.0
            a, b = self.member(qa), self.member(qb)
            report([], self.progress(t0, (ca, cb), log, a, b))
        else:
            (ca, cb), log, t0 = resume["ends"], resume["log"], resume["t"]
            self.trials = resume["trials"]
            a, b = self.restored(resume["a"]), self.restored(resume["b"])
            self.say(f"  resumed at edge t = {t0:.2f} tau ({self.trials} trials): a ends in {ca.label}, "
                     f"b in {cb.label}")
        while t0 < self.s.total - 1e-12:
            start = self.distance(a.q, b.q)
            try:
                a, b = self.refine(a, b, ca.label, cb.label)
            except OnEdge as edge:
                self.lingering(edge, log, t0, report)
                return (ca, cb), log
            log.append({"t": t0, "distance_before": start, "distance_after": self.distance(a.q, b.q),
                        "trials": self.trials})
            mid = self.between(a.q, b.q, 0.5)
            a, b, step = self.advance_pair(a, b, min(self.s.segment, self.s.total - t0))
            log[-1]["segment"] = step
            _, seg = self.integrate(mid, step, sample=True)
            frames = [(t0 + t, tip, q, Y) for t, tip, q, Y in (seg if t0 == 0 else seg[1:])]
            t0 += step
            report(frames, self.progress(t0, (ca, cb), log, a, b))
            self.say(f"  edge t = {t0:.2f} tau: pair {start:.1e} -> {log[-1]['distance_after']:.1e} rad apart "
                     f"after refinement, {self.trials} trials so far; tip = {np.round(frames[-1][1], 3)} a")
        # the pair may stay closer than delta for a while (separated along a neutral direction, the
        # phase): check that its two members, continued, still end apart, i.e. that the edge was held
        ends = (self.ending(a.q, member=a).label, self.ending(b.q, member=b).label)
        log.append({"t": t0, "final_endings": list(ends), "held": ends == (ca.label, cb.label),
                    "trials": self.trials})
        self.say(f"  at t = {t0:.2f} tau the pair ends in {ends[0]} and {ends[1]}: the edge was "
                 f"{'held' if log[-1]['held'] else 'LOST'}")
        return (ca, cb), log

    def advance_pair(self, a, b, step):
        """The refined pair advanced over `step` tau, or over half of it (and so on, `halvings` times at
        most) where the whole one parts it by more than `max_apart`: the midpoint of states that far apart
        is no state near the edge (at (pi/2, 1, 92) two members 9e-8 apart were 3 rad apart 0.5 tau later,
        and a trial from their midpoint could not take a first step). Returns (a, b, the step taken)."""
        saved = copy.deepcopy((a.state(), b.state()))
        for _ in range(self.s.halvings):
            a, b = self.advance(a, step), self.advance(b, step)
            if self.distance(a.q, b.q) <= self.s.max_apart:
                return a, b, step
            a, b = self.restored(saved[0]), self.restored(saved[1])
            step /= 2
        return self.advance(a, step), self.advance(b, step), step

    def progress(self, t0, ends, log, a, b):
        return {"t": t0, "ends": ends, "log": [dict(entry) for entry in log], "trials": self.trials,
                "a": a.state(), "b": b.state()}


def pack_progress(progress, dt):
    """A tracker's progress as a flat dict of arrays and scalars (a checkpoint; `n` counts the edge
    trajectory's time steps, so the trajectory frames after it can be dropped on resume)."""
    flat = {"n": int(round(progress["t"] / dt)), "t": progress["t"], "trials": progress["trials"],
            "ends": json.dumps([c.as_dict() for c in progress["ends"]]), "log": json.dumps(progress["log"])}
    for side in ("a", "b"):
        flat.update({f"{side}.{k}": v for k, v in progress[side].items()})
    return flat


def unpack_progress(flat):
    return {"t": float(flat["t"]), "trials": int(flat["trials"]), "log": json.loads(flat["log"]),
            "ends": tuple(Classification(**c) for c in json.loads(flat["ends"])),
            **{side: {k[2:]: v for k, v in flat.items() if k.startswith(side + ".")} for side in ("a", "b")}}
