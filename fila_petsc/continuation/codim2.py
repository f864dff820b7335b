"""Follow a located special point of a branch in two parameters: its curve in the (lam, lam2) plane.

A curve point is the special point at (lam, lam2): a state of the branch whose critical eigenvalue
(steady: the one that crossed Re = 0) or non-trivial Floquet multiplier (periodic: |mu| = 1, mu = 1,
mu = -1) sits on its boundary, g = 0 (g: Re lambda, or CROSSING[kind](mu)). Chosen over a minimally
augmented system because one mechanism then serves every kind of steady and periodic point, with the
spectra, symmetry handling and time-step error estimates the branches already have; its cost is a
few states and spectra per curve point (measured in docs/continuation.md). A fold, whose critical
multiplier meets 1 where the parameter turns, is relocated instead as the extremum of the free
parameter along the branch (FoldCurve).

A step: along the secant of the last two curve points in the scaled plane (lam / scale, lam2 /
scale2) by ds; the coordinate that moves most along the secant is held at its predicted value and the
other found by the secant method on g (its first step from the last curve point's slope), each trial's
state solved from the nearest one at hand and the critical mode tracked by its vector (the one most
nearly parallel to the last; among the non-trivial multipliers: symmetries' unit multipliers are told
by their vectors). Holding
whichever coordinate moves most lets the curve pass where it turns in either parameter. Step control
as for branches (x1.5 after an easy relocation, x0.5 after a hard one or a predictor error over ds/2,
halved and retried after a failure down to ds_min).

Codimension-two points on the curve (`add_special`):
- where the curve turns in lam2: two special points of the branch meet there and vanish as lam2
  passes it (two pitchforks colliding); the vertex of the parabola lam2(lam) through the three curve
  points about the turn, its error the vertex's shift with the cubic through four;
- on a Hopf or torus curve, where the critical pair meets the real axis (omega -> 0: Bogdanov-Takens;
  arg mu -> 0: 1:1 resonance), at which the curve ends: extrapolated where it ends from the last
  points' omega^2 or 1 - cos(arg mu) (linear in lam2 near such a point), its error the shift between
  the linear and quadratic extrapolations;
- where a second eigenvalue or multiplier crosses its boundary (fold-flip, double Hopf, ...: the
  count of unstable values besides the critical ones changes between two curve points): located by
  regula falsi on the second value's crossing function along the curve, each trial a curve point
  relocated at a held value between them (`locate_second`); the curve goes on.
"""
import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.params import ParameterError
from ..problems.point import CurvePoint, Point
from ..solvers.newton import SolveFailure
from ..states.orbit import solve_orbit
from ..states.steady import solve_steady
from .arclength import CorrectorFailure, correct
from .branch import STOPPED_REASON
from .branches import CROSSING

FOLLOWED = ("hopf", "branch point", "torus", "period doubling", "symmetry breaking", "fold")
MEET = {"fold": "folds meet", "hopf": "Hopf points meet", "branch point": "branch points meet", "torus": "tori meet",
        "period doubling": "period doublings meet", "symmetry breaking": "symmetry-breaking points meet"}
REAL_AXIS = {"hopf": "Bogdanov-Takens", "torus": "1:1 resonance"}
# a second value crossing on a curve of `kind`: how it crosses (SECOND_CROSSING) -> the point's usual name
SECOND_NAMES = {("hopf", "hopf"): "double Hopf", ("hopf", "zero"): "fold-Hopf", ("fold", "hopf"): "fold-Hopf",
                ("branch point", "hopf"): "fold-Hopf", ("fold", "-1"): "fold-flip", ("fold", "torus"): "fold-torus",
                ("torus", "+1"): "fold-torus", ("torus", "-1"): "flip-torus", ("torus", "torus"): "double torus",
                ("period doubling", "torus"): "flip-torus", ("period doubling", "+1"): "fold-flip",
                ("period doubling", "-1"): "double flip"}
SECOND_CROSSING = {"hopf": lambda v: v.real, "zero": lambda v: v.real, "torus": lambda mu: abs(mu) - 1.0,
                   "+1": lambda mu: mu.real - 1.0, "-1": lambda mu: mu.real + 1.0}
# the attributes of a codimension-two point besides its lam (add_codim2)
CODIM2_KEYS = ("lam2", "lam_fit_error", "lam2_fit_error", "time_step_error", "time_step_error_param")
SMALL_ANGLE = np.radians(3.0)       # a torus pair this near the real axis: its end is extrapolated
REAL = 1e-4                         # relative imaginary part within which a value counts as real
CONJUGATE = 1e-6                    # relative distance within which a value is the critical one's conjugate
MIN_OVERLAP = 0.5                   # of the tracked vector with its predecessor: below it the mode is lost
MAX_SECANT = 10                     # trial states per relocation


