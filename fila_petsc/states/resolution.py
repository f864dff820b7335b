"""An orbit resolved to a relative accuracy: the time-T map's steps doubled until the period, the mean
bending energy (relative to at least ENERGY_FLOOR) and (if asked) the Floquet multipliers agree between
levels to within the target, with an a posteriori estimate of the error of each value reported (that of
the finest level).

The estimate of x_n from the levels n/4, n/2, n: d = |x_n - x_{n/2}|; once the differences fall at the
map's order p (d_{n/2} / d_n within a factor 2 of 2^p: the asymptotic range), the Richardson estimate
d / (2^p - 1); before that (two levels only, or differences that do not yet fall at the order) the
difference d itself, which is then the safer bound. No estimate is below the effect of the orbit's
closure, its Newton residual r (rad): r relative (a level whose guess already closes to the Newton target
takes no step, and its values differ from the last level's by nothing but the steps).

The multipliers are computed at every level from two before the one at which the period and the
energy first meet the target, and each is followed on its own: matched to the coarser level's multiplier
of its symmetry block whose vector is most nearly parallel to its own (among those parallel to within
VECTOR_MATCH, the nearest in value; the nearest in value of its block where no vector is), and its
estimate made from its own chain of levels, relative to max(1, |mu|): absolute near the unit circle,
where it decides stability, relative for the large ones. No multiplier is known better than the
round-off of the products it is computed from (MULTIPLIER_ROUNDOFF of its block's largest): its estimate
is at least that floor, and one whose floor exceeds the target is reported as limited by round-off (a
multiplier below the floor is zero within it), not refined for."""
from dataclasses import dataclass

import numpy as np

from ..solvers.newton import SolveFailure
from .orbit import solve_orbit

# K_B/L: the mean bending energy's error is relative to at least this, a thousandth of the studies'
# orbits' (0.7-1.2): just past a Hopf point an orbit's energy is near zero, and relative to it no step
# count would do
ENERGY_FLOOR = 1e-3
# a multiplier's vector at least this parallel (|cos|) to a coarser level's is the same multiplier's
VECTOR_MATCH = 0.9
# the products of a time-T map carry round-off of about this relative to the largest growth of the block
# they act in (3.5 times the most seen: an orbit growing perturbations 3.2e9-fold had its multipliers of
# modulus ~1e-6, zero in exact arithmetic, and the changes of the others at 3200 and 6400 steps within
# 6e-15 of that growth)
MULTIPLIER_ROUNDOFF = 2e-14


@dataclass
class Level:
    steps: int
    problem: object
    point: dict
    info: dict
    states: np.ndarray
    energy: float
    spectrum: tuple = None        # (mu, V, info) once computed


@dataclass
class Resolution:
    """The finest level and its estimates (tau; K_B/L; multipliers: absolute, in the order of mu, with
    the round-off floor of each and whether it is the floor that limits it)."""
    level: Level
    levels: list
    period_error: float
    energy_error: float
    asymptotic: bool
    multiplier_errors: np.ndarray = None
    multiplier_floors: np.ndarray = None
    multipliers_resolved: bool = None

    def multiplier_relative_errors(self):
        """The multipliers' estimates relative to max(1, |mu|)."""
        return self.multiplier_errors / np.maximum(1.0, np.abs(self.level.spectrum[0]))

    def roundoff_limited(self, rtol):
        """Whether each multiplier's round-off floor exceeds the target rtol max(1, |mu|)."""
        return self.multiplier_floors > rtol * np.maximum(1.0, np.abs(self.level.spectrum[0]))

    def period_extrapolated(self):
        if not self.asymptotic:
            return None
        a, b = self.levels[-2].point.T, self.levels[-1].point.T
        return b + (b - a) / (2 ** self.level.problem.order - 1)


def error_estimate(d, d_before, order):
    """(estimate, asymptotic) of x_n from d = |x_n - x_{n/2}| and d_before = |x_{n/2} - x_{n/4}| (None
    when there are two levels only)."""
    asymptotic = d_before is not None and d > 0 and 2 ** (order - 1) <= d_before / d <= 2 ** (order + 1)
    return (d / (2 ** order - 1) if asymptotic else d), asymptotic


def roundoff_floors(mu, blocks, segments):
    """Each multiplier's round-off floor: MULTIPLIER_ROUNDOFF of the largest |mu| of its block (the
    growth its products carry); in M segments the products carry a segment's growth g, the M-th root of
    it, a root lambda = mu^(1/M) is off by about MULTIPLIER_ROUNDOFF g, and mu by M |mu|^(1 - 1/M) that."""
    mu, blocks = np.abs(np.asarray(mu)), np.asarray(blocks)
    largest = np.array([np.max(mu[blocks == b]) for b in blocks])
    M = segments
    return MULTIPLIER_ROUNDOFF * M * largest ** (1 / M) * np.maximum(1.0, mu) ** (1 - 1 / M)


def match_multipliers(fine, coarse):
    """For each multiplier of the spectrum `fine` ((mu, V, blocks)), the index of its counterpart in
    `coarse` (the same, one level coarser): of the coarse multipliers of its block not yet taken, those
    whose vectors are parallel to its own to within VECTOR_MATCH, the nearest in value; if none, the
    nearest in value of its block; -1 where its block has none left. The largest first."""
    mu, V, blocks = fine
    mu_c, V_c, blocks_c = coarse
    norms, norms_c = np.linalg.norm(V, axis=0), np.linalg.norm(V_c, axis=0)
    taken, partner = set(), np.full(len(mu), -1)
    for k in np.argsort(-np.abs(mu)):
        free = [j for j in range(len(mu_c)) if blocks_c[j] == blocks[k] and j not in taken]
        if not free:
            continue
        cos = np.abs(V_c[:, free].conj().T @ V[:, k]) / np.maximum(norms_c[free] * norms[k], 1e-300)
        parallel = [j for j, c in zip(free, cos) if c >= VECTOR_MATCH] or free
        partner[k] = min(parallel, key=lambda j: abs(mu_c[j] - mu[k]))
        taken.add(partner[k])
    return partner


