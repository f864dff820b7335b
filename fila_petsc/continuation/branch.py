"""Follow one branch: the stepper (arclength.py), the spectrum at every point, and two events.

The located event (UnstableCount): the number of unstable eigenvalues (steady: Re > 0) or non-trivial
multipliers (|mu| > 1) changes between two points. The locator: bisection in arclength between them,
every trial point corrected and its spectrum recomputed, until the parameter bracket is below
`locate_tol`. The typing event (Fold): the tangent's parameter component changes sign. Classification at the
first point past it: an odd change of the count is a real crossing -> fold (the parameter turned back)
or branch point, for orbits at -1 period doubling; an even one is a complex pair -> Hopf (steady) or
torus (periodic); a branch point that the next step turns back is retyped a fold. A change of count is
reported but not located where the spectrum is not resolved (periodic: multipliers so large that the
finite-difference monodromy products leave the linear range); each point records whether it was.
"""
import dataclasses
from dataclasses import dataclass

import numpy as np

from ..spectra.floquet import split_trivial
from ..states.orbit import steady_collapse
from .arclength import Continuation, CorrectorFailure
from .branches import periodic_bifurcation, steady_bifurcation


def spectrum_with_margin(branch, point, nev):
    """Spectrum with enough eigenvalues that the last one is stable (so the unstable count is exact); an
    unresolved spectrum is not worth more eigenvalues."""
    n = nev
    ndof = branch.ndof
    while True:
        values, vectors = branch.spectrum(point, n)
        if branch.unstable(values, point) < len(values) - 2 or n >= ndof - 2 or not branch.resolved(values):
            return values, vectors
        n = min(2 * n, ndof - 2)


def beyond_step(lam_a, lam_b, bracket):
    """Whether a located bracket lies outside the parameter interval of the step [a, b]: the parameter
    went past b and came back within the step, a fold."""
    lo, hi = min(lam_a, lam_b), max(lam_a, lam_b)
    tol = 1e-9 * max(1.0, abs(hi))
    return any(x < lo - tol or x > hi + tol for x in bracket)


def reverses(lam_a, lam_b, lam_c):
    """Whether the parameter turns back at b over the steps a -> b -> c."""
    return (lam_c - lam_b) * (lam_b - lam_a) < 0


STOPPED_REASON = "stopped by signal"


@dataclass(frozen=True)
class BranchSettings:
    """How a branch is run: the parameter range [start, end] (widened to `bound` where set, NaN if not),
    arclength steps (ds, ds_min, ds_max; the parameter scaled by lam_scale), points, eigenvalues per point,
    and whether and how finely bifurcations are located (a bracket of locate_tol in the parameter)."""
    start: float
    end: float
    ds: float
    ds_min: float
    ds_max: float
    lam_scale: float = 1.0
    bound: float = float("nan")
    max_points: int = 200
    nev: int = 6
    detect: bool = True
    locate_tol: float = 1e-3
    resegment: bool = False       # periodic: the shooting segments chosen again from each point's growth


class UnstableCount:
    """The event located along a branch: the number of unstable eigenvalues (steady: Re > 0) or
    non-trivial multipliers (|mu| > 1) changes between two points."""

    def __init__(self, branch):
        self.branch = branch

    def value(self, point, values):
        return self.branch.unstable(values, point)


class Fold:
    """The event that types a located change: the parameter component of the tangent changes sign over
    the last step (the parameter turned back), or the located bracket lies beyond the step's ends."""

    @staticmethod
    def over_step(cont):
        return cont.secant()[-1] * cont.tangent[-1] < 0

    @staticmethod
    def within_step(lam_a, lam_b, bracket):
        return beyond_step(lam_a, lam_b, bracket)


