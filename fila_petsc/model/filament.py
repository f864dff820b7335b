"""The filament problem, compiled: loads, constrained velocities and the ODE right-hand side.

`Filament` wraps a FilamentParams for the compiled core; the shape and its measures, off the hot path,
come from geometry.py, which also documents the layouts.
"""
import numpy as np

from .. import _core
from . import geometry
from .params import FilamentParams
from .quaternion import qexp, qmul


class Filament:
    """The problem layer: a parameter set and functions of the segment quaternions q (N, 4)."""

    def __init__(self, params: FilamentParams):
        self.p = p = params
        self.core_params = _core.params(params)   # read by name once; params is frozen
        self.ncomp = 3 if p.planar else 6
        self.nlam = len(geometry.constraint_layout(p.N, p.planar))
        self.ndof = p.ndof

    # -- states ---------------------------------------------------------------------------
    def upright(self):
        return geometry.upright(self.p)

    def arc(self, turning=None):
        return geometry.arc(self.p, turning)

    def canonical(self, q):
        """Unit quaternions with the base clamped and neighbours in one hemisphere (q_i . q_i+1 >= 0)."""
        q = np.array(q, dtype=float).reshape(self.p.N, 4)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q[0] = geometry.Q_REF
        for i in range(1, len(q)):
            if q[i] @ q[i - 1] < 0:
                q[i] = -q[i]
        return q

    def rotation_vectors(self, w):
        """Lie-algebra vectors (N-1, 3) of a state increment w (ndof,)."""
        w = np.asarray(w, dtype=float)
        return np.outer(w, geometry.Y_HAT) if self.p.planar else w.reshape(-1, 3)

    def perturb(self, q, w):
        """q (+) w: rotate the free segments by qexp(w_i) in the lab frame."""
        out = q.copy()
        out[1:] = qmul(qexp(self.rotation_vectors(w)), q[1:])
        return out

    def difference(self, q1, q0):
        """q1 (-) q0: the increments w with q1 = q0 (+) w (the Lie-algebra difference, in the hemisphere
        of the shorter rotation); q1 may carry leading axes (a stack of states, each differenced from q0)."""
        q1, q0 = np.ascontiguousarray(q1, dtype=float), np.ascontiguousarray(q0, dtype=float)
        lead = q1.shape[:-2]
        out = np.empty(lead + (self.ndof,))
        _core.difference(self.core_params, int(np.prod(lead, dtype=int)), q1, q0, out)
        return out

    # -- the mirror symmetry of the rest plane ---------------------------------------------
    # The reflection y -> -y maps the model to itself (the rest curvature, the base and the wall lie in
    # the (x, z) plane). On the frames it acts as the rotation by pi about y (quaternion conjugation by
    # j): t and nu are reflected, mu reflected and reversed, so the frame stays right-handed. Increments
    # and velocities, axial vectors, transform alike: (wx, wy, wz) -> (-wx, wy, -wz).
    _MIRROR_Q = np.array([1.0, -1.0, 1.0, -1.0])
    _MIRROR_W = np.array([-1.0, 1.0, -1.0])

    def mirror(self, q):
        """The reflected state S q (3D model; S S = identity)."""
        return q * self._MIRROR_Q

    def mirror_increments(self, w):
        """The increments of S q (+) w about S q: sigma w = (-wx, wy, -wz) per segment (w (..., ndof))."""
        w = np.asarray(w)
        return (w.reshape(w.shape[:-1] + (-1, 3)) * self._MIRROR_W).reshape(w.shape)

    # -- dynamics -------------------------------------------------------------------------
    def velocities(self, q, extra_force=None):
        """Constrained generalized velocities (N, ncomp) and multipliers (nlam,)."""
        q = np.ascontiguousarray(q, dtype=float)
        U = np.empty((self.p.N, self.ncomp))
        lam = np.empty(self.nlam)
        ef = None if extra_force is None else np.ascontiguousarray(extra_force, dtype=float)
        _core.velocities(self.core_params, q, ef, U, lam)
        return U, lam

    def loads(self, q, extra_force=None):
        """What the filament brings to a coupled system besides the mobility: its centres (N, 3), its
        loads other than the constraint reactions (N ncomp, compact: [F_1, T_1, F_2, ...]) and G^T
        (N ncomp, nlam), the loads of unit multipliers (tether, clamp, links)."""
        q = np.ascontiguousarray(q, dtype=float)
        ef = None if extra_force is None else np.ascontiguousarray(extra_force, dtype=float)
        n = self.p.N * self.ncomp
        Y, f, Gt = np.empty((self.p.N, 3)), np.empty(n), np.empty((n, self.nlam))
        _core.loads(self.core_params, q, ef, Y, f, Gt)
        return Y, f, Gt

    def rhs(self, q, extra_force=None):
        """ODE right-hand side: angular velocities of segments 2..N (ndof,), lab frame."""
        U, _ = self.velocities(q, extra_force)
        return U[1:, 2].copy() if self.p.planar else U[1:, 3:6].ravel()

    # -- the implicit step (integrate/bdf.py): its approximate Jacobians and Broyden, compiled --------
    def step_storage(self, slots):
        """Room for `slots` factorised approximate Jacobians of the step and their pivots."""
        n = self.p.N * self.ncomp
        return np.empty((slots, n, n)), np.empty((slots, n), dtype=np.intc)

    def step_factor(self, problem, z0, J, piv):
        """The step's approximate Jacobian at z0, LU-factored into J, piv; 0, or 1 if singular."""
        return _core.step_factor(self.core_params, problem, z0, J, piv)

    def step_solve(self, problem, z, J, piv, tol, maxit, q_out, Y_out):
        """Broyden from z (in/out) on the factorisation J, piv: (status, iterations, |R|_inf); status 0
        converged (q_out, Y_out the new orientations and centres), 1 not in maxit, 2 non-finite."""
        return _core.step_solve(self.core_params, problem, z, J, piv, tol, maxit, q_out, Y_out)

    def step_checkpoint(self, J, piv):
        """The factorisations (J, piv) as a checkpoint holds them: these."""
        return J, piv

    # -- measures -------------------------------------------------------------------------
    def positions(self, q):
        """Segment centres (N, 3)."""
        return geometry.positions(self.p, q)

    def tangents(self, q):
        """Segment tangents (N, 3), unit vectors."""
        return geometry.tangents(q)

    def tip(self, q):
        return geometry.tip(self.p, q)

    def curvature_energy(self, q):
        return geometry.curvature_energy(self.p, q)

    def elastic_energy(self, q):
        return geometry.bending_energy(self.p, q)