def multiplier_estimates(spectra, order, segments, closure=0.0):
    """(absolute estimates, round-off floors) of the finest spectrum's multipliers from the spectra of
    the last two or three levels ((mu, V, blocks), coarsest first): each multiplier followed back by
    match_multipliers, its estimate error_estimate's from its own differences, at least its floor and
    closure max(1, |mu|); a multiplier without a counterpart has none (inf)."""
    mu, _, blocks = spectra[-1]
    floors = roundoff_floors(mu, blocks, segments)
    partner = match_multipliers(spectra[-1], spectra[-2])
    before = match_multipliers(spectra[-2], spectra[-3]) if len(spectra) > 2 else None
    errors = np.full(len(mu), np.inf)
    for k, j in enumerate(partner):
        if j < 0:
            continue
        d = abs(mu[k] - spectra[-2][0][j])
        d_before = abs(spectra[-2][0][j] - spectra[-3][0][before[j]]) if before is not None and before[j] >= 0 \
            else None
        errors[k] = error_estimate(d, d_before, order)[0]
    return np.maximum(errors, np.maximum(floors, closure * np.maximum(1.0, np.abs(mu)))), floors


def resolve_orbit(problem_at, q0, T0, steps, rtol, max_steps, spectrum=None, level_monitor=None, **solve):
    """The orbit of problem_at(n) (n steps per period, the map's order p) at n = steps, 2 steps, ... from
    the guess (q0, T0), each level started from the last, until the period's and the mean bending
    energy's estimates are at most rtol relative and, with spectrum(problem, point) -> (mu, V, info), every
    multiplier's at most rtol max(1, |mu|). Raises SolveFailure (with the estimates reached) past
    max_steps. level_monitor(level, estimates so far or None) after each level; **solve: solve_orbit's."""
    levels, point, n = [], None, steps
    while True:
        problem = problem_at(n)
        if point is None:
            point, info = solve_orbit(problem, q0, T0, **solve)
        else:
            point, info = solve_orbit(problem, point.q, point.T, point.lam, stations=point.stations,
                                      guess_is_orbit=True, **solve)
        states, energy = problem.one_period(problem.filament(point.lam), point)
        levels.append(Level(n, problem, point, info, states, energy))
        result = _estimates(levels) if len(levels) > 1 else None
        if level_monitor:
            level_monitor(levels[-1], result)
        if result is not None and _within(result, rtol, spectrum):
            return result
        n *= 2
        if n > max_steps:
            reached = (f"; at {levels[-1].steps} steps the estimates are {_describe(result)}"
                       if result is not None else "")
            raise SolveFailure(f"orbit: {n} steps per period exceed the limit {max_steps} (-orbit_max_steps) before "
                               f"the relative accuracy {rtol:g} was reached{reached}")


def _estimates(levels):
    order = levels[-1].problem.order
    T = [lv.point.T for lv in levels]
    E = [lv.energy for lv in levels]
    before = (lambda x: abs(x[-2] - x[-3])) if len(levels) > 2 else (lambda x: None)
    period_error, asymptotic = error_estimate(abs(T[-1] - T[-2]), before(T), order)
    energy_error, _ = error_estimate(abs(E[-1] - E[-2]), before(E), order)
    closure = levels[-1].info["residual"]
    return Resolution(levels[-1], levels, max(period_error, closure * T[-1]),
                      max(energy_error, closure * max(abs(E[-1]), ENERGY_FLOOR)), asymptotic)


def _within(result, rtol, spectrum):
    level = result.level
    if result.period_error > rtol * level.point.T or result.energy_error > rtol * max(abs(level.energy),
                                                                                          ENERGY_FLOOR):
        return False
    if spectrum is None:
        return True
    for lv in result.levels[-3:]:      # three levels: each multiplier's own asymptotic test from the first
        if lv.spectrum is None:
            lv.spectrum = spectrum(lv.problem, lv.point)
    spectra = [(lv.spectrum[0], lv.spectrum[1], lv.spectrum[2]["blocks"]) for lv in result.levels[-3:]]
    result.multiplier_errors, result.multiplier_floors = multiplier_estimates(
        spectra, level.problem.order, level.problem.segments, level.info["residual"])
    target = rtol * np.maximum(1.0, np.abs(spectra[-1][0]))
    result.multipliers_resolved = bool(np.all(result.multiplier_errors <= target))
    # refined until every multiplier meets the target or is at its round-off floor, where more steps
    # cannot take it
    return bool(np.all(result.multiplier_errors <= np.maximum(target, result.multiplier_floors)))


def _describe(result):
    text = (f"period {result.period_error:.2e} tau ({result.period_error / result.level.point.T:.1e} relative), "
            f"mean bending energy {result.energy_error / abs(result.level.energy):.1e} relative")
    if result.multiplier_errors is not None:
        relative = result.multiplier_relative_errors()
        k = int(np.argmax(relative))
        text += (f", the multiplier {_text(result.level.spectrum[0][k])} {relative[k]:.1e} relative to "
                 "max(1, |mu|) (the worst)")
    return text


def _text(z):
    return f"{z.real:.6g}" if z.imag == 0 else f"{z.real:.6g}{z.imag:+.6g}i"
