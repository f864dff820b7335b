"""Unit quaternions, scalar first, vectorised over leading axes (NumPy reference)."""
import numpy as np


def qmul(p, q):
    """Hamilton product p (x) q."""
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    return np.concatenate([p0 * q0 - np.sum(pv * qv, -1, keepdims=True),
                           p0 * qv + q0 * pv + np.cross(pv, qv)], -1)


def qconj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qexp(u):
    """qexp(u) = (cos(theta/2), sin(theta/2) u/theta), theta = |u|."""
    u = np.asarray(u, dtype=float)
    th = np.linalg.norm(u, axis=-1, keepdims=True)
    # sin(th/2)/th, continued to 1/2 at th = 0 (series to the order that is exact in doubles).
    small = th < 1e-4
    safe = np.where(small, 1.0, th)
    s = np.where(small, 0.5 - th**2 / 48, np.sin(safe / 2) / safe)
    return np.concatenate([np.cos(th / 2), s * u], -1)


def qsqrt(p):
    """Square root of a unit quaternion with p0 > -1: (sqrt((1+p0)/2), p_vec / (2 sqrt((1+p0)/2)))."""
    c = np.sqrt((1 + p[..., :1]) / 2)
    return np.concatenate([c, p[..., 1:] / (2 * c)], -1)


def rotmat(q):
    """R(q): columns are the images of e_x, e_y, e_z (the frame t, mu, nu)."""
    w, x, y, z = (q[..., k] for k in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def qlog(q):
    """Inverse of qexp for q0 >= 0: the rotation vector."""
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    th = 2 * np.arctan2(s, q[..., :1])
    small = s < 1e-12
    return np.where(small, 2 * v, th * v / np.where(small, 1.0, s))


def dexpinv(u, v):
    """dexp^{-1}_u(v) = v - 1/2 u x v + c u x (u x v), c = (1 - (th/2) cot(th/2)) / th^2."""
    th = np.linalg.norm(u, axis=-1, keepdims=True)
    small = th < 1e-3
    safe = np.where(small, 1.0, th)
    c = np.where(small, 1 / 12 + th**2 / 720,
                 (1 - (safe / 2) / np.tan(safe / 2)) / safe**2)
    uxv = np.cross(u, v)
    return v - 0.5 * uxv + c * np.cross(u, uxv)


def dexp(u, v):
    """dexp_u(v) = v + (1 - cos th)/th^2 u x v + (th - sin th)/th^3 u x (u x v): the lab-frame rotation
    of qexp(u + eps v) (x) qexp(u)^-1 per unit eps (the inverse of dexpinv)."""
    th = np.linalg.norm(u, axis=-1, keepdims=True)
    small = th < 1e-3
    safe = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(safe)) / safe**2)
    b = np.where(small, 1 / 6 - th**2 / 120, (safe - np.sin(safe)) / safe**3)
    uxv = np.cross(u, v)
    return v + a * uxv + b * np.cross(u, uxv)