class RelocationFailure(RuntimeError):
    """A relocation that did not converge, or whose critical value changed its kind (a real multiplier
    left the real axis, a complex pair reached it): retried at smaller steps; at ds_min it ends the curve."""


# what ends one relocation: no convergence, a state that cannot be solved, a trial outside the model's
# range (a wild secant step), a time-T map that fails
RELOCATION_FAILURES = (RelocationFailure, SolveFailure, ParameterError, ArithmeticError)
NEAR_REAL_AXIS = "the critical pair is near the real axis"      # a torus curve's end (end_reached)


@dataclass(frozen=True)
class CurveSettings:
    """The second parameter's range [start, end] (widened to `bound` where set: a curve that turns may
    come back past its start), steps in the scaled plane, the scales (parameter units per unit of
    arclength), points, and the relocation tolerance (in the first parameter's units; the second's in
    proportion to its scale)."""
    start: float
    end: float
    ds: float
    ds_min: float
    ds_max: float
    scale: float
    scale2: float
    max_points: int = 200
    tol: float = 1e-4
    bound: float = float("nan")


@dataclass(eq=False)
class _Trial:
    """A trial state of a relocation: the free coordinate x, the state there (a Point), its spectrum
    `values`, the crossing function g and the critical value and its vector; a fold's trial its
    coordinate sigma along the null direction, and the located fold's fit error and first trials'
    spacing (FoldCurve)."""
    x: float
    point: Point
    values: np.ndarray = None
    g: float = None
    critical: complex = None
    vector: np.ndarray = None
    sigma: float = None
    fit_error: float = None
    fold_step: float = None


