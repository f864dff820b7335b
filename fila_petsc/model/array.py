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
from types import SimpleNamespace

import numpy as np

from .. import _core
from .filament import Filament
from .mobility import grand_mobility, mobility_product
from .params import ParameterError
from .quaternion import qexp, qmul

LAYOUTS = ("line", "ring", "grid", "file")
# an array's own continuation parameter: the distance of its closest bases [a] (ArrayLayout.scaled)
SPACING = "spacing"


@dataclass(frozen=True)
class ArrayLayout:
    """Where the filaments stand: base points `bases` ((M, 2) x, y on the wall, in a) and the angles
    `angles` (M,) [rad] by which each is turned about the wall normal (its rest plane the (x, z) plane
    turned by the angle); and which of them the fluid couples: the filaments whose bases are at most
    `cutoff` [a] apart (inf: every pair, the full model; a finite one drops the far pairs, whose
    interaction decays as d^-3 above the wall: docs/arrays.md measures what that costs in accuracy)."""
    bases: tuple
    angles: tuple
    cutoff: float = math.inf

    def __post_init__(self):
        bases = np.asarray(self.bases, dtype=float)
        angles = np.asarray(self.angles, dtype=float)
        if bases.ndim != 2 or bases.shape[1] != 2 or len(bases) < 1:
            raise ParameterError(f"array bases of shape {bases.shape}: allowed (M, 2) with M >= 1")
        if angles.shape != (len(bases),):
            raise ParameterError(f"array angles of shape {angles.shape}: allowed one per base ({len(bases)})")
        if not (np.all(np.isfinite(bases)) and np.all(np.isfinite(angles))):
            raise ParameterError("array bases and angles: allowed finite numbers")
        if not float(self.cutoff) > 0:
            raise ParameterError(f"array cutoff {self.cutoff}: allowed > 0 (inf: every pair coupled)")
        object.__setattr__(self, "bases", tuple(map(tuple, bases)))
        object.__setattr__(self, "angles", tuple(angles))
        object.__setattr__(self, "cutoff", float(self.cutoff))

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

    def scaled(self, spacing):
        """This layout stretched about its bases' centre so that its closest bases are `spacing` [a] apart
        (a line's spacing, a ring's neighbours' chord), the angles kept and the cutoff stretched alike, so
        that the same pairs stay coupled."""
        if self.M < 2:
            raise ParameterError("array spacing: a layout of one filament has none")
        if not (math.isfinite(spacing) and spacing > 0):
            raise ParameterError(f"array spacing {spacing}: allowed > 0")
        b = np.asarray(self.bases)
        centre, factor = b.mean(axis=0), spacing / self.closest_bases()
        return ArrayLayout(centre + factor * (b - centre), self.angles, self.cutoff * factor)

    def coupled(self):
        """(M, M) booleans: the pairs of filaments the fluid couples (bases at most `cutoff` apart), or None
        when it couples every pair."""
        b = np.asarray(self.bases)
        near = np.linalg.norm(b[:, None] - b[None], axis=-1) <= self.cutoff
        return None if np.all(near) else near

    def ring_symmetric(self, tol=1e-9):
        """Whether the rotation by 2 pi / M about the bases' centre moves base m onto base m + 1 (cyclically)
        and filament m's angle onto filament m + 1's: a ring (ArrayLayout.ring), whose filaments' own
        states the rotation then moves one filament on."""
        b, psi = np.asarray(self.bases), np.asarray(self.angles)
        centre, step = b.mean(axis=0), 2 * np.pi / self.M
        moved = (b - centre) @ turn(step)[:2, :2].T + centre
        turned = np.mod(np.roll(psi, -1) - psi - step + np.pi, 2 * np.pi) - np.pi
        return bool(np.max(np.abs(moved - np.roll(b, -1, axis=0))) <= tol * max(1.0, float(np.max(np.abs(b))))
                    and np.max(np.abs(turned)) <= tol)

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


