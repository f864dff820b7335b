"""An orbit resolved to a relative accuracy: the time-T map's steps doubled until the period, the mean
bending energy (relative to at least ENERGY_FLOOR) and (if asked) the Floquet multipliers agree between
levels to within the target, with an a posteriori estimate of the error of each value reported (that of
the finest level).

The estimate of x_n from the levels n/4, n/2, n: d = |x_n - x_{n/2}|; once the differences fall at the
map's order p (d_{n/2} / d_n within a factor 2 of 2^p: the asymptotic range), the Richardson estimate
d / (2^p - 1); before that (two levels only, or differences that do not yet fall at the order) the
difference d itself, which is then the safer bound. The multipliers are computed at the last two levels
only, and take the period's asymptotic test; a multiplier's error is relative to max(1, |mu|): absolute
near the unit circle, where it decides stability, relative for the large ones."""
from dataclasses import dataclass

import numpy as np

from ..solvers.newton import SolveFailure
from .orbit import solve_orbit

# K_B/L: the mean bending energy's error is relative to at least this, a thousandth of the studies'
# orbits' (0.7-1.2): just past a Hopf point an orbit's energy is near zero, and relative to it no step
# count would do
ENERGY_FLOOR = 1e-3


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
    """The finest level and its estimates (tau; K_B/L; multipliers: absolute, in the order of mu)."""
    level: Level
    levels: list
    period_error: float
    energy_error: float
    asymptotic: bool
    multiplier_errors: np.ndarray = None
    multipliers_resolved: bool = None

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


def multiplier_errors(mu, mu_coarse, divisor):
    """|mu_k - the nearest coarse multiplier| / divisor, for each mu_k."""
    mu_coarse = np.asarray(mu_coarse)
    return np.array([np.min(np.abs(mu_coarse - z)) for z in mu]) / divisor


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
    return Resolution(levels[-1], levels, period_error, energy_error, asymptotic)


def _within(result, rtol, spectrum):
    level = result.level
    if result.period_error > rtol * level.point.T or result.energy_error > rtol * max(abs(level.energy),
                                                                                          ENERGY_FLOOR):
        return False
    if spectrum is None:
        return True
    for lv in result.levels[-2:]:
        if lv.spectrum is None:
            lv.spectrum = spectrum(lv.problem, lv.point)
    mu, coarse = result.levels[-1].spectrum[0], result.levels[-2].spectrum[0]
    divisor = 2 ** level.problem.order - 1 if result.asymptotic else 1.0
    result.multiplier_errors = multiplier_errors(mu, coarse, divisor)
    result.multipliers_resolved = bool(np.all(result.multiplier_errors <= rtol * np.maximum(1.0, np.abs(mu))))
    return result.multipliers_resolved


def _describe(result):
    text = (f"period {result.period_error:.2e} tau ({result.period_error / result.level.point.T:.1e} relative), "
            f"mean bending energy {result.energy_error / abs(result.level.energy):.1e} relative")
    if result.multiplier_errors is not None:
        text += f", multipliers up to {np.max(result.multiplier_errors):.1e}"
    return text
