"""The derivative of the discrete BDF flows: tangent-linear steps along a recorded trajectory.

A step solves R(z; x_n) = 0 for z = (lambda, u_{n+1}), x_n = (the orientation sets its formula's history
holds, dt). Its derivative in a direction dx_n is the solution dz of R_z dz = -R_x dx_n: the new
orientations enter through R_q, the older sets through the history (their centres' sum, and their chart
offsets W_j = q^{n-j} (-) q^n, turned as dW_j = dexpinv_W(dw_j - R(W) dw_0)). Each recorded step is
linearised once at its solution in the compiled core (step_linearise: R_z, LU-factored, and the derivatives along the new
orientations and dt; the loads and mobility differenced in pieces, never an iteration), so a direction
costs one triangular solve and a product per step, whatever the number of directions. Nothing is a
difference of the flow, so a perturbation of the start is propagated linearly however much the flow
magnifies it. The extrapolated backward-Euler start is differentiated level by level and through its
chart combination. Measured: 2e-11 .. 3e-10 relative to fourth-order differences of a 50-step flow, of
every order (tests/test_tangent.py).

Tangents of orientations are lab-frame rotation vectors (q -> qexp(eps w) (x) q), one row per segment."""
import numpy as np

from .. import _core
from ..model.quaternion import dexp, dexpinv, qexp, rotmat
from .bdf import BDFIntegrator, StepFailure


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


def _linearise(fil, steps):
    """The arrays flow_tangent reads for a list of FormulaSteps, each step linearised at its solution."""
    count, n, nu, kmax = len(steps), fil.p.N * fil.ncomp, fil.ndof, _core.BDF_MAX
    qn, z = np.empty((count, fil.p.N, 4)), np.empty((count, n))
    orders, coeffs = np.empty(count, dtype=np.intc), np.zeros((count, kmax))
    offsets = np.zeros((count, kmax - 1, nu))
    Jz, piv, Jq = np.empty((count, n, n)), np.empty((count, n), dtype=np.intc), np.empty((count, n, nu + 1))
    for s, st in enumerate(steps):
        qn[s], z[s], orders[s] = st.problem.qn, st.z, st.order
        coeffs[s, :st.order] = st.a
        offsets[s, :st.order - 1] = st.offsets
        if _core.step_linearise(fil.core_params, st.problem, st.z, Jz[s], piv[s], Jq[s]) != 0:
            raise TangentFailure(f"the linearisation of step {s + 1} is singular")
    return qn, z, orders, coeffs, offsets, Jz, piv, Jq


def _flow_tangent(fil, linear, sets, ddt):
    out = np.empty((fil.p.N, 3))
    if _core.flow_tangent(fil.core_params, *linear, np.ascontiguousarray(sets), float(ddt), out) != 0:
        raise TangentFailure("the tangent of the flow is not finite")
    return out


class RecordedFlow:
    """The fixed-step BDF flow of the given order from q0 with nsteps steps of dt, every step's problem
    and solution kept and linearised on first use (n^2 + n (nu + 1) doubles a step): .q is the end state,
    .apply(dw0, ddt) the derivative of the end state (lab rotations, (N, 3)) along lab rotations dw0 of
    the start and a change ddt of the step. The start's extrapolated backward-Euler steps are
    differentiated level by level and through their chart combination."""

    def __init__(self, filament, q0, dt, nsteps, order=2, tol=1e-10, maxit=50):
        self.fil = filament
        integ = BDFIntegrator(filament, dt, order, tol=tol, maxit=maxit, record=True)
        integ.start(q0)
        for _ in range(nsteps):
            integ.step()
        self.q = integ.q
        self.start_steps, self.steps = integ.recorded_start, integ.recorded_steps
        self.linear = None

    def _linearise(self):
        fil = self.fil
        start = [[_linearise(fil, level) for level in st.levels] for st in self.start_steps]
        self.linear = (start, _linearise(fil, self.steps) if self.steps else None)

    def apply(self, dw0, ddt=0.0):
        if self.linear is None:
            self._linearise()
        fil, (start, formula) = self.fil, self.linear
        sets = [np.ascontiguousarray(dw0, dtype=float).reshape(fil.p.N, 3)]
        for st, levels in zip(self.start_steps, start):
            dy = [_flow_tangent(fil, lin, sets[0][None], ddt / j) for j, lin in enumerate(levels, 1)]
            if len(dy) > 1:
                ds = sum(c * difference_tangent(fil, r, dyj, dy[-1]) for c, r, dyj in zip(st.weights, st.offsets, dy))
                dy[-1] = perturb_tangent(fil, st.correction, ds, dy[-1])
            sets.insert(0, dy[-1])
        if formula is None:
            return sets[0]
        return _flow_tangent(fil, formula, np.array(sets[:int(formula[2][0])]), ddt)
