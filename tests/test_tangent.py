"""Tangent-linear derivatives of the discrete flow and of the shooting residual against differences of
the maps themselves (fourth order, converged in their step), 3D and planar."""
import dataclasses

import numpy as np
import pytest

from conftest import lu_product
from fila_petsc import _core
from fila_petsc.integrate.bdf import BDFIntegrator, flow_map
from fila_petsc.integrate.tangent import RecordedFlow
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.quaternion import qexp, qmul, rotmat
from fila_petsc.problems.periodic import PeriodicProblem
from fila_petsc.problems.point import Point
from fila_petsc.solvers.differences import CentralDifferenceJacobian

STEPS, DURATION = 50, 0.05     # tau


def fourth_order(fun, h):
    return (8 * (fun(h) - fun(-h)) - (fun(2 * h) - fun(-2 * h))) / (12 * h)


def moving_state(fil, tau, seed=1):
    """A state of the driven filament after 0.6 tau from a perturbed upright one (moving, not steady)."""
    q = fil.perturb(fil.upright(), 1e-2 * np.random.default_rng(seed).standard_normal(fil.ndof))
    integ = BDFIntegrator(fil, 0.002 * tau)
    integ.start(q)
    for _ in range(300):
        integ.step()
    return integ.q


@pytest.fixture(scope="module", params=[(0.0, False), (3 * np.pi / 4, False), (0.0, True)],
                ids=["3d", "3d-curved", "planar"])
def flow(request):
    kappa0, planar = request.param
    problem = PeriodicProblem(FilamentParams(f=40.0, kappa0=kappa0, planar=planar), steps=STEPS)
    fil = problem.filament()
    q0 = moving_state(fil, problem.tau)
    dt = DURATION * problem.tau / STEPS
    return fil, q0, dt, RecordedFlow(fil, q0, dt, STEPS, tol=1e-13)


@pytest.mark.parametrize("mobility, planar, kappa0", [("rpy-wall", False, 3 * np.pi / 4), ("rpy", False, 0.0),
                                                     ("local", False, 0.0), ("rpy-wall", True, 0.0)])
def test_step_linearisation_matches_differences_of_the_step_residual(mobility, planar, kappa0):
    """R_z (every column) and R_q, R_dt along a random turn of q^n and a change of dt: the pieces the
    core differentiates apart (loads, mobility, arm, dexp) against differences of the residual whole."""
    problem = PeriodicProblem(FilamentParams(f=40.0, kappa0=kappa0, planar=planar, mobility=mobility), steps=STEPS)
    fil = problem.filament()
    rec = RecordedFlow(fil, moving_state(fil, problem.tau), DURATION * problem.tau / STEPS, 5, tol=1e-13)
    step, z = rec.steps[-1].problem, rec.steps[-1].z
    n, nu, nl = len(z), fil.ndof, fil.nlam
    Jz, piv, Jq = np.empty((n, n)), np.empty(n, dtype=np.intc), np.empty((n, nu + 1))
    assert _core.step_linearise(fil.core_params, step, z, Jz, piv, Jq) == 0

    def residual(prob, zz):
        out = np.empty(n)
        _core.step_residual(fil.core_params, prob, zz, out)
        return out
    Rz = np.column_stack([fourth_order(lambda h: residual(step, z + h * np.eye(n)[j]), 1e-4) for j in range(n)])
    assert np.max(np.abs(lu_product(Jz, piv) - Rz)) < 1e-8 * np.max(np.abs(Rz))     # measured 9e-12 .. 1.3e-11

    rng = np.random.default_rng(5)
    dw = rng.standard_normal((fil.p.N, 3))
    dw[0] = 0
    if planar:
        dw[:, [0, 2]] = 0
    ddt = 0.3 * step.dt

    def moved(h):
        qn = step.qn.copy()
        qn[1:] = qmul(qexp(h * dw[1:]), qn[1:])
        return residual(dataclasses.replace(step, qn=qn, dt=step.dt + h * ddt), z)
    u = fil.rotation_vectors(z[nl:])
    dtheta = np.einsum("nij,nj->ni", rotmat(qexp(u)), dw[1:])          # the turn seen at q^{n+1}
    dtheta = dtheta[:, 1] if planar else dtheta.ravel()
    ref = fourth_order(moved, 1e-4)
    assert np.linalg.norm(Jq[:, :nu] @ dtheta + Jq[:, nu] * ddt - ref) < 1e-8 * np.linalg.norm(ref)


