"""The dynamics of the filament of docs/model.md in plain NumPy: the readable reference.

Everything here is a function of the parameters and the segment quaternions q (N, 4); q[0] is the
clamped base. The compiled core (fila_petsc/_core.c) computes the same tangents, centres, loads,
constraints and velocities for speed and is tested against these to round-off. The shape's other
measures, the rest states and the layouts of the unknowns are in geometry.py.
"""
import numpy as np

from .geometry import Y_HAT, component_layout, constraint_layout, strains
from .mobility_ref import grand_mobility
from .quaternion import rotmat


def frames(q):
    R = rotmat(q)
    return R[..., :, 0], R[..., :, 1], R[..., :, 2]


def positions(p, q):
    """Centres from the robot-arm constraint, Y_1 = (dL/2) z."""
    t = frames(q)[0]
    steps = 0.5 * p.dL * (t[:-1] + t[1:])
    Y = np.zeros((p.N, 3))
    Y[0, 2] = 0.5 * p.dL
    Y[1:] = Y[0] + np.cumsum(steps, axis=0)
    return Y


def link_moments(p, q):
    """Internal moments M_{i+1/2} (N-1, 3), lab frame."""
    b, qm = strains(p, q)
    R = rotmat(qm)
    k, kt, bj = (np.array(x) for x in (p.link_stiffness, p.link_twist, p.link_beta))      # per link
    if p.frame == "material":
        body = np.stack([p.KT * kt * b[:, 0], p.KB * k * (b[:, 1] - p.kappa_strain),
                         p.beta * bj * p.KB * k * b[:, 2]], -1)
        return np.einsum("nij,nj->ni", R, body)
    body = np.stack([p.KT * kt * b[:, 0], p.KB * k * b[:, 1], p.beta * bj * p.KB * k * b[:, 2]], -1)
    return np.einsum("nij,nj->ni", R, body) - (p.KB * k * p.kappa_strain)[:, None] * Y_HAT


def barrier_force(s, cutoff, strength):
    """Contact repulsion of strength * ((c^2 - d^2)/c^2)^4 for d < c: smooth (C^3), zero beyond c."""
    x = np.clip((cutoff**2 - s**2) / cutoff**2, 0.0, None)
    return strength * x**4


def barrier_forces(p, Y):
    """Wall barrier on centres below 1.1 a, and segment barrier between non-neighbours closer than 2.2 a."""
    F = np.zeros_like(Y)
    scale = p.barrier * p.KB / p.a**2
    F[:, 2] += barrier_force(Y[:, 2], 1.1 * p.a, scale)
    i, j = np.triu_indices(p.N, 2)
    r = Y[i] - Y[j]
    d = np.linalg.norm(r, axis=-1)
    mag = barrier_force(d, 2.2 * p.a, scale)
    fij = (mag / d)[:, None] * r
    np.add.at(F, i, fij)
    np.add.at(F, j, -fij)
    return F


def external_loads(p, q, extra_force=None):
    """Forces and torques (N, 3) other than the constraint reactions."""
    Y = positions(p, q)
    t = frames(q)[0]
    F = barrier_forces(p, Y)
    F[-1] -= p.follower_magnitude * t[-1]
    if extra_force is not None:
        F += extra_force
    T = np.zeros_like(F)
    M = link_moments(p, q)
    T[:-1] += M
    T[1:] -= M
    return F, T


def constraint_matrix(p, q):
    """G^T (6N, 3N+3): columns are the loads of unit multipliers (tether, clamp, links)."""
    N = p.N
    t = frames(q)[0]
    G = np.zeros((N, 6, 3 * N + 3))
    G[0, 0:3, 0:3] = np.eye(3)
    G[0, 3:6, 3:6] = np.eye(3)
    h = 0.5 * p.dL
    for i in range(N - 1):
        for c in range(3):
            k = 6 + 3 * i + c
            e = np.eye(3)[c]
            G[i, c, k] -= 1.0
            G[i + 1, c, k] += 1.0
            G[i, 3:6, k] -= h * np.cross(t[i], e)
            G[i + 1, 3:6, k] -= h * np.cross(t[i + 1], e)
    return G.reshape(6 * N, 3 * N + 3)


def compact(p, x6):
    """Restrict a (N, 6) array of generalized velocities or loads to the model's components."""
    return x6[:, component_layout(p.planar)]


def reduced_operators(p, q):
    """Mobility and constraint matrix restricted to the model's components and multipliers."""
    comp = (6 * np.arange(p.N)[:, None] + component_layout(p.planar)).ravel()
    M = grand_mobility(positions(p, q), p.a, p.eta, p.mobility)[np.ix_(comp, comp)]
    Gt = constraint_matrix(p, q)[np.ix_(comp, constraint_layout(p.N, p.planar))]
    return M, Gt


def velocities(p, q, extra_force=None):
    """Constrained generalized velocities (N, ncomp) and multipliers: U = M (F + G^T lambda), G U = 0."""
    M, Gt = reduced_operators(p, q)
    F, T = external_loads(p, q, extra_force)
    fext = compact(p, np.hstack([F, T])).ravel()
    mf = M @ fext
    lam = -np.linalg.solve(Gt.T @ M @ Gt, Gt.T @ mf)
    U = mf + M @ (Gt @ lam)
    return U.reshape(p.N, -1), lam


def rhs(p, q, extra_force=None):
    """The ODE right-hand side in the Lie algebra: Omega_i of the free segments, flattened."""
    U, _ = velocities(p, q, extra_force)
    return U[1:, 2].copy() if p.planar else U[1:, 3:6].ravel()