class Curve:
    """The special point `kind` of the branches that `make(params, param)` builds (a SteadyBranch or
    PeriodicBranch continued in `param` at model parameters `params`), followed in (param, param2)."""
    FEWEST_TRIALS = 2                     # of a relocation: the prediction and one secant step

    def __init__(self, make, params, param, param2, kind, nev, scales=(1.0, 1.0)):
        """scales: each parameter's units per unit of the scaled plane (CurveSettings.scale, scale2)."""
        self.make, self.params, self.names, self.kind, self.nev = make, params, (param, param2), kind, nev
        self.scales = scales
        self._last = (None, None)         # (key, branch): a relocation holds one coordinate at one value

    def branch(self, free, fixed_value):
        """The branch continued in coordinate `free` (0: param, 1: param2) with the other held."""
        key = (free, fixed_value)
        if self._last[0] != key:
            self._last = (key, self.make(self.params.with_(**{self.names[1 - free]: fixed_value}), self.names[free]))
        return self._last[1]

    def crossing(self, branch, point, values, vectors, previous):
        """(g, critical value, its vector): among the eigenvalues or non-trivial multipliers, the one
        whose vector is most nearly parallel to the previous critical vector (where two modes' values
        come close, as the in-plane and off-plane Hopf pairs do near kappa0 = 0, the value alone would
        jump between them), or without one the value nearest the previous."""
        value, vector = previous
        values = np.asarray(values)
        candidates = np.arange(len(values))
        if branch.problem.kind == "periodic":
            trivial = point.trivial or []
            candidates = np.array([k for k in candidates if k not in trivial], dtype=int)
        complex_pair = self.kind in ("hopf", "torus")
        if complex_pair:                  # of a complex pair, the member on the same side (not its conjugate)
            candidates = candidates[values[candidates].imag * np.sign(value.imag or 1.0) >
                                    REAL * np.maximum(1.0, np.abs(values[candidates]))]
            if not len(candidates):
                raise RelocationFailure(f"no complex {'eigenvalue' if self.kind == 'hopf' else 'multiplier'} is "
                                      f"left beside the real ones: the critical pair (last {value:.5f}) reached "
                                      "the real axis")
        if vector is not None and len(vector) == vectors.shape[0]:
            overlap = [abs(np.vdot(vector, vectors[:, k])) / max(np.linalg.norm(vectors[:, k]), 1e-300)
                       for k in candidates]
            if max(overlap) < MIN_OVERLAP:
                raise RelocationFailure(f"no computed mode is near the critical one (best overlap {max(overlap):.2f}): "
                                        "raise -cont_nev")
            k = candidates[int(np.argmax(overlap))]
        else:
            k = candidates[int(np.argmin(np.abs(values[candidates] - value)))]
        c = complex(values[k])
        if not complex_pair and abs(c.imag) > REAL * max(1.0, abs(c)):
            raise RelocationFailure(f"the critical multiplier {c:.5f} left the real axis (it met another real "
                                  f"one: the curve of this {self.kind} ends near here)")
        v = vectors[:, k] / np.linalg.norm(vectors[:, k])
        g = c.real if branch.problem.kind == "steady" else CROSSING[self.kind](c)
        return g, c, v

    def others(self, branch, point, values, critical):
        """The eigenvalues or non-trivial multipliers of `values` (the point's spectrum) besides the critical
        value and its conjugate where that is among them (a Hopf or torus pair; of a fold's Jordan pair at 1,
        which the differences split into 1 +- i eps, the other member may have been taken as the time
        shift's multiplier instead)."""
        values = np.asarray(values, dtype=complex)
        rest = list(branch.nontrivial(values, point) if branch.problem.kind == "periodic" else values)
        c = complex(critical)
        if rest:
            rest.pop(int(np.argmin(np.abs(np.array(rest) - c))))
        if rest and abs(c.imag) > REAL * max(1.0, abs(c)):
            k = int(np.argmin(np.abs(np.array(rest) - c.conjugate())))
            if abs(rest[k] - c.conjugate()) <= CONJUGATE * max(1.0, abs(c)):
                rest.pop(k)
        return np.array(rest, dtype=complex)

    def unstable_others(self, branch, point, values, critical):
        """How many of `others` are unstable: where it changes along the curve a second value crosses
        (locate_second)."""
        return count_unstable(self.others(branch, point, values, critical), branch.problem.kind == "periodic")

    def evaluate(self, free, fixed_value, x, guess, previous):
        """The state at free coordinate x (the other at fixed_value) from `guess`, its spectrum and
        crossing (previous: the last critical value and vector): a _Trial."""
        branch = self.branch(free, fixed_value)
        pb = branch.problem
        if pb.kind == "steady":
            q, _ = solve_steady(pb, guess.q, x)
            point = Point(q, None, float(x))
        else:
            point, _ = solve_orbit(pb, guess.q, guess.T, lam=x, stations=guess.stations, guess_is_orbit=True)
        values, vectors = branch.spectrum(point, self.nev)
        g, c, v = self.crossing(branch, point, values, vectors, previous)
        return _Trial(float(x), point, values, float(g), c, v)

    def relocate(self, free, fixed_value, x0, guess, previous, slope, tol, window):
        """The free coordinate where g = 0, by the secant method from x0 (first step by `slope`, dg/dx,
        if known); trials farther than `window` from x0 fail. Returns (the last trial, the one before, trials)."""
        trials = [self.evaluate(free, fixed_value, x0, guess, previous)]
        if slope is None or not np.isfinite(slope) or slope == 0:
            x1 = x0 + 0.1 * window
        else:
            x1 = x0 - trials[0].g / slope
        for _ in range(MAX_SECANT - 1):
            if abs(x1 - x0) > window:
                raise RelocationFailure(f"the {self.kind} moved beyond {window:.3g} in {self.names[free]} from its "
                                        f"prediction {x0:.6g} (trial {x1:.6g})")
            near = min(trials, key=lambda t: abs(t.x - x1))
            trials.append(self.evaluate(free, fixed_value, x1, near.point, (trials[-1].critical, trials[-1].vector)))
            a, b = trials[-2], trials[-1]
            if b.g == a.g:
                raise RelocationFailure(f"the crossing function does not change between {a.x:.6g} and {b.x:.6g}")
            step = -b.g * (b.x - a.x) / (b.g - a.g)
            # converged when the next secant step is within tol: g itself is then that small times the
            # slope (a test on the last step alone accepts a point where g is steep, near where a pair meets)
            if abs(step) <= tol:
                return b, a, len(trials)
            x1 = b.x + step
        raise RelocationFailure(f"no convergence in {MAX_SECANT} trials (last step {abs(x1 - trials[-1].x):.2g} "
                                f"in {self.names[free]})")

    def first_direction(self, point, s):
        """The curve's unit tangent at its first point, toward s.end, in the scaled plane: from dg/dlam (the
        relocation's last secant) and dg/dlam2 by one more state at lam2 moved by a tenth of a step."""
        sign = np.sign(s.end - point.lam2) or 1.0
        d2 = 0.1 * s.ds * s.scale2 * sign
        trial = self.evaluate(1, point.lam, point.lam2 + d2, point, (point.critical, point.vector))
        dlam = -(trial.g - point.crossing) / d2 / point.slope          # along the curve dg = 0
        t = np.array([dlam / s.scale, 1.0 / s.scale2]) * sign
        return t / np.linalg.norm(t)

    def relocation(self, branch, b, a):
        """What a curve point records of its relocation (b its last trial, a the one before), as fields of
        its CurvePoint: the critical value, the secant slope dg/dx, g and the tolerance it means in x, the
        time-step error estimate."""
        c = complex(b.critical)
        slope = (b.g - a.g) / (b.x - a.x)
        out = {"critical": c, "slope": slope, "crossing": b.g, "crossing_tolerance": abs(b.g / slope)}
        if branch.problem.kind == "periodic":
            estimate = branch.crossing_error(self.kind, b.point, c, (a.point, a.values), (b.point, b.values)) or {}
            if "lam_error_estimate" in estimate:
                out["crossing_error_estimate"] = float(estimate["lam_error_estimate"])
                out["crossing_error_asymptotic"] = bool(estimate["lam_error_asymptotic"])
            elif "lam_error_note" in estimate:
                out["crossing_error_note"] = estimate["lam_error_note"]
        return out