def run_branch(branch, start, s, writer, say, stop=lambda: False, resumed=()):
    """Continue from `start` (a Start, or the resumed points) until the parameter leaves [lo, hi],
    max_points, a corrector failure, or a stop request. Returns the end reason."""
    first = start.point
    event = UnstableCount(branch)
    # a branch switched at a branch point starts at a state somewhere in the located bracket
    birth = start.bracket or (first.lam, first.lam)
    lo, hi = sorted((s.start, s.end))
    lo, hi = min(lo, birth[0]), max(hi, birth[1])
    if np.isfinite(s.bound):
        lo, hi = min(lo, s.bound), max(hi, s.bound)
    problem = branch.problem
    cont = Continuation(problem, start, np.sign(s.end - s.start), s.ds, s.ds_min, s.ds_max, s.lam_scale)
    name = problem.param
    if resumed:
        # one stored point: start again from the start, which carries the first step's tangent
        cont.points = [dataclasses.replace(p) for p in resumed[-2:]] if len(resumed) > 1 else [first]
        last = resumed[-1]
        if len(resumed) > 1:
            if s.resegment and last.T is not None:
                resume_segments(branch, cont, say)
            cont.ds = cont.next_ds(last.ds, last.newton)
        n_prev = last.n_unstable
        resolved_prev = last.spectrum_resolved in (None, True)       # None: a file from before the record
        values_prev = last.eigenvalues
        count = len(resumed)
        say(f"  resuming at point {count} ({name} = {last.lam:.6g})")
        if count > 3 and not lo <= last.lam <= hi:
            return f"left [{lo:g}, {hi:g}]"      # stopped after its last point, before the file was complete
    else:
        values, _ = spectrum_with_margin(branch, first, s.nev)
        values_prev = values
        n_prev = event.value(first, values)
        first.n_unstable = n_prev
        resolved_prev = branch.resolved(values)
        first.eigenvalues, first.spectrum_resolved = values, resolved_prev
        first.measures = branch.measures(first)
        writer.add_point(first)
        count = 1
        say(f"  point 0: {name} = {first.lam:.6g}, unstable {n_prev}")
    pending_fold = None
    while True:
        if stop():
            return STOPPED_REASON
        if count >= s.max_points:
            return f"max points ({s.max_points})"
        try:
            point = cont.step()
        except CorrectorFailure as err:
            why = "" if resolved_prev else ("; the last point's multipliers are unresolved: an orbit this unstable "
                                            "defeats single shooting (docs/continuation.md)")
            return f"corrector failed: {err}{why}"
        point.measures = branch.measures(point)
        # a corrector that walked onto the steady state (which every period closes) found no orbit
        collapse = "excursion" in point.measures and steady_collapse(point.measures["excursion"],
                                                                     branch.problem.accuracy.target)
        if collapse:
            return f"corrector failed: {collapse}, at {name} = {point.lam:.6g}"
        values, vectors = spectrum_with_margin(branch, point, s.nev)
        n = event.value(point, values)
        point.n_unstable = n
        # a branch born at a bifurcation changes count on its first step (Hopf: on the trivial orbit, whose
        # unit multipliers say nothing) and, off a branch point, while within its bracket (the critical
        # eigenvalue sits at the boundary there)
        born_at_bifurcation = start.born_at_bifurcation and (count == 1 or birth[0] <= point.lam <= birth[1])
        resolved = branch.resolved(values)
        if pending_fold is not None:
            k, (lam_a, lam_b) = pending_fold
            if reverses(lam_a, lam_b, point.lam):
                writer.retype_special(k, "fold", branch.crossing_error("fold", state=None, mu=None, lo=None, hi=None))
                say(f"  ** special point {k} is a fold: the parameter turns back just past it")
            pending_fold = None
        if n != n_prev and s.detect and not born_at_bifurcation:
            if resolved and resolved_prev:
                k, kind = locate(branch, cont, event, n_prev, n, s, writer, say, values_prev, values)
                if kind == "branch point":     # a fold whose crossing the discretisation puts just before the turn
                    pending_fold = (k, (cont.points[-2].lam, point.lam))
            else:
                say(f"  unstable {n_prev} -> {n} not located: the multipliers are not resolved (|mu| up to "
                    f"{np.max(np.abs(values)) if len(values) else float('nan'):.3g}; see docs/continuation.md)")
        point.eigenvalues, point.spectrum_resolved = values, resolved
        writer.add_point(point)
        count += 1
        T = f", T = {point.T:.6f} tau" if point.T is not None else ""
        say(f"  point {count - 1}: {name} = {point.lam:.6g}{T}, unstable {n}, ds = {point.ds:.3g}, "
            f"Newton {point.newton}")
        if s.resegment:
            resegment_at(branch, cont, values, say)
        n_prev, resolved_prev, values_prev = n, resolved, values
        # off a branch point the parameter first moves by O(ds^2), either way: the range applies later
        leaving_bifurcation = (count <= 3 and start.born_at_bifurcation
                               and abs(point.lam - first.lam) < 0.05 * (hi - lo))
        if not lo <= point.lam <= hi and not leaving_bifurcation:
            return f"left [{lo:g}, {hi:g}]"