def test_flow_tangent_matches_differences_of_the_map(flow):
    fil, q0, dt, rec = flow
    v = np.random.default_rng(2).standard_normal(fil.ndof)
    dw0 = np.vstack([np.zeros(3), fil.rotation_vectors(v)])
    d = rec.apply(dw0)
    d = d[1:, 1] if fil.p.planar else d[1:].ravel()
    ref = fourth_order(lambda h: fil.difference(flow_map(fil, fil.perturb(q0, h * v), dt * STEPS, STEPS, tol=1e-13),
                                                rec.q), 1e-3)
    assert np.linalg.norm(d - ref) < 1e-8 * np.linalg.norm(ref)      # measured 2e-11 .. 2e-10


def test_step_derivative_matches_differences_of_the_map(flow):
    fil, q0, dt, rec = flow
    d = rec.apply(np.zeros((fil.p.N, 3)), ddt=dt)
    d = d[1:, 1] if fil.p.planar else d[1:].ravel()
    ref = fourth_order(lambda e: fil.difference(flow_map(fil, q0, (1 + e) * dt * STEPS, STEPS, tol=1e-13), rec.q),
                       5e-3)
    assert np.linalg.norm(d - ref) < 1e-7 * np.linalg.norm(ref)      # measured 1e-10


@pytest.mark.parametrize("order", [3, 4, 5])
def test_higher_order_flow_tangent_matches_differences_of_its_map(flow, order):
    """BDF3..5: the extrapolated backward-Euler start (levels and chart combination) and the formula's
    longer history (older sets through their chart offsets), along a turn of the start and of the step."""
    fil, q0, dt, _ = flow
    rec = RecordedFlow(fil, q0, dt, STEPS, order, tol=1e-13)
    v = np.random.default_rng(6).standard_normal(fil.ndof)
    d = rec.apply(np.vstack([np.zeros(3), fil.rotation_vectors(v)]), ddt=0.3 * dt)
    d = d[1:, 1] if fil.p.planar else d[1:].ravel()

    def moved(h):
        end = flow_map(fil, fil.perturb(q0, h * v), (1 + 0.3 * h) * dt * STEPS, STEPS, order, tol=1e-13)
        return fil.difference(end, rec.q)
    ref = fourth_order(moved, 1e-3)
    assert np.linalg.norm(d - ref) < 1e-8 * np.linalg.norm(ref)


@pytest.mark.parametrize("segments", [1, 4])
def test_shooting_jacobian_matches_differences_of_the_residual(segments):
    """The chart derivatives, the period column and the phase row, away from the base (X != 0)."""
    problem = PeriodicProblem(FilamentParams(f=40.0), steps=40, segments=segments)
    fil = problem.filament()
    rng = np.random.default_rng(3)
    point = problem.with_stations(Point(moving_state(fil, problem.tau), 0.1, 40.0))
    stations, fhat = problem.stations(point), problem.flow_normal(fil, point.q)
    X = np.append(1e-3 * rng.standard_normal(problem.nu - 1), 0.1)

    def residual(Y):
        return problem.shooting_residual(fil, stations, fhat, Y)
    tangent = problem.newton_jacobian(fil, point, residual)
    tangent.set_base(X)
    ref = CentralDifferenceJacobian(residual, 1e-3, order=4)
    ref.set_base(X)
    V = rng.standard_normal(problem.nu)
    assert np.linalg.norm(tangent.apply(V) - ref.apply(V)) < 1e-8 * np.linalg.norm(ref.apply(V))  # 1e-10