class FoldCurve(Curve):
    """A fold (the branch turns in its free parameter) followed in two parameters. Its critical value
    crosses where the parameter turns, so it cannot be relocated at a held parameter value as the
    others are; instead the branch at the held one is parameterised by sigma, its state's coordinate along
    the fold's null direction d (the branch's tangent at the fold; T and the parameter left out), each
    trial a state solved with the parameter free on d . u = sigma (the arclength corrector's bordered
    system, regular at a fold), and the fold is the extremum of the free parameter over sigma: successive
    parabolas through three trials (from sigma = -h, 0, h about the last fold), converged when the
    parameter at a parabola's vertex is within the tolerance of the vertex's. Its new d is the secant of
    the two trials farthest apart. A curve point carries d as its vector and h as fold_step."""
    FEWEST_TRIALS = 4                     # three about the last fold and one at their parabola's vertex

    def relocate(self, free, fixed_value, x0, guess, previous, slope, tol, window):
        branch = self.branch(free, fixed_value)
        pb = branch.problem
        scale = self.scales[free]
        base = dataclasses.replace(guess, lam=guess.lam if free == 0 else guess.lam2)
        if base.vector is None:       # the start: from its branch
            base.vector, base.fold_step = self.null_direction(pb, base, *guess.neighbours)
        d, h = np.asarray(base.vector), float(base.fold_step)
        border = np.append(d, 0.0)
        trials = []

        def solve(sigma):
            X_pred = np.append(pb.unknowns(base) + sigma * d, x0 / scale)
            try:
                X, _ = correct(pb, base, X_pred, border, scale)
            except CorrectorFailure as err:
                raise RelocationFailure(f"the branch at sigma = {sigma:.3g} in {self.names[free]}: {err}") from None
            lam = X[-1] * scale
            trials.append(_Trial(float(lam), pb.point_from(base, X[:-1], lam), sigma=sigma))
            return trials[-1]

        kept = [solve(sigma) for sigma in (-h, 0.0, h)]
        for _ in range(MAX_SECANT - 3):
            sigma, x_vertex = parabola_vertex([t.sigma for t in kept], [t.x for t in kept])
            if not np.isfinite(sigma) or abs(sigma) > 10 * h:
                raise RelocationFailure(f"{self.names[free]} has no extremum near the last fold over sigma "
                                        "(trials " + ", ".join(f"{t.x:.6g}" for t in kept) + ")")
            new = solve(sigma)
            if abs(new.x - x0) > window:
                raise RelocationFailure(f"the fold moved beyond {window:.3g} in {self.names[free]} from its "
                                        f"prediction {x0:.6g} (trial {new.x:.6g})")
            fit_error = abs(new.x - x_vertex)
            if fit_error <= tol:
                return self.finish(branch, new, kept, fit_error, h), None, len(trials)
            kept = sorted(kept, key=lambda t: abs(t.sigma - sigma))[:2] + [new]
        raise RelocationFailure(f"no extremum of {self.names[free]} within tolerance in {MAX_SECANT} trials")

    def finish(self, branch, fold, kept, fit_error, h):
        """The _Trial of a located fold: its spectrum, the critical value (the non-trivial multiplier
        nearest 1, or the eigenvalue nearest 0), the null direction in its own chart."""
        pb = branch.problem
        point = fold.point
        values, _ = branch.spectrum(point, self.nev)
        if pb.kind == "periodic":
            near = branch.nontrivial(values, point)
            critical = complex(near[np.argmin(np.abs(near - 1.0))]) if len(near) else complex("nan")
        else:
            critical = complex(values[np.argmin(np.abs(values))])
        lo, hi = min(kept, key=lambda t: t.sigma), max(kept, key=lambda t: t.sigma)
        d = pb.chart(hi.point, point) - pb.chart(lo.point, point)
        d = np.where(pb.in_norm, d, 0.0)
        return _Trial(fold.x, point, values, critical=critical, vector=d / np.linalg.norm(d), fit_error=fit_error,
                      fold_step=h)

    @staticmethod
    def null_direction(pb, state, before, after):
        """(the fold's null direction, the first trials' spacing h) from the branch points on either side
        of the one where the parameter turns: their secant in the chart about it, and a quarter of its
        length (half a step)."""
        d = pb.chart(after, state) - pb.chart(before, state)
        d = np.where(pb.in_norm, d, 0.0)
        length = float(np.linalg.norm(d))
        return d / length, 0.25 * length

    def first_direction(self, point, s):
        """The curve's unit tangent at its first point toward s.end: the fold relocated once more at lam2
        moved by a tenth of a step."""
        sign = np.sign(s.end - point.lam2) or 1.0
        d2 = 0.1 * s.ds * s.scale2 * sign
        trial, _, _ = self.relocate(0, point.lam2 + d2, point.lam, point, None, None, s.tol,
                                    window=20 * s.ds * s.scale)       # a fold may move steeply with lam2
        t = np.array([(trial.x - point.lam) / s.scale, d2 / s.scale2])
        return t / np.linalg.norm(t)

    def relocation(self, branch, b, a):
        return {"critical": complex(b.critical), "fold_fit_error": b.fit_error, "fold_step": b.fold_step,
                "crossing_error_note": "a fold: its time-step error from the same curve on a finer map"}


