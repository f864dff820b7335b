"""Grand mobility of spheres above a no-slip wall: the readable NumPy reference.

Rotne-Prager-Yamakawa (with the overlapping branch r < 2a of Wajnryb et al. 2013) plus the
Swan & Brady (2007) single-wall correction. Each block is a small pure function of the pair
vectors, vectorised over pairs; `grand_mobility` assembles them. The compiled version in
`fila_petsc._core` must agree with this to round-off (tests/test_mobility.py).

Conventions (those of tests/data/rpy_wall_reference.json): wall z = 0, fluid z > 0, h is the
height of the centre; r = x_i - x_j; particle-interleaved ordering, rows [U1, W1, U2, ...],
columns [F1, T1, F2, ...]; block (i, j) maps the force/torque on j to the velocity of i.
"""
import numpy as np

from .params import MODELS


def _outer(e):
    return e[..., :, None] * e[..., None, :]


def _cross_matrix(v):
    """[v]_x with [v]_x w = v x w, for an array of vectors (..., 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def rpy_trans_trans(r, a, eta):
    """Free-space U_i <- F_j for pair vectors r (..., 3), r != 0."""
    d = np.linalg.norm(r, axis=-1)[..., None, None]
    e = _outer(r / d[..., 0])
    eye = np.eye(3)
    far = ((1 + 2 * a**2 / (3 * d**2)) * eye + (1 - 2 * a**2 / d**2) * e) / (8 * np.pi * eta * d)
    near = ((1 - 9 * d / (32 * a)) * eye + (3 * d / (32 * a)) * e) / (6 * np.pi * eta * a)
    return np.where(d > 2 * a, far, near)


def rpy_rot_rot(r, a, eta):
    """Free-space W_i <- T_j."""
    d = np.linalg.norm(r, axis=-1)[..., None, None]
    e = _outer(r / d[..., 0])
    eye = np.eye(3)
    far = (3 * e - eye) / (16 * np.pi * eta * d**3)
    s = d / a
    near = ((1 - 27 * s / 32 + 5 * s**3 / 64) * eye
            + (9 * s / 32 - 3 * s**3 / 64) * e) / (8 * np.pi * eta * a**3)
    return np.where(d >= 2 * a, far, near)


def rpy_rot_trans(r, a, eta):
    """Free-space W_i <- F_j: W = c(r) F x r."""
    d = np.linalg.norm(r, axis=-1)[..., None, None]
    far = 1 / (8 * np.pi * eta * d**3)
    near = (1 - 3 * d / (8 * a)) / (16 * np.pi * eta * a**3)
    return -np.where(d >= 2 * a, far, near) * _cross_matrix(r)


def wall_self(h, a, eta):
    """Wall corrections to the self blocks at heights h (...): (UF, WT, WF), each (..., 3, 3)."""
    x = a / h
    par_t = -(9 * x - 2 * x**3 + x**5) / 12
    perp_t = -(9 * x - 4 * x**3 + x**5) / 6
    uf = np.zeros(h.shape + (3, 3))
    uf[..., 0, 0] = uf[..., 1, 1] = par_t / (8 * np.pi * eta * a)
    uf[..., 2, 2] = perp_t / (8 * np.pi * eta * a)
    wt = np.zeros_like(uf)
    wt[..., 0, 0] = wt[..., 1, 1] = -5 * x**3 / 16 / (8 * np.pi * eta * a**3)
    wt[..., 2, 2] = -x**3 / 8 / (8 * np.pi * eta * a**3)
    wf = np.zeros_like(uf)
    c = x**4 / (64 * np.pi * eta * a**2)
    wf[..., 0, 1] = -c          # W_x = -c F_y
    wf[..., 1, 0] = c           # W_y = +c F_x (rolling sense)
    return uf, wt, wf


def _image_geometry(xi, xj, a):
    """Unit vector of the image separation (x_i - x_j, y_i - y_j, z_i + z_j) and its length / a,
    and h_hat = z_j / (z_i + z_j)."""
    R = np.concatenate([xi[..., :2] - xj[..., :2], xi[..., 2:] + xj[..., 2:]], -1) / a
    d = np.linalg.norm(R, axis=-1)
    return R / d[..., None], d, xj[..., 2] / (xi[..., 2] + xj[..., 2])


def wall_pair_trans_trans(xi, xj, a, eta):
    """Swan-Brady wall correction to U_i <- F_j, i != j."""
    e, d, hh = _image_geometry(xi, xj, a)
    ez = e[..., 2]
    f1 = -(3 * (1 + 2 * hh * (1 - hh) * ez**2) / d + 2 * (1 - 3 * ez**2) / d**3
           - 2 * (1 - 5 * ez**2) / d**5) / 3
    f2 = -(3 * (1 - 6 * hh * (1 - hh) * ez**2) / d - 6 * (1 - 5 * ez**2) / d**3
           + 10 * (1 - 7 * ez**2) / d**5) / 3
    f3 = ez * (3 * hh * (1 - 6 * (1 - hh) * ez**2) / d - 6 * (1 - 5 * ez**2) / d**3
               + 10 * (2 - 7 * ez**2) / d**5) * 2 / 3
    f4 = ez * (3 * hh / d - 10 / d**5) * 2 / 3
    f5 = -(3 * hh**2 * ez**2 / d + 3 * ez**2 / d**3 + (2 - 15 * ez**2) / d**5) * 4 / 3
    zhat = np.array([0.0, 0.0, 1.0])
    m = (f1[..., None, None] * np.eye(3) + f2[..., None, None] * _outer(e)
         + f3[..., None, None] * (e[..., :, None] * zhat)
         + f4[..., None, None] * (zhat[:, None] * e[..., None, :])
         + f5[..., None, None] * np.outer(zhat, zhat))
    return m / (8 * np.pi * eta * a)


def wall_pair_rot_rot(xi, xj, a, eta):
    """Swan-Brady wall correction to W_i <- T_j, i != j."""
    e, d, _ = _image_geometry(xi, xj, a)
    ez = e[..., 2]
    f1 = 0.5 * (1 - 6 * ez**2) / d**3
    f2 = -1.5 / d**3
    f3 = 3 * ez / d**3
    f4 = 3 / d**3
    zxe = np.stack([-e[..., 1], e[..., 0], np.zeros_like(ez)], -1)
    zhat = np.array([0.0, 0.0, 1.0])
    m = (f1[..., None, None] * np.eye(3) + f2[..., None, None] * _outer(e)
         + f4[..., None, None] * _outer(zxe)
         + f3[..., None, None] * (zhat[:, None] * e[..., None, :]))
    return m / (8 * np.pi * eta * a**3)


def wall_pair_rot_trans(xi, xj, a, eta):
    """Swan-Brady wall correction to W_i <- F_j, i != j."""
    e, d, hh = _image_geometry(xi, xj, a)
    ex, ey, ez = e[..., 0], e[..., 1], e[..., 2]
    f1 = 1 / d**2
    f2 = 2 * (6 * hh * ez**2 / d**2 + (1 - 10 * ez**2) / d**4)
    f3 = -2 * ez * (3 * hh / d**2 - 5 / d**4)
    f4 = -2 * ez * (hh / d**2 - 1 / d**4)
    m = np.zeros(ex.shape + (3, 3))
    m[..., 0, 0] = f3 * ex * ey
    m[..., 0, 1] = -f1 * ez + f3 * ey**2 - f4
    m[..., 0, 2] = (f1 + f2) * ey + f3 * ey * ez
    m[..., 1, 0] = f1 * ez - f3 * ex**2 + f4
    m[..., 1, 1] = -f3 * ex * ey
    m[..., 1, 2] = -(f1 + f2) * ex - f3 * ex * ez
    m[..., 2, 0] = -f1 * ey
    m[..., 2, 1] = f1 * ex
    return m / (8 * np.pi * eta * a**2)


def grand_mobility(positions, a=1.0, eta=1.0, model="rpy-wall"):
    """6N x 6N grand mobility, particle-interleaved (see the module docstring)."""
    if model not in MODELS:
        raise ValueError(f"mobility model {model!r} unknown; allowed: {', '.join(MODELS)}")
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    n = len(x)
    uf = np.zeros((n, n, 3, 3))
    wt = np.zeros_like(uf)
    wf = np.zeros_like(uf)
    idx = np.arange(n)
    uf[idx, idx] = np.eye(3) / (6 * np.pi * eta * a)
    wt[idx, idx] = np.eye(3) / (8 * np.pi * eta * a**3)
    if model != "local":
        i, j = np.where(~np.eye(n, dtype=bool))
        r = x[i] - x[j]
        uf[i, j] = rpy_trans_trans(r, a, eta)
        wt[i, j] = rpy_rot_rot(r, a, eta)
        wf[i, j] = rpy_rot_trans(r, a, eta)
        if model == "rpy-wall":
            s_uf, s_wt, s_wf = wall_self(x[:, 2], a, eta)
            uf[idx, idx] += s_uf
            wt[idx, idx] += s_wt
            wf[idx, idx] += s_wf
            uf[i, j] += wall_pair_trans_trans(x[i], x[j], a, eta)
            wt[i, j] += wall_pair_rot_rot(x[i], x[j], a, eta)
            wf[i, j] += wall_pair_rot_trans(x[i], x[j], a, eta)
    m = np.zeros((n, 2, 3, n, 2, 3))
    m[:, 0, :, :, 0, :] = uf.transpose(0, 2, 1, 3)
    m[:, 1, :, :, 1, :] = wt.transpose(0, 2, 1, 3)
    m[:, 1, :, :, 0, :] = wf.transpose(0, 2, 1, 3)
    m[:, 0, :, :, 1, :] = wf.transpose(1, 3, 0, 2)   # U_i <- T_j = (W_j <- F_i)^T
    return m.reshape(6 * n, 6 * n)
