"""The filament's shape from its segment quaternions q (N, 4), in NumPy: the base orientation, the rest
states, tangents, centres, tip, link strains and energies, and the layouts of the unknowns.

q[0] is the clamped base. The compiled core computes tangents and centres of its own inside a step;
these serve everything else (the integrator's first centres among them). filament_ref.py builds on this
module and keeps its own tangents and centres, the reference for the core's; tests check that the two
agree bit for bit.

Layouts. A segment's generalized velocity has `ncomp` components: (Vx, Vy, Vz, Wx, Wy, Wz) in 3D, or
(Vx, Vz, Wy) in the planar model, whose motion is confined to the (x, z) plane. Constraint
multipliers are ordered tether force, clamp torque, then one force per link, each restricted to the
same in-plane components in the planar model.
"""
import numpy as np

from .quaternion import qconj, qexp, qmul, qsqrt

Q_REF = np.array([1.0, 0.0, -1.0, 0.0]) / np.sqrt(2.0)   # (t, mu, nu) = (z, y, -x) at the base
Y_HAT = np.array([0.0, 1.0, 0.0])


def component_layout(planar):
    """Indices into a segment's 6 components (V, W) that the model keeps."""
    return np.array([0, 2, 4]) if planar else np.arange(6)


def constraint_layout(N, planar):
    """Indices of the kept multipliers among the 3N + 3 of the 3D model."""
    per = [0, 2] if planar else [0, 1, 2]
    clamp = [4] if planar else [3, 4, 5]
    links = [6 + 3 * i + c for i in range(N - 1) for c in per]
    return np.array(per + clamp + links)


def upright(p):
    return np.tile(Q_REF, (p.N, 1))


def arc(p, turning=None):
    """Exact discrete arc: neighbours differ by a rotation phi about y with 4 sin(phi/4)/dL = strain."""
    strain = p.kappa_strain if turning is None else turning / ((p.N - 1) * p.dL)
    phi = 4 * np.arcsin(strain * p.dL / 4)
    angles = phi * np.arange(p.N)
    return qmul(qexp(angles[:, None] * Y_HAT), np.broadcast_to(Q_REF, (p.N, 4)))


def off_plane(q):
    """How far the frames q (N, 4) are from the (x, z) plane: the largest component, about x or z, of
    their rotations from the base frame (a planar state turns about y only). Radians, to first order."""
    r = qmul(q, qconj(np.broadcast_to(Q_REF, q.shape)))
    return float(np.max(np.abs(r[:, [1, 3]])))


def onto_plane(q):
    """The planar frames nearest q: their rotations from the base frame kept about y only."""
    r = qmul(q, qconj(np.broadcast_to(Q_REF, q.shape)))
    r[:, [1, 3]] = 0.0
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    return qmul(r, np.broadcast_to(Q_REF, q.shape))


def tangents(q):
    """Tangents t = R(q) e_x (..., 3): the first column of rotmat(q), by the same arithmetic."""
    w, x, y, z = (q[..., k] for k in range(4))
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1)


def positions(p, q):
    """Centres (N, 3) from the robot-arm constraint, Y_1 = (dL/2) z."""
    t = tangents(q)
    Y = np.zeros((p.N, 3))
    Y[0, 2] = 0.5 * p.dL
    Y[1:] = Y[0] + np.cumsum(0.5 * p.dL * (t[:-1] + t[1:]), axis=0)
    return Y


def tip(p, q):
    """Free end of the filament: Y_N + (dL/2) t_N."""
    return positions(p, q)[-1] + 0.5 * p.dL * tangents(q[-1])


def strains(p, q):
    """Link strains b (N-1, 3) = (twist, bend about mu, bend about nu) and midpoint quaternions."""
    qm = qmul(qsqrt(qmul(q[1:], qconj(q[:-1]))), q[:-1])
    b = 2 * qmul(qconj(qm), q[1:] - q[:-1])[:, 1:] / p.dL
    return b, qm


def bending_energy(p, q):
    """Elastic energy sum_links (dL/2)(K_T kt_j b1^2 + K_B k_j (b2 - k)^2 + beta b_j K_B k_j b3^2), code
    units (k_j, kt_j, b_j the profiles: FilamentParams.link_stiffness, link_twist, link_beta)."""
    b, _ = strains(p, q)
    k = p.kappa_strain
    kj, kt, bj = (np.array(x) for x in (p.link_stiffness, p.link_twist, p.link_beta))
    return 0.5 * p.dL * np.sum(p.KT * kt * b[:, 0]**2 + p.KB * kj * (b[:, 1] - k)**2
                               + p.beta * bj * p.KB * kj * b[:, 2]**2)


def curvature_energy(p, q):
    """int 1/2 kappa^2 ds with kappa the local curvature (not relative to kappa0), in K_B / L."""
    b, _ = strains(p, q)
    return 0.5 * p.dL * np.sum(b[:, 1]**2 + b[:, 2]**2) * p.L