def parabola_vertex(x, y):
    """(x, y) of the vertex of the parabola through three points; NaN where they are collinear."""
    a, b, c = np.polyfit(x, y, 2)
    if a == 0 or not np.isfinite(a):
        return float("nan"), float("nan")
    xv = -b / (2 * a)
    return float(xv), float(np.polyval((a, b, c), xv))


def make_curve(make, params, param, param2, kind, nev, scales=(1.0, 1.0)):
    """The Curve (or FoldCurve) that follows a special point of kind `kind`."""
    return (FoldCurve if kind == "fold" else Curve)(make, params, param, param2, kind, nev, scales)


def fold_start(pts, after, lam2, critical):
    """The start of a fold's curve at lam2 (its critical value `critical`) from its branch's points
    (read_branch; the fold located after point `after`): the point where the parameter turns (the one
    about the located fold whose neighbours lie on the same side of it in the parameter) and those
    neighbours, whose secant is the null direction (FoldCurve.null_direction). The located state is
    where the noisy multiplier pair's modulus crossed 1, not the turn itself (3e-4 below it in f on the
    elliptical whirl at beta = 1.3)."""
    lam = [p.lam for p in pts]
    turns = [k for k in range(max(after - 2, 1), min(after + 2, len(pts) - 1))
             if (lam[k] - lam[k - 1]) * (lam[k + 1] - lam[k]) < 0]
    k = min(turns, key=lambda k: abs(k - after)) if turns else min(max(after, 1), len(pts) - 2)
    base = pts[k]
    return CurvePoint(base.q, base.T, base.lam, stations=base.stations, lam2=lam2, critical=critical,
                      neighbours=(pts[k - 1], pts[k + 1]))


def curve_coordinates(point):
    return np.array([point.lam, point.lam2])


def turn_vertex(points):
    """(lam, lam2, (error of lam, error of lam2)) of the curve's turn in lam2 from its last three or
    four points (lam2 as a polynomial in lam: the parabola's vertex, the errors its shifts to the
    cubic's extremum; NaN with three points)."""
    lam = np.array([p.lam for p in points])
    lam2 = np.array([p.lam2 for p in points])
    parabola = np.polyfit(lam[-3:], lam2[-3:], 2)
    x = -parabola[1] / (2 * parabola[0])
    vertex = (x, float(np.polyval(parabola, x)))
    unknown = (float("nan"), float("nan"))
    if len(points) < 4:
        return (*vertex, unknown)
    cubic = np.polyfit(lam[-4:], lam2[-4:], 3)
    roots = np.roots(np.polyder(cubic))
    roots = roots[np.isreal(roots)].real
    if not len(roots):
        return (*vertex, unknown)
    xc = roots[np.argmin(np.abs(roots - x))]
    return (*vertex, (abs(xc - vertex[0]), abs(float(np.polyval(cubic, xc)) - vertex[1])))


def real_axis_measure(kind, c):
    """omega^2 (Hopf) or 1 - cos(arg mu) (torus): zero where the critical pair meets the real axis."""
    c = complex(c)
    return c.imag ** 2 if kind == "hopf" else 1.0 - np.cos(np.angle(c))


def real_axis_end(kind, points):
    """(lam, lam2, (error of lam, error of lam2)) where the measure (real_axis_measure) of the curve's
    last points reaches 0: lam2 by linear and quadratic extrapolation (their difference the error),
    lam from the curve's own extrapolation to it (its error that of lam2 times the curve's slope)."""
    lam = np.array([p.lam for p in points])
    lam2 = np.array([p.lam2 for p in points])
    m = np.array([real_axis_measure(kind, p.critical) for p in points])
    lin = np.polyfit(m[-2:], lam2[-2:], 1)
    at = float(np.polyval(lin, 0.0))
    error = float("nan")
    if len(points) >= 3:
        quad = float(np.polyval(np.polyfit(m[-3:], lam2[-3:], 2), 0.0))
        error = abs(quad - at)
    deg = min(2, len(points) - 1)
    fit = np.polyfit(lam2[-deg - 1:], lam[-deg - 1:], deg)
    lam_at = float(np.polyval(fit, at))
    return lam_at, at, (abs(float(np.polyval(np.polyder(fit), at))) * error, error)


