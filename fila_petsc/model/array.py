"""Arrays of filaments: M filaments of one model, clamped upright at base points on the wall, each turned
about the wall normal by its angle, coupled through the one grand mobility of all their segments.

Each filament's state is its own (N, 4) quaternions in its own frame, the frame the single filament is
written in (base at the origin, rest plane (x, z)): filament m's lab positions are X_m + R_m Y(q_m), with
R_m the rotation by psi_m about z, and its loads, constraints and velocities turn by R_m alike. The model
is invariant under rotations about the wall normal and translations along the wall, so every
single-filament piece (loads, constraints, rest states) serves each filament unchanged; the filaments
meet only in the mobility (and in contact, where segments of two filaments come closer than 2.2 a).

Constrained velocities: U = M (f + G^T lam) with G U = 0, G block-diagonal (each filament's tether,
clamp and links). The multipliers solve A lam = -G M f, A = G M G^T, by conjugate gradients (A is
symmetric positive definite) preconditioned by each filament's own A_mm = G_m M_mm G_m^T, factorised
once per evaluation: the coupling enters through one matrix-free product with M (mobility_product) per
iteration. One filament is the Filament itself (the compiled core), bit for bit.
"""
import math
from dataclasses import dataclass

import numpy as np

from .filament import Filament
from .mobility import grand_mobility, mobility_product
from .params import ParameterError

LAYOUTS = ("line", "ring", "grid", "file")


@dataclass(frozen=True)
class ArrayLayout:
    """Where the filaments stand: base points `bases` ((M, 2) x, y on the wall, in a) and the angles
    `angles` (M,) [rad] by which each is turned about the wall normal (its rest plane the (x, z) plane
    turned by the angle)."""
    bases: tuple
    angles: tuple

    def __post_init__(self):
        bases = np.asarray(self.bases, dtype=float)
        angles = np.asarray(self.angles, dtype=float)
        if bases.ndim != 2 or bases.shape[1] != 2 or len(bases) < 1:
            raise ParameterError(f"array bases of shape {bases.shape}: allowed (M, 2) with M >= 1")
        if angles.shape != (len(bases),):
            raise ParameterError(f"array angles of shape {angles.shape}: allowed one per base ({len(bases)})")
        if not (np.all(np.isfinite(bases)) and np.all(np.isfinite(angles))):
            raise ParameterError("array bases and angles: allowed finite numbers")
        object.__setattr__(self, "bases", tuple(map(tuple, bases)))
        object.__setattr__(self, "angles", tuple(angles))

    @property
    def M(self):
        return len(self.bases)

    def closest_bases(self):
        """The smallest distance between two base points (a; inf for one filament)."""
        b = np.asarray(self.bases)
        if len(b) < 2:
            return math.inf
        d = np.linalg.norm(b[:, None] - b[None], axis=-1)
        return float(np.min(d[np.triu_indices(len(b), 1)]))

    @classmethod
    def line(cls, M, spacing, direction=0.0, angle=0.0):
        """M bases `spacing` apart along the wall direction `direction` [rad from x], centred on the
        origin, every filament turned by `angle`."""
        s = (np.arange(M) - 0.5 * (M - 1)) * spacing
        return cls(np.stack([s * math.cos(direction), s * math.sin(direction)], -1), np.full(M, float(angle)))

    @classmethod
    def ring(cls, M, radius, angle=0.0):
        """M bases on a circle of `radius` about the origin, filament m at polar angle 2 pi m / M and turned
        by that angle plus `angle` (angle 0: each beats radially, pi/2: along the circle), so that the
        ring is invariant under the rotation by 2 pi / M."""
        phi = 2 * np.pi * np.arange(M) / M
        return cls(np.stack([radius * np.cos(phi), radius * np.sin(phi)], -1), phi + angle)

    @classmethod
    def grid(cls, rows, cols, dx, dy, angle=0.0):
        """rows x cols bases, dx apart along x and dy along y, centred on the origin, row by row."""
        x = (np.arange(cols) - 0.5 * (cols - 1)) * dx
        y = (np.arange(rows) - 0.5 * (rows - 1)) * dy
        X, Y = np.meshgrid(x, y)
        return cls(np.stack([X.ravel(), Y.ravel()], -1), np.full(rows * cols, float(angle)))


def turn(angle):
    """The rotation by `angle` about the wall normal z (3 x 3)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ConstraintSolveFailure(ArithmeticError):
    """The array's constraint system did not converge; the message says after how many iterations."""


