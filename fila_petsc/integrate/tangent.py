"""The derivative of the discrete BDF2 flow: tangent-linear steps along a recorded trajectory.

A step solves R(z; x_n) = 0 for z = (lambda, u_{n+1}), x_n = (q_n, u_n, Y_n, Y_{n-1}, dt). Its derivative
in a direction dx_n is the solution dz of R_z dz = -R_x dx_n. Each recorded step is linearised once at
its solution in the compiled core (step_linearise: R_z, LU-factored, and the derivatives along the new
orientations and dt; the loads and mobility differenced in pieces, never an iteration), so a direction
costs one triangular solve and a product per step, whatever the number of directions. Nothing is a
difference of the flow, so a perturbation of the start is propagated linearly however much the flow
magnifies it. Measured: 2e-11 .. 3e-10 relative to fourth-order differences of a 50-step flow
(tests/test_tangent.py).

Tangents of orientations are lab-frame rotation vectors (q -> qexp(eps w) (x) q), one row per segment."""
import numpy as np

from .. import _core
from ..model.quaternion import dexp, dexpinv, qexp, rotmat
from .bdf2 import BDF2Integrator, StepFailure


def perturb_tangent(fil, w, v, dq=None):
    """Lab rotations (N, 3) of q (+) (w + eps v) per unit eps, q itself turned by lab rotations dq (N, 3)
    where given: dexp_w(v) + R(w) dq; the base row zero."""
    W = fil.rotation_vectors(w)
    out = np.zeros((fil.p.N, 3))
    out[1:] = dexp(W, fil.rotation_vectors(v))
    if dq is not None:
        out[1:] += np.einsum("nij,nj->ni", rotmat(qexp(W)), dq[1:])
    return out


def difference_tangent(fil, r, dy, dx=None):
    """d (y (-) x) (ndof,) for lab rotations dy of y and dx of x (N, 3), r = y (-) x: since
    qexp(r + dr) = qexp(dy) qexp(r) qexp(-dx) to first order, dr = dexpinv_r(dy - R(r) dx)."""
    R = fil.rotation_vectors(r)
    d = dy[1:].copy()
    if dx is not None:
        d -= np.einsum("nij,nj->ni", rotmat(qexp(R)), dx[1:])
    d = dexpinv(R, d)
    return d[:, 1].copy() if fil.p.planar else d.ravel()


class TangentFailure(StepFailure):
    """A tangent that cannot be computed: a singular step linearisation or a non-finite tangent (a step
    failure: spread to every rank of a multiple-shooting solve alike)."""


class _RecordingIntegrator(BDF2Integrator):
    """BDF2Integrator that keeps each step's problem and solution."""

    def start(self, q0, t0=0.0):
        super().start(q0, t0)
        self.records = []

    def _solve(self, problem, z, q_out, Y_out):
        out = super()._solve(problem, z, q_out, Y_out)
        if out[0] == 0:
            self.records.append((problem, z.copy()))
        return out


class RecordedFlow:
    """The fixed-step BDF2 flow from q0 with nsteps steps of dt, every step's problem and solution kept
    and linearised on first use (n^2 + n (nu + 1) doubles a step): .q is the end state, .apply(dw0, ddt)
    the derivative of the end state (lab rotations, (N, 3)) along lab rotations dw0 of the start and a
    change ddt of the step."""

    def __init__(self, filament, q0, dt, nsteps, tol=1e-10, maxit=50):
        self.fil = filament
        integ = _RecordingIntegrator(filament, dt, tol=tol, maxit=maxit)
        integ.start(q0)
        for _ in range(nsteps):
            integ.step()
        self.q = integ.q
        self.records = integ.records
        self.linear = None

    def _linearise(self):
        fil, steps = self.fil, len(self.records)
        n, nu = fil.p.N * fil.ncomp, fil.ndof
        qn, z = np.empty((steps, fil.p.N, 4)), np.empty((steps, n))
        coeffs = np.empty((steps, 4))
        Jz, piv, Jq = np.empty((steps, n, n)), np.empty((steps, n), dtype=np.intc), np.empty((steps, n, nu + 1))
        for s, (problem, zs) in enumerate(self.records):
            qn[s], z[s], coeffs[s] = problem.qn, zs, problem.coeffs
            if _core.step_linearise(fil.core_params, problem, zs, Jz[s], piv[s], Jq[s]) != 0:
                raise TangentFailure(f"the linearisation of step {s + 1} is singular")
        self.linear = (qn, z, coeffs, Jz, piv, Jq)

    def apply(self, dw0, ddt=0.0):
        if self.linear is None:
            self._linearise()
        dw = np.ascontiguousarray(dw0, dtype=float).reshape(self.fil.p.N, 3)
        out = np.empty_like(dw)
        if _core.flow_tangent(self.fil.core_params, *self.linear, dw, float(ddt), out) != 0:
            raise TangentFailure("the tangent of the flow is not finite")
        return out