def resegment_at(branch, cont, values, say):
    """Shoot over the segments that a point's growth asks (PeriodicBranch.segments_for_growth): more
    where a segment's perturbations would grow past SEGMENT_GROWTH, fewer once half as many would do (not
    fewer than the ranks that share them). The last two points get stations for the new segments, so
    that the next step's secant is in their unknowns."""
    problem = branch.problem
    current, ranks = problem.segments, problem.comm.Get_size() if problem.comm is not None else 1
    wanted = branch.segments_for_growth(values)
    if len(cont.points) < 2 or not (wanted > current or ranks <= wanted <= current // 2):
        return
    growth = float(np.max(np.abs(values)))
    branch.resegment(wanted)
    cont.problem = branch.problem
    cont.points[-2:] = [branch.problem.with_stations(dataclasses.replace(p, stations=None)) for p in cont.points[-2:]]
    say(f"  the orbit grows perturbations by {growth:.3g} per period: {wanted} shooting segment(s) from here "
        f"(were {current})")


def segment_count(point):
    return 1 if point.stations is None else len(point.stations)


def resume_segments(branch, cont, say):
    """A resumed branch's last two points (cont.points) as its run held them for its next step: on the
    segments of the last point, chosen again from its stored multipliers as the run did once it had
    stored it (resegment_at), so that a run stopped just after a change of segments steps on the new
    ones. A point on those segments keeps its stored stations (the corrector's: ones computed again from
    its state differ by the corrector's residual, and so would every later point); one on others gets
    them from its state, as resegment_at gave them."""
    stored = segment_count(cont.points[-1])
    if stored != branch.problem.segments:
        branch.resegment(stored)
    problem = cont.problem = branch.problem
    cont.points = [p if segment_count(p) == problem.segments else
                   problem.with_stations(dataclasses.replace(p, stations=None)) for p in cont.points]
    resegment_at(branch, cont, cont.points[-1].eigenvalues, say)


def locate(branch, cont, event, n_before, n_after, s, writer, say, values_a, values_b):
    """Bisection in arclength between the last two points (their spectra values_a, values_b), until
    the event's value changes within a parameter bracket of locate_tol; types it (the fold event),
    estimates the time-step error of its parameter (branch.crossing_error, from the bracket's ends),
    stores the special point and returns its index and type. A step over several crossings (the count past
    the located one is not yet the step's end's: near-degenerate modes, as a pair's) has each located in
    turn over the rest of the step; the last is returned."""
    a, b = cont.points[-2], cont.points[-1]
    turned_back = Fold.over_step(cont)
    lo, low_end = 0.0, (a, values_a)
    for _ in range(len(values_b) + 1):
        k, kind, lo, low_end, n_before = _locate_one(branch, cont, event, n_before, n_after, s, writer, say, lo,
                                                     low_end, (b, values_b), turned_back)
        if n_before == n_after or lo >= 1.0:
            break
    return k, kind


def _locate_one(branch, cont, event, n_before, n_after, s, writer, say, lo, low_end, high_end, turned_back):
    """The first change of the event's value from n_before past arclength fraction lo of the step (where
    its state and spectrum are `low_end`), to the step's end `high_end`: stored, and returned as (index,
    type, the bracket's upper fraction, its end, the value there)."""
    a, b = cont.points[-2], cont.points[-1]
    hi = 1.0
    lam_lo, lam_hi = low_end[0].lam, b.lam
    ends = [low_end, high_end]  # the bracket's ends, (point, spectrum) each
    best = (b, None)
    for _ in range(60):
        if abs(lam_hi - lam_lo) <= s.locate_tol:
            break
        mid = 0.5 * (lo + hi)
        try:
            p = cont.corrected_at(mid)
        except CorrectorFailure:
            break
        values, vectors = spectrum_with_margin(branch, p, s.nev)
        if event.value(p, values) == n_before:
            lo, lam_lo, ends[0] = mid, p.lam, (p, values)
        else:
            hi, lam_hi, ends[1] = mid, p.lam, (p, values)
            best = (p, (values, vectors))
    p, spec = best
    if spec is None:
        spec = spectrum_with_margin(branch, p, s.nev)
    values, vectors = spec
    n_hi = n_after if p is b else event.value(p, values)
    # ... or within it: the crossing lies beyond both ends of the step in the parameter
    turned_back = turned_back or Fold.within_step(a.lam, b.lam, (lam_lo, lam_hi))
    kind, k = branch.bifurcation_type(values, p, turned_back, n_hi - n_before)
    estimate = branch.crossing_error(kind, p, complex(values[k]), *ends)
    lam = 0.5 * (lam_lo + lam_hi)              # stored with the state p, which is at its own p.lam
    writer.add_special(kind, p, lam, values, vectors[:, k], n_before, n_hi, [lam_lo, lam_hi], estimate)
    error = ""
    if estimate and "lam_error_estimate" in estimate:
        error = (f", time-step error estimate {estimate['lam_error_estimate']:.2g}"
                 f"{'' if estimate['lam_error_asymptotic'] else ' (not asymptotic: the shift itself)'}")
    say(f"  ** {kind} at {branch.problem.param} = {lam:.6f} (bracket [{lam_lo:.6f}, {lam_hi:.6f}]{error}), "
        f"eigenvalue {complex(values[k]):.6f}, unstable {n_before} -> {n_hi}")
    return writer.special_count - 1, kind, hi, ends[1], n_hi


def reclassify(meta, pts, special):
    """A stored special point's type by the current rules, from its file's points (read_branch): the
    parameter turned back if the step into the point past it reverses the step before or is reversed
    by the step after, or if the bracket lies beyond that step. Files written before a rule changed
    are reported by it."""
    i = min(int(special["after_point"]), len(pts) - 1)
    lam = [p.lam for p in pts[max(i - 2, 0):i + 2]]
    turned_back = (any(reverses(*abc) for abc in zip(lam, lam[1:], lam[2:]))
                   or beyond_step(pts[i - 1].lam, pts[i].lam, special["lam_bracket"]))
    return stored_bifurcation(meta, pts, special, turned_back)[0]


def stored_bifurcation(meta, pts, special, turned_back):
    """(type, index of the eigenvalue or non-trivial multiplier that crossed) of a stored special point
    of a branch file (read_branch), by the rules a run types them with."""
    i = min(int(special["after_point"]), len(pts) - 1)
    change = int(special["n_after"]) - int(special["n_before"])
    values = special["eigenvalues"]
    if meta["branch"] == "steady":
        return steady_bifurcation(values, turned_back, change)
    nontrivial = split_trivial(values, int(pts[i].measures.get("n_trivial", 1)), special.get("trivial_multipliers"))[1]
    return periodic_bifurcation(values, nontrivial, turned_back, change)