def follow_curve(curve, start, s, writer, say, stop=lambda: False, resumed=()):
    """Follow the curve from `start` (a CurvePoint: the located special point's state, lam, lam2 and
    critical value; its vector, or a fold's neighbours) toward lam2 =
    s.end until the range, max_points, a relocation failure at ds_min, the critical pair reaching the
    real axis, or a stop request. Returns the end reason."""
    names = curve.names
    lo, hi = sorted((s.start, s.end))
    if np.isfinite(s.bound):
        lo, hi = min(lo, s.bound), max(hi, s.bound)
    scales = np.array([s.scale, s.scale2])
    pts = [dataclasses.replace(p) for p in resumed]
    ds = s.ds
    if not pts:
        # the stored special point is a bisection bracket's midpoint: relocate it at its own lam2 first
        try:
            b, a, n = curve.relocate(0, start.lam2, start.lam, start, (start.critical, start.vector),
                                     None, s.tol, window=max(20 * s.tol, 0.05 * s.scale))
        except RELOCATION_FAILURES as err:
            return f"the start could not be relocated: {err}"
        point = record(curve, 0, start.lam2, b, a, n, 0.0, writer)
        pts.append(point)
        say(f"  point 0: {names[0]} = {point.lam:.6f}, {names[1]} = {point.lam2:.6g} ({n} trials)")
    else:
        ds = next_ds(pts[-1].ds, pts[-1].newton - curve.FEWEST_TRIALS, s) if len(pts) > 1 else s.ds
        say(f"  resuming at curve point {len(pts)} ({names[1]} = {pts[-1].lam2:.6g})")
        ended = end_reached(curve, pts[-1], s, names, lo, hi) if len(pts) > 1 else None
        if ended:                         # killed after its last point, before the file was complete
            return ended
    while True:
        if stop():
            return STOPPED_REASON
        if len(pts) >= s.max_points:
            return f"max points ({s.max_points})"
        last = pts[-1]
        if len(pts) == 1:
            try:
                direction = curve.first_direction(last, s)
            except RELOCATION_FAILURES as err:
                return f"no first step: {err}"
        else:
            d = (curve_coordinates(last) - curve_coordinates(pts[-2])) / scales
            direction = d / np.linalg.norm(d)
        while True:
            pred = curve_coordinates(last) + ds * direction * scales
            free = 0 if abs(direction[1]) >= abs(direction[0]) else 1
            fixed_value = float(pred[1 - free])
            if (pred[1] - s.end) * (last.lam2 - s.end) < 0:
                free, fixed_value = 0, float(s.end)          # the last point lands on the range's end
            previous = (last.critical, last.vector)
            slope = last.slope if last.free == free else None
            window = 2 * ds * scales[free]
            try:
                b, a, n = curve.relocate(free, fixed_value, float(pred[free]), last, previous, slope,
                                         s.tol * scales[free] / scales[0], window)
                error = abs(b.x - pred[free]) / scales[free]
                if len(pts) > 1 and error > 0.5 * ds and ds > s.ds_min:
                    raise RelocationFailure(f"predictor error {error:.2e} > ds/2 = {ds / 2:.2e}")
                break
            except RELOCATION_FAILURES as err:
                if ds / 2 < s.ds_min:
                    # a Hopf or torus curve that fails where its pair was closing on the real axis ends there
                    return f"relocation failed at ds_min = {s.ds_min:g}: {err}" + real_axis(curve, pts, writer, say)
                ds /= 2
        point = curve_point(curve, free, fixed_value, b, a, n, ds)
        before = pts[-1].n_unstable_other          # None: a point of a file from before the count
        if before is not None and before != point.n_unstable_other:
            locate_second(curve, pts[-1], point, s, writer, say)
        writer.add_point(point)
        pts.append(point)
        say(f"  point {len(pts) - 1}: {names[0]} = {point.lam:.6f}, {names[1]} = {point.lam2:.6g}, "
            f"critical {point.critical:.5f}, ds = {ds:.3g}, {n} trials"
            + (f", time-step error {point.crossing_error_estimate:.2g} in {names[point.free]}"
               if point.crossing_error_estimate is not None
               else ""))
        ds = next_ds(ds, n - curve.FEWEST_TRIALS, s)
        if len(pts) >= 3 and (pts[-1].lam2 - pts[-2].lam2) * (pts[-2].lam2 - pts[-3].lam2) < 0:
            lam, lam2, err = turn_vertex(pts[-4:])
            add_codim2(writer, MEET[curve.kind], pts[-2], lam, lam2, err, say, names)
        ended = end_reached(curve, point, s, names, lo, hi)
        if ended:
            return ended + (real_axis(curve, pts, writer, say) if ended == NEAR_REAL_AXIS else "")


def end_reached(curve, point, s, names, lo, hi):
    """Why the curve ends at `point` (its last), or None."""
    if curve.kind == "torus" and abs(np.angle(point.critical)) < SMALL_ANGLE:
        return NEAR_REAL_AXIS
    if point.lam2 == s.end:
        return f"reached {names[1]} = {s.end:g}"
    if not lo <= point.lam2 <= hi:
        return f"left [{lo:g}, {hi:g}] in {names[1]}"
    return None