class FilamentArray:
    """M filaments of the model `params` at `layout`, as one model: functions of the stacked states q
    (M, N, 4) (each filament's own frame). `rtol` is the relative residual the multipliers are solved
    to, at most `maxit` conjugate-gradient iterations."""

    def __init__(self, params, layout, rtol=1e-12, maxit=500):
        if params.planar:
            raise ParameterError("planar is not available for arrays: their filaments leave a common plane")
        self.p, self.layout, self.M = params, layout, layout.M
        self.single = Filament(params)
        self.ndof = layout.M * params.ndof
        self.rtol, self.maxit = rtol, maxit
        self.R = [turn(a) for a in layout.angles]
        self.offsets = [np.array([x, y, 0.0]) for x, y in layout.bases]
        self.iterations = []        # conjugate-gradient iterations of each evaluation (its cost)
        # segment 1's centre is at dL/2 above the base: closer bases put two filaments' first segments
        # into each other
        if layout.closest_bases() < 2 * params.a:
            raise ParameterError(f"array bases {layout.closest_bases():g} a apart: allowed >= 2 a = {2 * params.a:g} "
                                 "(the filaments' first segments would overlap)")

    # -- states -------------------------------------------------------------------------
    def upright(self):
        return np.stack([self.single.upright()] * self.M)

    def arc(self, turning=None):
        return np.stack([self.single.arc(turning)] * self.M)

    def canonical(self, q):
        return np.stack([self.single.canonical(x) for x in np.reshape(q, (self.M, self.p.N, 4))])

    def perturb(self, q, w):
        w = np.reshape(w, (self.M, -1))
        return np.stack([self.single.perturb(x, wm) for x, wm in zip(q, w)])

    def difference(self, q1, q0):
        return np.concatenate([self.single.difference(a, b) for a, b in zip(q1, q0)])

    # -- geometry -----------------------------------------------------------------------
    def positions(self, q):
        """Segment centres (M, N, 3) in the lab."""
        return np.stack([self.offsets[m] + self.single.positions(q[m]) @ self.R[m].T for m in range(self.M)])

    # -- dynamics -----------------------------------------------------------------------
    def contact_forces(self, X):
        """The segment barrier between segments of different filaments closer than 2.2 a (lab, (M, N, 3)),
        as within one filament."""
        F = np.zeros_like(X)
        scale, cut = self.p.barrier * self.p.KB / self.p.a**2, 2.2 * self.p.a
        for m in range(self.M):
            for n in range(m + 1, self.M):
                r = X[m][:, None, :] - X[n][None, :, :]
                d = np.linalg.norm(r, axis=-1)
                near = d < cut
                if not near.any():
                    continue
                x = np.clip((cut**2 - d**2) / cut**2, 0.0, None)         # the core's barrier, C^3 at the cut
                fij = np.where(near[..., None], (scale * x**4 / d)[..., None] * r, 0.0)
                F[m] += fij.sum(axis=1)
                F[n] -= fij.sum(axis=0)
        return F

    def lab_operators(self, q, extra_force=None):
        """Lab centres X (M N, 3), loads f (6 M N) and each filament's G_m^T (6N, 3N+3), lab frame."""
        X = self.positions(q)
        contact = self.contact_forces(X)
        f, Gt = [], []
        for m in range(self.M):
            R6 = np.kron(np.eye(2 * self.p.N), self.R[m])
            extra = contact[m] @ self.R[m] + (0 if extra_force is None else extra_force[m])
            _, fm, Gtm = self.single.loads(q[m], extra)
            f.append(R6 @ fm)
            Gt.append(R6 @ Gtm)
        return X.reshape(-1, 3), np.concatenate(f), Gt

    def velocities(self, q, extra_force=None):
        """Constrained generalized velocities (M, N, 6) in each filament's frame and the multipliers
        (M, 3N+3); extra_force (M, N, 3) in each filament's frame."""
        q = np.reshape(q, (self.M, self.p.N, 4))
        if self.M == 1:
            U, lam = self.single.velocities(q[0], None if extra_force is None else extra_force[0])
            self.iterations.append(0)
            return U[None], lam[None]
        X, f, Gt = self.lab_operators(q, extra_force)
        p, n6 = self.p, 6 * self.p.N
        def mob(v):
            return mobility_product(X, v, p.a, p.eta, p.mobility)

        blocks = [slice(m * n6, (m + 1) * n6) for m in range(self.M)]

        def G(v):
            return np.concatenate([Gt[m].T @ v[blocks[m]] for m in range(self.M)])

        def G_transpose(lam):
            k = lam.reshape(self.M, -1)
            return np.concatenate([Gt[m] @ k[m] for m in range(self.M)])

        N = p.N
        own = [np.linalg.cholesky(Gt[m].T @ grand_mobility(X[m * N:(m + 1) * N], p.a, p.eta, p.mobility) @ Gt[m])
               for m in range(self.M)]
        nl = Gt[0].shape[1]

        def precondition(r):
            r = r.reshape(self.M, nl)
            return np.concatenate([np.linalg.solve(L.T, np.linalg.solve(L, rm)) for L, rm in zip(own, r)])

        Mf = mob(f)
        lam, its = conjugate_gradients(lambda x: G(mob(G_transpose(x))), -G(Mf), precondition, self.rtol, self.maxit)
        self.iterations.append(its)
        U = (Mf + mob(G_transpose(lam))).reshape(self.M, p.N, 2, 3)
        local = np.stack([U[m] @ self.R[m] for m in range(self.M)])        # R^T applied to each 3-vector
        return local.reshape(self.M, p.N, 6), lam.reshape(self.M, nl)

    def rhs(self, q, extra_force=None):
        """The ODE right-hand side: the angular velocities of every filament's segments 2..N in its own
        frame, filament after filament (M ndof,)."""
        U, _ = self.velocities(q, extra_force)
        return U[:, 1:, 3:6].reshape(-1)


def conjugate_gradients(A, b, precondition, rtol, maxit):
    """x with |A x - b| <= rtol |b| for a symmetric positive definite A (a function), preconditioned; and
    the iterations taken. Raises ConstraintSolveFailure beyond maxit."""
    x = np.zeros_like(b)
    r = b.copy()
    norm_b = np.linalg.norm(b)
    if norm_b == 0:
        return x, 0
    z = precondition(r)
    d = z.copy()
    rz = r @ z
    for k in range(1, maxit + 1):
        Ad = A(d)
        alpha = rz / (d @ Ad)
        x += alpha * d
        r -= alpha * Ad
        if np.linalg.norm(r) <= rtol * norm_b:
            return x, k
        z = precondition(r)
        rz, rz_old = r @ z, rz
        d = z + (rz / rz_old) * d
    raise ConstraintSolveFailure(f"the array's constraint system did not converge in {maxit} conjugate-gradient "
                                 f"iterations (relative residual {np.linalg.norm(r) / norm_b:.1e} above {rtol:g})")

