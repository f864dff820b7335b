"""Periodic orbits of a PeriodicProblem by shooting: Newton-Krylov on X = (w, T) by one PETSc SNES per
solve (prefix orbit_ by default).

The base is re-centred at every Newton step (q_b <- x, w <- 0), so that the chart and the phase
condition follow the iterate (RecentredShooting, inside the SNES solve); the Jacobian is a MatPython
shell of the problem's derivatives of R, solved by GMRES. -orbit_snes_type newtontr gives the trust
region, whose radius carries from step to step. Tolerances: the problem's accuracy (target
|R|_inf <= A rad)."""
import numpy as np

from ..integrate.bdf import StepFailure
from ..problems.periodic import segments_for
from ..problems.point import Point
from ..solvers.newton import NewtonKrylov, SolveFailure


# an orbit whose states move less than this many Newton targets over its period is a steady state that
# Newton walked onto (any T closes it: its states move by the residual only), not an orbit
TRIVIAL_EXCURSION = 10.0


def steady_collapse(moved, target):
    """Why an 'orbit' whose states move `moved` rad over its period (problems.periodic.excursion) is a steady state
    that Newton walked onto, for a Newton target of `target` rad; None if it moves enough to be an orbit."""
    if moved >= TRIVIAL_EXCURSION * target:
        return None
    return (f"Newton converged onto a steady state, not an orbit (the states move {moved:.1e} rad over the "
            f"period, under {TRIVIAL_EXCURSION:g} Newton targets of {target:.1e} rad)")


def amplitude(fil, q):
    """|q (-) rest arc|_2, the scale of relative residuals (rad)."""
    return float(np.linalg.norm(fil.difference(q, fil.arc())))


