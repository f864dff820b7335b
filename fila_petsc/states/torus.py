"""Invariant tori (problems/torus.py): a first circle from the iterates of a trajectory, Newton by a
PETSc SNES (options prefix torus_ by default) with the assembled Jacobian, and the torus's measures."""
import numpy as np

from ..integrate.bdf import BDFIntegrator, StepFailure, flow_map
from ..problems.torus import AssembledJacobian, interpolation_at
from ..solvers.newton import SolveFailure, guarded, newton_krylov
from .orbit import TRIVIAL_EXCURSION

COLLAPSED = 1e-6    # rad: a circle this small is a periodic orbit (every rho solves there), not a torus


def fourier_tail(c):
    """The largest amplitude among the highest quarter of the circle's Fourier modes, relative to the
    largest amplitude of any non-constant mode (a resolved circle's tail is small)."""
    amp = np.abs(np.fft.rfft(c, axis=0))[1:].max(axis=1)
    top = max(1, len(amp) // 4)
    return float(amp[-top:].max() / amp.max())


def resampled(c, K):
    """The nodal values at K nodes of the interpolant of nodal values c (K0, n) (Fourier modes added as
    zeros, or the highest dropped)."""
    W, _ = interpolation_at(len(c), 2 * np.pi * np.arange(K) / K)
    return W @ c


def trigonometric_basis(angles, degree):
    """Columns 1, cos(m a), sin(m a) for m = 1 .. degree at the angles a."""
    m = np.arange(1, degree + 1)
    a = np.asarray(angles, dtype=float)[:, None] * m[None, :]
    return np.column_stack([np.ones(len(a)), np.cos(a), np.sin(a)])


def circle_from_iterates(fil, q_ref, iterates, rho, K):
    """Nodal chart values (K, ndof) of the circle through states x_i = Phi_T^i(x_0) (near a torus), the
    i-th at angle 2 pi i rho: the least-squares trigonometric fit of degree K // 2."""
    c = fil.difference(np.asarray(iterates), q_ref)
    basis = trigonometric_basis(2 * np.pi * rho * np.arange(len(c)), K // 2)
    if len(c) < basis.shape[1]:
        raise ValueError(f"{len(c)} iterates cannot fix {basis.shape[1]} Fourier coefficients: fewer nodes or more "
                         "iterates")
    coef, *_ = np.linalg.lstsq(basis, c, rcond=None)
    fit = basis @ coef
    nodes = trigonometric_basis(2 * np.pi * np.arange(K) / K, K // 2) @ coef
    return nodes, float(np.max(np.abs(fit - c)) / max(np.max(np.abs(c - c.mean(axis=0))), 1e-300))


def recentred(fil, q_ref, c):
    """(q_ref', c') describing the same nodes in the chart about their mean: the largest rotation a chart
    coordinate holds is then about the circle's radius, not its diameter."""
    centre = fil.perturb(q_ref, c.mean(axis=0))
    return centre, fil.difference(np.array([fil.perturb(q_ref, ck) for ck in c]), centre)


def solve_circle(problem, guess, max_it=12, prefix="torus_", monitor=None):
    """Newton at the guess's parameter from the point `guess`, the phase conditions about it; stops at
    |R|_2 <= accuracy sqrt(nu) (rad). Returns (point, info) or raises SolveFailure with the reasons, also
    for a circle that collapsed onto a periodic orbit (it happened from the whirl's orbit at (pi/4, 1,
    126.4) with its Floquet vector)."""
    fil = problem.filament(guess.lam)
    anchor = guess.c
    rows = problem.phase_rows(fil, anchor)
    ctx = AssembledJacobian(lambda X: problem.jacobian(fil, anchor, rows, X))
    residual = guarded(lambda X: problem.residual_at(fil, anchor, rows, X), problem.nu, (ArithmeticError, StepFailure))
    X, info = newton_krylov(residual, problem.unknowns(guess), prefix=prefix,
                            tolerances=problem.corrector_tolerances(problem.nu), max_it=max_it, jacobian=ctx,
                            monitor=monitor, preconditioner=ctx.precondition)
    info["residual_inf"] = float(np.max(np.abs(residual(X))))
    if not info["converged"]:
        why = residual.last_failure or ctx.failure
        raise SolveFailure(f"the invariant circle did not converge ({info['snes_reason']}, KSP {info['ksp_reason']}, "
                           f"|R|_inf = {info['residual_inf']:.2e} rad after {info['iterations']} Newton steps"
                           + (f"; last failure: {why})" if why else ")"))
    point = problem.point(X, guess.lam)
    collapse = circle_collapse(problem, point)
    if collapse:
        raise SolveFailure(f"{collapse}: no torus near the start (a trajectory nearer the torus, other frequency "
                           "guesses, more nodes)")
    return point, info


def circle_collapse(problem, point):
    """Why the circle `point` is no torus, or None: its nodes lie within COLLAPSED of their mean, one state
    that the map brings back onto itself: the steady state where the flow from it over T moves it less
    than TRIVIAL_EXCURSION Newton targets (any T and rho solve there), else a periodic orbit (of period T
    or T/m: the torus shrank onto it)."""
    radius = circle_radius(point.c)
    if radius >= COLLAPSED:
        return None
    fil = problem.filament(point.lam)
    state = fil.perturb(point.q_ref, point.c.mean(axis=0))
    integrator = BDFIntegrator(fil, point.T * problem.tau / problem.steps, problem.order,
                               tol=problem.accuracy.inner_tol)
    integrator.start(state)
    moved = 0.0
    for _ in range(problem.steps):
        integrator.step()
        moved = max(moved, float(np.max(np.abs(fil.difference(integrator.q, state)))))
    if moved < TRIVIAL_EXCURSION * problem.accuracy.target:
        return (f"the circle collapsed onto the steady state (radius {radius:.1e} rad; the state moves {moved:.1e} "
                "rad over T)")
    return f"the circle collapsed onto a periodic orbit (radius {radius:.1e} rad, under {COLLAPSED:g})"


def measures(problem, point):
    """Frequencies [1/tau], the modulation fm/f1, the rotation rho in [0, 1), the tip's extent over the
    circle [a] and the circle's Fourier tail."""
    fil = problem.filament(point.lam)
    rot = point.rho % 1.0
    tips = np.array([fil.tip(x) for x in problem.states(point)])
    return {"T": point.T, "rho": rot, "f1": 1 / point.T, "f2": rot / point.T, "fm_over_f1": min(rot, 1 - rot),
            "tip_extent": (tips.max(axis=0) - tips.min(axis=0)).tolist(), "fourier_tail": fourier_tail(point.c)}


def iterates_from_trajectory(fil, tau, t, q, T, start, count, substep=5e-4):
    """States at times start + i T (tau), i < count, of a stored trajectory (frames t, q): each frame at
    or before the time flowed on to it (BDF2, steps of at most `substep` tau)."""
    out = []
    for i in range(count):
        at = start + i * T
        j = int(np.searchsorted(t, at + 1e-12)) - 1
        if j < 0 or at > t[-1] + 1e-12:
            raise ValueError(f"time {at:g} tau is outside the trajectory [{t[0]:g}, {t[-1]:g}] tau")
        gap = at - t[j]
        x = fil.canonical(q[j])
        if gap > 1e-12:
            x = flow_map(fil, x, gap * tau, max(2, int(np.ceil(gap / substep))), 2)
        out.append(x)
    return np.array(out)


def circle_radius(c):
    """The largest chart distance of a node from the nodes' mean (rad): zero on a periodic orbit."""
    return float(np.max(np.linalg.norm(c - c.mean(axis=0), axis=1)))


def first_circle(fil, tau, t, q, f1, fm, start, count, nodes, spread=0.01, trials=21):
    """(q_ref, c, T, rho, fit error): the circle through `count` iterates of a stored trajectory from
    `start` (tau), rho = fm/f1 and T on a grid about 1/f1 (relative `spread`) for the smallest fit error
    (circle_from_iterates): a spectral f1 off by 0.3 % moves 16 iterates along the flow by 5 % of a period
    and spoils the fit (at (pi/4, 1, 126.3): 0.1 -> 0.3 of the circle)."""
    rho = fm / f1

    def fitted(T):
        it = iterates_from_trajectory(fil, tau, t, q, T, start, count)
        return (*circle_from_iterates(fil, it[0], it, rho, nodes), T, it[0])

    c, err, T, first = min((fitted(1 / f1 * (1 + x)) for x in np.linspace(-spread, spread, trials)),
                           key=lambda fit: fit[1])
    q_ref, c = recentred(fil, first, c)
    return q_ref, c, T, rho, err