class Share:
    """Which filaments of an array this process steps, and how it meets the others: the serial share
    (one process, every filament). drivers/ivp.py's RankShare splits the filaments over MPI ranks, each a
    block `own` of them, with the same calls gathering and reducing over the ranks. The step takes its
    decisions (convergence, Broyden's coefficients) from sums over the filaments in their order (`total`
    of per-filament parts), so they come out the same bits for any split."""

    def __init__(self, params, layout):
        coupled = layout.coupled()
        self.p, self.own, self.distributed = params, range(layout.M), False
        # the pairs of filaments the product couples, as the core takes them (None: every pair)
        self.coupled = None if coupled is None else np.ascontiguousarray(coupled, dtype=np.uint8)

    def product(self, X, g):
        """The coupled mobility product of loads g at the lab centres X, every particle's rows."""
        p = self.p
        return mobility_product(X, g, p.a, p.eta, p.mobility, wall_check=False, coupled=self.coupled)

    def own_product(self, X, g):
        """The rows of the product for this process's filaments."""
        return self.product(X, g)

    def gather(self, part):
        """Every filament's values from this process's (its filaments' along the first axis)."""
        return part

    def total(self, parts):
        """The sum over every filament of one value per filament (this process's `parts`), in their order."""
        return float(np.sum(parts))

    def largest(self, value):
        """The largest of `value` over the processes."""
        return value


class ConstraintSolveFailure(ArithmeticError):
    """The array's constraint system did not converge; the message says after how many iterations."""