def real_axis(curve, pts, writer, say):
    """At the end of a Hopf or torus curve whose pair was approaching the real axis (its measure
    falling, below a fifth of the curve's first point's, and the extrapolated point no farther in lam2
    than the curve has come): the extrapolated meeting point, stored; returns the text for the end
    reason."""
    if curve.kind not in REAL_AXIS or len(pts) < 3:
        return ""
    measure = [real_axis_measure(curve.kind, p.critical) for p in pts]
    if not (measure[-1] < measure[-2] and measure[-1] < 0.2 * measure[0]):
        return ""
    lam, lam2, err = real_axis_end(curve.kind, pts[-3:])
    if abs(lam2 - pts[-1].lam2) > abs(pts[-1].lam2 - pts[0].lam2):
        return ""
    add_codim2(writer, REAL_AXIS[curve.kind], pts[-1], lam, lam2, err, say, curve.names)
    return f"; {REAL_AXIS[curve.kind]} extrapolated at {curve.names[1]} = {lam2:.6g}"


def next_ds(ds, extra_trials, s):
    """The step after a relocation that took extra_trials beyond the fewest it can take."""
    return min(s.ds_max, ds * (1.5 if extra_trials <= 1 else 0.5 if extra_trials >= 4 else 1.0))


def count_unstable(values, periodic):
    """How many of `values` are unstable: |mu| > 1 (periodic), Re lambda > 0 (steady)."""
    return int(np.sum(np.abs(values) > 1.0 if periodic else values.real > 0.0))


def curve_point(curve, free, fixed_value, b, a, trials, ds):
    """The CurvePoint of a converged relocation, b its last trial and a the one before."""
    coords = [None, None]
    coords[free], coords[1 - free] = b.x, fixed_value
    branch = curve.branch(free, fixed_value)
    state = b.point
    n_unstable = branch.unstable(b.values, state)
    # the values besides the critical ones, in the point's own branch's chart (locate_second reads them)
    others = curve.others(branch, state, b.values, b.critical)
    relocation = curve.relocation(branch, b, a)
    return CurvePoint(state.q, state.T, float(coords[0]), stations=state.stations, ds=ds, newton=trials,
                      n_unstable=n_unstable, eigenvalues=b.values, trivial=state.trivial, lam2=float(coords[1]),
                      vector=b.vector, free=free, others=others, **relocation,
                      n_unstable_other=count_unstable(others, branch.problem.kind == "periodic"),
                      spectrum_resolved=bool(branch.resolved(b.values)))


def record(curve, free, fixed_value, b, a, trials, ds, writer):
    """The curve point of a converged relocation, written."""
    point = curve_point(curve, free, fixed_value, b, a, trials, ds)
    writer.add_point(point)
    return point


def second_kind(value, periodic):
    """How a second value crosses: a complex pair ("hopf" or "torus"), a real eigenvalue through 0
    ("zero"), a real multiplier through +1 or -1."""
    value = complex(value)
    if abs(value.imag) > REAL * max(1.0, abs(value)):
        return "torus" if periodic else "hopf"
    return ("+1" if value.real > 0 else "-1") if periodic else "zero"


def second_name(kind, how, mirror):
    """The codimension-two point where a `how` crossing meets a curve of `kind`s (SECOND_NAMES); on a
    mirror-symmetric map (multipliers of the half-period map) described by its crossing instead."""
    if not mirror and (kind, how) in SECOND_NAMES:
        return SECOND_NAMES[(kind, how)]
    what = {"+1": "a multiplier at +1", "-1": "a multiplier at -1", "torus": "a pair on the unit circle",
            "hopf": "a Hopf pair", "zero": "a zero eigenvalue"}[how]
    return f"{kind} with {what}" + (" of the half-period map" if mirror else "")