def estimated_growth(problem, q, T, lam=None, pieces=16, h=1e-6, seed=0):
    """The growth over one period of a perturbation of the orbit guess (q, T): of size h, carried along
    the trajectory and scaled back to h after each of `pieces` parts of the period, so that it stays
    linear whatever the growth, and turns towards the most growing direction as it goes. A cheap,
    low estimate of the largest multiplier |mu| (two periods of integration; one period only, since the
    trajectory itself leaves an orbit that unstable soon after)."""
    fil = problem.filament(lam)
    flow = problem.period_map(fil)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(fil.ndof)
    base, logs = fil.canonical(q), []
    steps = max(1, problem.steps // pieces)
    for _ in range(pieces):
        moved = fil.perturb(base, h * v / np.linalg.norm(v))
        base_next = flow.flow(base, T / pieces, steps)
        d = fil.difference(flow.flow(moved, T / pieces, steps), base_next)
        logs.append(np.log(np.linalg.norm(d) / h))
        v, base = d, base_next
    return float(np.exp(np.sum(logs)))


def segments_needed(problem, q0, T0, lam=None):
    """(M, growth, T): the segments that the orbit guess (q0, T0) needs (problems.periodic.segments_for
    of its estimated growth over one period, the period first cut to the shortest that the guess
    repeats), the growth, and that period."""
    fil = problem.filament(lam)
    q = fil.canonical(q0)
    T = shortest_period(problem.period_map(fil), fil, q, float(T0))
    growth = estimated_growth(problem, q, T, lam)
    # a mirror orbit's segments cover half the period, over which a perturbation grows by sqrt(growth)
    return segments_for(growth ** (1 / problem.halves), problem.steps // problem.halves), growth, T


def shortest_period(flow, fil, q, T, largest=8):
    """T/m for the largest m <= largest to which q returns as closely as it does after T: a period
    guess from samples too coarse for the recurrence (an IVP stored every 0.05 tau) can be a multiple
    of the period, and Newton would converge to that multiple of the orbit. Each T/m with its share of
    the steps (the map's order kept): about 2.7 periods' work for the eight."""
    d = {m: float(np.max(np.abs(fil.difference(flow.flow(q, T / m, max(flow.order, -(-flow.steps // m))), q))))
         for m in range(1, largest + 1)}
    if d[1] > 0.2 * max(d.values()):
        return T                     # not close to a closed orbit: nothing to tell
    return T / max(m for m in d if d[m] <= 1.5 * d[1])


REPEAT = 1e-3      # of an orbit's extent: a converged orbit this near its start after T/m is traversed m times
REPEAT_BETWEEN = 5e-3     # the same where T/m falls between steps (interpolated; see repeats)


def repeats(problem, fil, point, largest=16):
    """The largest m <= largest for which the converged orbit `point` is back at its start after T/m
    within REPEAT of its extent (max over the period of |q(t) (-) q(0)|_inf): an orbit traversed m
    times, whose guess's period was a multiple that shortest_period, testing the unconverged guess, did
    not tell (P1 at (3pi/4, 1, 310) from an IVP: 4 T; the tilted whirl at (pi/4, 1, 126.3): 3 T, and at
    (pi/4, 1, 125.4), from a guess of 1.0918 tau, 11 T, which 8 as the largest m let pass as an orbit). T/m
    need not fall on a step (50, 100, 200 ... steps and m = 3): the increment from the start is then
    interpolated between the four steps around it (cubic), within REPEAT_BETWEEN: interpolation and the
    map's own error over a third of 100 steps (P1 at (pi/2, 1, 100), BDF5 mirror map, 3 T: 1.7e-3; it was
    returned traversed three times at (5pi/8, 1, 290)).
    One period integrated, counted."""
    states, _ = problem.one_period(fil, point)
    problem.maps += 1.0
    n = len(states) - 1
    w = fil.difference(states, states[0])
    extent = np.max(np.abs(w[:n]))
    for m in range(largest, 1, -1):
        if np.max(np.abs(increment_at(w, n / m))) <= (REPEAT if n % m == 0 else REPEAT_BETWEEN) * extent:
            return m
    return 1


def increment_at(w, s):
    """The rows of w (one per step) at the fractional step s: cubic Lagrange through the four steps
    around it (the step itself when s is one)."""
    k = int(np.floor(s))
    if s == k:
        return w[k]
    first = min(max(k - 1, 0), len(w) - 4)
    nodes = np.arange(first, first + 4)
    weights = [np.prod([(s - b) / (a - b) for b in nodes if b != a]) for a in nodes]
    return sum(c * w[j] for c, j in zip(weights, nodes))


def solve_orbit(problem, q0, T0, lam=None, prefix="orbit_", max_it=25, monitor=None, comm=None, stations=None,
                guess_is_orbit=False):
    """Periodic orbit near (q0, T0 in tau) at the parameter value lam (default: the problem's); the
    guess's stations (multiple shooting) if known, else integrated from q0. A guess that is not an orbit
    already (guess_is_orbit: one of another map or parameter) has its period checked for being a
    multiple (shortest_period), and the converged orbit for being traversed several times (repeats: then
    solved again over its own period, info["period_divided_by"] saying by what). Returns (point, info):
    the orbit's Point, with its stations for multiple shooting; raises SolveFailure with reasons."""
    try:
        return _solve_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm, stations, guess_is_orbit)
    except (StepFailure, ArithmeticError) as err:
        raise SolveFailure(f"orbit: the time-T map failed ({err}); an inner tolerance accuracy/100 below "
                           "round-off cannot be met: raise the accuracy") from None


def _solve_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm, stations, guess_is_orbit):
    point, info = _newton_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm, stations, guess_is_orbit)
    if guess_is_orbit:
        return point, info
    fil = problem.filament(point.lam)
    m = repeats(problem, fil, point)
    if m == 1:
        info["time_maps"] += 1.0
        return point, info
    maps = info["time_maps"] + 1.0
    point, info = _newton_orbit(problem, point.q, point.T / m, point.lam, prefix, max_it, monitor, comm,
                                None, True)
    info.update(period_divided_by=m, time_maps=info["time_maps"] + maps)
    return point, info


class RecentredShooting:
    """The orbit Newton's shooting residual and Jacobian about a base point, re-centred about each Newton
    iterate inside one SNES solve. SNES's unknowns are the coordinates X = (w, T) in the chart about the
    current base. The stopping test (converged) forms the iterate's point and its residual about itself
    (w = 0: the phase condition through it, normal to its flow), which decides convergence as the
    re-centred residual always did; SNES's update hook (recentre), at the start of the next step, makes
    that point the base and hands SNES its coordinates (0, T) and that residual in place of the old
    chart's, so that every step is the fresh Newton step about the iterate that it was with one solve per
    step. Only the phase row differs between the two charts' residuals. PETSc 3.18 keeps |F|_2 from
    before the hook (NewtonKrylov._update): after a line-search step, whose GMRES solve meets the linear
    phase row, the two norms agree to round-off (the iterates are those of a solve per step, bit for
    bit); after a newtontr step cut short at the radius they differ by up to a few per cent (3 % seen on
    the hard case at T0 = 0.40), which the next step's ratio of actual to predicted reduction then uses.
    This object is also the Jacobian shell's context, whose products are those about the current base."""

    def __init__(self, problem, fil, point, atol, monitor=None):
        self.problem, self.fil, self.atol, self.monitor = problem, fil, atol, monitor
        self.history = []
        self._centre(point)
        self.key = None                   # the SNES unknowns whose own point (self.here) is formed

    def _centre(self, point):
        self.base = point
        self.residual = self.problem.solver_residual(self.fil, point)
        self.tangent = self.problem.newton_jacobian(self.fil, point, self.residual)

    def about_itself(self, it, X):
        """(point, X0, R0) of the iterate X: its point, and its coordinates and residual in the chart
        about itself; formed once per iterate (newtontr tests a rejected step's iterate again)."""
        if X.tobytes() == self.key:
            return self.here
        problem, fil = self.problem, self.fil
        if it == 0:
            point = self.base
        else:
            point = problem.point_from(self.base, X, self.base.lam)
            if not point.T > 0:
                raise SolveFailure(f"orbit Newton step {it} gave a non-positive period T = {point.T:.4g}")
        X0 = problem.unknowns(point)
        R0 = problem.shooting_residual(fil, problem.stations(point), problem.flow_normal(fil, point.q), X0)
        self.key, self.here = X.tobytes(), (point, X0, R0)
        self.history.append(float(np.max(np.abs(R0))))
        if self.monitor:
            self.monitor(it, self.history[-1], point.T)
        return self.here

    def converged(self, it, X, F):
        self.about_itself(it, X)
        return self.history[-1] <= self.atol

    def recentre(self, X):
        """The iterate X's coordinates and residual in the chart about itself, which becomes the base."""
        point, X0, R0 = self.here            # formed by the stopping test of this very iterate
        self._centre(point)
        self.key = X0.tobytes()              # the same iterate, in its own chart
        return X0, R0

    @property
    def failure(self):
        return getattr(self.tangent, "failure", None)

    def set_base(self, X):
        self.tangent.set_base(X)

    def mult(self, mat, x, y):
        self.tangent.mult(mat, x, y)


def _newton_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm, stations, guess_is_orbit):
    lam = problem.lam() if lam is None else float(lam)
    fil = problem.filament(lam)
    tol = problem.accuracy.orbit()
    maps0 = problem.maps
    q = fil.canonical(q0)
    if stations is not None and len(stations) == problem.segments:
        point = Point(q, float(T0), lam, stations=np.array([fil.canonical(s) for s in stations]))
    else:
        T = float(T0) if guess_is_orbit else shortest_period(problem.period_map(fil), fil, q, float(T0))
        point = problem.with_stations(Point(q, T, lam))
    chart = RecentredShooting(problem, fil, point, tol.atol, monitor)
    # the residual of the chart about the current base, whichever that is when SNES calls it
    with NewtonKrylov(lambda X: chart.residual(X), problem.nu, prefix=prefix, tolerances=tol, max_it=max_it,
                      jacobian=chart, comm=comm, preconditioner=problem.preconditioner(),
                      converged=chart.converged, rebase=chart.recentre) as solver:
        X, step = solver.solve(problem.unknowns(point))
    history = chart.history
    info = {"converged": history[-1] <= tol.atol, "iterations": step["iterations"],
            "linear_iterations": step["linear_iterations"], "snes_reason": step["snes_reason"],
            "ksp_reason": step["ksp_reason"]}
    if step["reason"] < 0 and not step["max_it_reached"]:
        last = f"; last failed trial: {chart.residual.last_failure}" if chart.residual.last_failure else ""
        if chart.failure:
            last += f"; a Jacobian product failed: {chart.failure}"
        raise SolveFailure(f"orbit Newton step {step['iterations'] + 1} failed: {info['snes_reason']}, KSP "
                           f"{info['ksp_reason']}, |R|_inf = {history[-1]:.3e} rad (asked {tol.atol:g}){last}")
    point, _, R0 = chart.about_itself(step["iterations"], X)
    info.update(residual=history[-1], history=history, time_maps=problem.maps - maps0,
                relative_residual=float(np.linalg.norm(R0[:-1]) / max(amplitude(fil, point.q), 1e-300)))
    if not info["converged"]:
        raise SolveFailure(f"orbit: no convergence in {max_it} Newton steps, |R|_inf = {history[-1]:.3e} rad "
                           f"(asked {tol.atol:g}); last SNES {info.get('snes_reason')}, KSP {info.get('ksp_reason')}")
    return point, info