class FilamentArray:
    """M filaments of the model `params` at `layout`, as one model: functions of the stacked states q
    (M, N, 4) (each filament's own frame). `rtol` is the relative residual the multipliers are solved
    to, at most `maxit` conjugate-gradient iterations. `share` says which filaments this process steps
    and how it meets the others (Share: all of them, alone; drivers/ivp.py's RankShare: a block of them,
    the others on other MPI ranks); the coupled mobility products are the share's."""

    def __init__(self, params, layout, rtol=1e-12, maxit=500, share=None):
        if params.planar:
            raise ParameterError("planar is not available for arrays: their filaments leave a common plane")
        self.p, self.layout, self.M = params, layout, layout.M
        self.single = Filament(params)
        self.ndof = layout.M * params.ndof
        self.nlam = layout.M * self.single.nlam
        self.ncomp = self.single.ncomp
        self.rtol, self.maxit = rtol, maxit
        self.share = share if share is not None else Share(params, layout)
        self.R = [turn(a) for a in layout.angles]
        self.offsets = [np.array([x, y, 0.0]) for x, y in layout.bases]
        self.rotations, self.lab_offsets = np.array(self.R), np.array(self.offsets)     # for the core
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
        """q1 (-) q0 filament by filament (M ndof,); q1 may carry leading axes (a stack of states)."""
        q1 = np.asarray(q1)
        return np.concatenate([self.single.difference(q1[..., m, :, :], q0[m]) for m in range(self.M)], axis=-1)

    # -- the mirror between filaments ---------------------------------------------------------
    def mirror_partners(self):
        """Filament m's image under the reflection x -> 2c - x of the wall (c the bases' mean x), for
        layouts that it maps onto themselves with every filament unturned (a line or grid along x: a
        pair's exchange symmetry); None for any other layout."""
        bases = np.asarray(self.layout.bases)
        if np.any(np.asarray(self.layout.angles) != 0.0):
            return None
        image = bases * [-1.0, 1.0] + [2.0 * bases[:, 0].mean(), 0.0]
        d = np.linalg.norm(image[:, None] - bases[None], axis=-1)
        partners = np.argmin(d, axis=1)
        close = d[np.arange(self.M), partners] <= 1e-12 * max(1.0, float(np.max(np.abs(bases))))
        return partners if np.all(close) and len(set(partners)) == self.M else None

    def mirror_parity(self, q, vectors):
        """The parity <v, P v> / <v, v> of each column of `vectors` (increments of every filament, M ndof)
        under the mirror P between filaments (mirror_partners), where the state q is itself mirror
        symmetric (its centres to 1e-9 L): +1 a mirror-symmetric mode, -1 an antisymmetric one; None
        where the layout or the state has no such mirror. P takes filament m's rotation vectors w to its
        partner as sigma w, sigma = (1, -1, -1) (the reflection of an axial vector)."""
        partners = self.mirror_partners()
        if partners is None:
            return None
        X = self.positions(np.reshape(q, (self.M, self.p.N, 4)))
        c = 2.0 * np.asarray(self.layout.bases)[:, 0].mean()
        image = X[partners] * [-1.0, 1.0, 1.0] + [c, 0.0, 0.0]
        if np.max(np.abs(image - X)) > 1e-9 * self.p.N * self.p.dL:
            return None
        V = np.reshape(vectors, (self.M, self.p.N - 1, 3, -1))
        PV = V[partners] * np.array([1.0, -1.0, -1.0])[:, None]
        return [float(np.real(np.vdot(V[..., k], PV[..., k])) / np.real(np.vdot(V[..., k], V[..., k])))
                for k in range(V.shape[-1])]

    # -- geometry -----------------------------------------------------------------------
    def positions(self, q):
        """Segment centres (M, N, 3) in the lab."""
        return np.stack([self.offsets[m] + self.single.positions(q[m]) @ self.R[m].T for m in range(self.M)])

    def tip(self, q):
        """Each filament's free end (M, 3) in the lab."""
        return np.stack([self.offsets[m] + self.single.tip(q[m]) @ self.R[m].T for m in range(self.M)])

    def curvature_energy(self, q):
        """Each filament's curvature energy (M,) [K_B/L]."""
        return np.array([self.single.curvature_energy(x) for x in q])

    # -- dynamics -----------------------------------------------------------------------
    def lab_operators(self, q, extra_force=None):
        """Lab centres X (M N, 3), loads f (6 M N; the contact between filaments included: the core's
        array_loads at no increments and no multipliers) and each filament's G_m^T (6N, 3N+3), lab frame."""
        N, n = self.p.N, self.M * self.p.N
        at_q = [SimpleNamespace(qn=np.ascontiguousarray(q[m]), Htr=np.zeros((N, 3)), Hrot=np.zeros(self.p.ndof),
                                extra_force=None if extra_force is None else np.ascontiguousarray(extra_force[m]),
                                dt=0.0, b=0.0) for m in range(self.M)]
        Y, X, f = np.empty((n, 3)), np.empty((n, 3)), np.empty(6 * n)
        _core.array_loads(self.single.core_params, at_q, self.rotations, self.lab_offsets,
                          np.zeros(self.nlam + self.ndof), Y, X, f)
        Gt = [np.kron(np.eye(2 * N), self.R[m]) @ self.single.loads(q[m])[2] for m in range(self.M)]
        return X, f, Gt

    def velocities(self, q, extra_force=None):
        """Constrained generalized velocities (M, N, 6) in each filament's frame and the multipliers
        (M nlam,), filament after filament; extra_force (M, N, 3) in each filament's frame."""
        q = np.reshape(q, (self.M, self.p.N, 4))
        if self.M == 1:
            U, lam = self.single.velocities(q[0], None if extra_force is None else extra_force[0])
            self.iterations.append(0)
            return U[None], lam
        X, f, Gt = self.lab_operators(q, extra_force)
        p, n6 = self.p, 6 * self.p.N
        if p.mobility == "rpy-wall" and np.any(X[:, 2] <= 0):       # as the core's one filament says it
            raise ArithmeticError("a segment centre is below the wall (z <= 0)")
        def mob(v):
            return self.share.product(X, v)

        blocks = [slice(m * n6, (m + 1) * n6) for m in range(self.M)]

        def G(v):
            return np.concatenate([Gt[m].T @ v[blocks[m]] for m in range(self.M)])

        def G_transpose(lam):
            k = lam.reshape(self.M, -1)
            return np.concatenate([Gt[m] @ k[m] for m in range(self.M)])

        N = p.N
        try:
            own = [np.linalg.cholesky(Gt[m].T @ grand_mobility(X[m * N:(m + 1) * N], p.a, p.eta, p.mobility) @ Gt[m])
                   for m in range(self.M)]
        except np.linalg.LinAlgError:
            raise ConstraintSolveFailure("a filament's constraint matrix G M G^T is not positive definite "
                                         "(an overlapping or degenerate state)") from None
        nl = Gt[0].shape[1]

        def precondition(r):
            r = r.reshape(self.M, nl)
            return np.concatenate([np.linalg.solve(L.T, np.linalg.solve(L, rm)) for L, rm in zip(own, r)])

        Mf = mob(f)
        lam, its = conjugate_gradients(lambda x: G(mob(G_transpose(x))), -G(Mf), precondition, self.rtol, self.maxit)
        self.iterations.append(its)
        U = (Mf + mob(G_transpose(lam))).reshape(self.M, p.N, 2, 3)
        local = np.stack([U[m] @ self.R[m] for m in range(self.M)])        # R^T applied to each 3-vector
        return local.reshape(self.M, p.N, 6), lam

    def rhs(self, q, extra_force=None):
        """The ODE right-hand side: the angular velocities of every filament's segments 2..N in its own
        frame, filament after filament (M ndof,)."""
        U, _ = self.velocities(q, extra_force)
        return U[:, 1:, 3:6].reshape(-1)


    # -- the implicit step (integrate/bdf.py) ---------------------------------------------
    # The step's unknowns are every filament's multipliers, then every filament's increments; its
    # residual is each filament's (bdf_ref.py), in its own frame, with the velocities of the coupled
    # mobility: one product with it per residual. The approximate Jacobian is each filament's own
    # (the core's, its mobility alone with the wall), block by block: the coupling enters Broyden
    # through the residual only, which keeps the factorisations O(M N^3).
    def step_storage(self, slots):
        n = self.p.N * self.ncomp
        return np.empty((slots, self.M, n, n)), np.empty((slots, self.M, n), dtype=np.intc)

    def own_problem(self, problem, m):
        """Filament m's part of an array step's problem, in its own frame (the centres' history, given in
        the lab, taken back to it: the BDF coefficients sum to 1)."""
        N, nu = self.p.N, self.p.ndof
        Htr = np.reshape(problem.Htr, (self.M, N, 3))[m]
        extra = None if problem.extra_force is None else np.ascontiguousarray(problem.extra_force[m])
        return type(problem)(qn=np.ascontiguousarray(problem.qn[m]),
                             Htr=np.ascontiguousarray((Htr - self.offsets[m]) @ self.R[m]),
                             Hrot=np.ascontiguousarray(problem.Hrot[m * nu:(m + 1) * nu]),
                             extra_force=extra, dt=problem.dt, b=problem.b)

    def own_unknowns(self, z, m):
        nl, nu = self.single.nlam, self.p.ndof
        return np.concatenate([z[m * nl:(m + 1) * nl], z[self.nlam + m * nu:self.nlam + (m + 1) * nu]])

    def step_factor(self, problem, z0, J, piv):
        for m in self.share.own:
            if self.single.step_factor(self.own_problem(problem, m), self.own_unknowns(z0, m), J[m], piv[m]):
                return 1
        return 0

    def step_checkpoint(self, J, piv):
        """Every filament's Jacobian blocks (J, piv) for a checkpoint: this process factorises its own."""
        own = slice(self.share.own.start, self.share.own.stop)
        return (np.moveaxis(self.share.gather(np.moveaxis(J[:, own], 1, 0)), 0, 1),
                np.moveaxis(self.share.gather(np.moveaxis(piv[:, own], 1, 0)), 0, 1))

    def step_states(self, problem, z):
        """The new orientations (M, N, 4) of the increments in z about problem.qn."""
        u = z[self.nlam:].reshape(self.M, self.p.N - 1, 3)
        q = np.array(problem.qn, dtype=float)
        q[:, 1:] = qmul(qexp(u), q[:, 1:])
        return q

    def step_residual(self, problem, z, own=None):
        """The array step's residual at z, filament after filament, each (N ncomp,) in its own frame (the
        core's array_residual, on one process: its product the serial share's); `own` the filaments' own
        problems, if made already."""
        R = np.empty(self.M * self.p.N * self.ncomp)
        own = own or [self.own_problem(problem, m) for m in range(self.M)]
        _core.array_residual(self.single.core_params, own, self.rotations, self.lab_offsets, np.ascontiguousarray(z),
                             R, self.share.coupled)
        return R

    def shared_residual(self, own, z):
        """The residual of this process's filaments (their problems `own`, unknowns z: their multipliers,
        then their increments) among every filament: their centres gathered, their loads and the others'
        into the coupled product, its rows for them back."""
        block = slice(self.share.own.start, self.share.own.stop)
        rot, off, n = self.rotations[block], self.lab_offsets[block], len(own) * self.p.N
        Y, X, g = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 6))
        args = (self.single.core_params, own, rot)
        if own:                                                   # a rank may hold no filament
            _core.array_loads(*args, off, z, Y, X, g)             # for X: the contact is taken below
        N = self.p.N                                              # gathered filament by filament
        X_all = self.share.gather(X.reshape(len(own), 3 * N)).reshape(-1, 3)
        if own:
            _core.array_part_loads(*args, self.lab_offsets, self.share.own.start, X_all, z, Y, g)
        U = self.share.own_product(X_all, self.share.gather(g.reshape(len(own), 6 * N)).reshape(-1))
        R = np.empty(len(own) * self.p.N * self.ncomp)
        if own:
            _core.array_finish(*args, off, z, Y, U, R)
        return R

    def jacobian_solve(self, J, piv, r, blocks):
        """J0^{-1} r on the filaments `blocks` (r theirs, filament after filament), in the unknowns' order
        (their multipliers, then their increments)."""
        n, nl, nu, k = self.p.N * self.ncomp, self.single.nlam, self.p.ndof, len(blocks)
        out = np.empty_like(r)
        for j, m in enumerate(blocks):
            block = r[j * n:(j + 1) * n].copy()         # solved in place
            _core.lu_solve(n, J[m], piv[m], block)
            out[j * nl:(j + 1) * nl] = block[:nl]
            out[k * nl + j * nu:k * nl + (j + 1) * nu] = block[nl:]
        return out

    def dot(self, a, b):
        """a . b over every filament's unknowns (a, b this process's: their multipliers, then their
        increments), summed filament by filament in their order."""
        k, nl, nu = len(self.share.own), self.single.nlam, self.p.ndof
        parts = np.einsum("ij,ij->i", a[:k * nl].reshape(k, nl), b[:k * nl].reshape(k, nl))
        parts += np.einsum("ij,ij->i", a[k * nl:].reshape(k, nu), b[k * nl:].reshape(k, nu))
        return self.share.total(parts)

    def step_solve(self, problem, z, J, piv, tol, maxit, q_out, Y_out):
        """Good Broyden (bdf_ref.broyden: Kelley's recursion on the inverse update) from z (in/out) on
        the block factorisation, each process on its filaments (share.own) with the coupled residual;
        (status, iterations, |R|_inf) as Filament.step_solve; q_out (M, N, 4) and Y_out (M, N, 3, lab) the
        new state, every filament's."""
        if self.M == 1:
            status = self.single.step_solve(self.own_problem(problem, 0), z, J[0], piv[0], tol, maxit, q_out[0],
                                            Y_out[0])
            Y_out[0] = self.offsets[0] + Y_out[0] @ self.R[0].T
            return status
        blocks, nl = self.share.own, self.single.nlam
        own = [self.own_problem(problem, m) for m in blocks]      # the same for every iteration
        if self.share.distributed:            # this process's unknowns: its multipliers, its increments
            zo = np.concatenate([z[blocks.start * nl:blocks.stop * nl],
                                 z[self.nlam + blocks.start * self.p.ndof:self.nlam + blocks.stop * self.p.ndof]])
        else:
            zo = z

        def residual():
            return self.shared_residual(own, zo) if self.share.distributed else self.step_residual(problem, z, own)
        r = residual()
        steps, rn = [], self.share.largest(float(np.max(np.abs(r), initial=0.0)))
        s = -self.jacobian_solve(J, piv, r, blocks)
        for it in range(1, maxit + 1):
            zo += s
            steps.append(s)
            r = residual()
            rn = self.share.largest(float(np.max(np.abs(r), initial=0.0)))
            if not math.isfinite(rn):
                return 2, it, rn
            if rn <= tol:
                if self.share.distributed:
                    k = len(blocks)
                    z[:self.nlam] = self.share.gather(zo[:k * nl].reshape(k, nl)).reshape(-1)
                    z[self.nlam:] = self.share.gather(zo[k * nl:].reshape(k, self.p.ndof)).reshape(-1)
                q_out[...] = self.step_states(problem, z)
                Y_out[...] = self.positions(q_out)
                return 0, it, rn
            v = -self.jacobian_solve(J, piv, r, blocks)
            for k in range(len(steps) - 1):
                v += steps[k + 1] * (self.dot(steps[k], v) / self.dot(steps[k], steps[k]))
            last = steps[-1]
            s = v / (1.0 - self.dot(last, v) / self.dot(last, last))
        return 1, maxit, rn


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