def locate_second(curve, a, b, s, writer, say):
    """Where a second value crosses between the consecutive curve points a and b (their counts of
    unstable values besides the critical ones differ): the crossing value is the unstable one nearest its
    boundary at the point with more, followed to the other by its value (of a pair, the member on the
    same side of the real axis). Regula falsi (Illinois) on its crossing function (SECOND_CROSSING) over
    the coordinate that moves most between a and b, each trial the curve point relocated with that
    coordinate held; converged when the held coordinate's step is within the relocation tolerance
    (-cont_locate_tol in param, scaled for param2). Stored as a codimension-two point (add_codim2), its
    errors the last step in each parameter (the free one's plus its relocation's own). Not located
    (said, nothing stored) where a spectrum is not resolved or a relocation fails; the curve goes on
    from b either way."""
    names, scales = curve.names, np.array([s.scale, s.scale2])
    problem = curve.branch(b.free, b.lam2 if b.free == 0 else b.lam).problem     # b's, at hand
    periodic = problem.kind == "periodic"
    change = f"unstable besides the critical {a.n_unstable_other} -> {b.n_unstable_other}"
    if not (a.spectrum_resolved in (None, True) and b.spectrum_resolved):      # None: not recorded
        say(f"  {change} not located: the multipliers are not resolved")
        return

    def others(p):                        # a resumed point has no stored others: from the branch in param
        if p.others is not None:
            return p.others
        return curve.others(curve.branch(0, p.lam2), p, p.eigenvalues, p.critical)

    def follow(p, value):                 # the value of p's others nearest `value` (of a pair: its member)
        rest = others(p)
        same = rest[rest.imag * np.sign(value.imag) > 0] if abs(value.imag) > 0 else rest
        rest = same if len(same) else rest
        return complex(rest[np.argmin(np.abs(rest - value))])

    more_at_b = b.n_unstable_other > a.n_unstable_other
    rest = others(b if more_at_b else a)
    outside = rest[np.abs(rest) > 1.0] if periodic else rest[rest.real > 0.0]
    value = complex(outside[np.argmin(np.abs(np.abs(outside) - 1.0) if periodic else outside.real)])
    value_a, value_b = (follow(a, value), value) if more_at_b else (value, follow(b, value))
    how = second_kind(value, periodic)
    g = SECOND_CROSSING[how]
    held = int(np.argmax(np.abs(curve_coordinates(b) - curve_coordinates(a)) / scales))
    free = 1 - held
    tol = s.tol * scales[held] / scales[0]
    # (held coordinate, g, curve point, second value) of the bracket's ends; hi the latest trial
    lo, hi = [(curve_coordinates(p)[held], g(v), p, v) for p, v in ((a, value_a), (b, value_b))]
    if lo[1] * hi[1] > 0:
        say(f"  {change} not located: the crossing value {value_a:.5f} -> {value_b:.5f} keeps its side")
        return
    try:
        for _ in range(MAX_SECANT):
            t = lo[0] - lo[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
            w = (t - lo[0]) / (hi[0] - lo[0])
            x = (1 - w) * curve_coordinates(lo[2])[free] + w * curve_coordinates(hi[2])[free]
            near = lo if abs(t - lo[0]) <= abs(t - hi[0]) else hi
            p = near[2]
            window = max(2 * abs(curve_coordinates(hi[2])[free] - curve_coordinates(lo[2])[free]),
                         20 * s.tol * scales[free] / scales[0])
            trial, before, n = curve.relocate(free, t, x, p, (p.critical, p.vector),
                                              p.slope if p.free == free else None,
                                              s.tol * scales[free] / scales[0], window)
            point = curve_point(curve, free, t, trial, before, n, 0.0)
            value = follow(point, near[3])
            new = (t, g(value), point, value)
            step = abs(t - hi[0])
            if new[1] * hi[1] < 0:
                lo = hi
            else:
                lo = (lo[0], lo[1] / 2, lo[2], lo[3])
            previous, hi = hi, new
            if step <= tol or new[1] == 0:
                break
        else:
            raise RelocationFailure(f"no convergence in {MAX_SECANT} trials")
    except RELOCATION_FAILURES as err:
        say(f"  {change} not located: {err}")
        return
    # the last step in each parameter; the free one also carries its relocation's own remaining error
    errors = np.abs(curve_coordinates(hi[2]) - curve_coordinates(previous[2]))
    errors[free] += hi[2].crossing_tolerance if hi[2].fold_fit_error is None else hi[2].fold_fit_error
    name = second_name(curve.kind, how, getattr(problem, "symmetry", None) == "mirror")
    say(f"  {change}: a second value crosses ({how}; {value:.5f} at the located point)")
    add_codim2(writer, name, hi[2], hi[2].lam, hi[2].lam2, tuple(errors), say, names)


def add_codim2(writer, kind, near, lam, lam2, errors, say, names):
    """A codimension-two point at (lam, lam2) with the errors of its location (each parameter's units,
    NaN if none), stored with the state and spectrum of the curve point nearest it (and no critical
    vector: two values are critical there), and the nearest curve point's time-step error estimate."""
    estimate = {"lam2": lam2, "lam_fit_error": errors[0], "lam2_fit_error": errors[1]}
    if near.crossing_error_estimate is not None:
        estimate.update(time_step_error=near.crossing_error_estimate, time_step_error_param=names[near.free])
    writer.add_special(kind, near, lam, near.eigenvalues, np.zeros(0), near.n_unstable, near.n_unstable, [lam, lam],
                       estimate)
    step = (f"; time-step error {estimate['time_step_error']:.2g} in {estimate['time_step_error_param']}"
            if "time_step_error" in estimate else "")
    say(f"  ** {kind} at {names[0]} = {lam:.6f}, {names[1]} = {lam2:.6g} (fit errors {errors[0]:.2g}, {errors[1]:.2g}"
        f"{step})")
