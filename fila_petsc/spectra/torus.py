"""Stability of an invariant circle (problems/torus.py): the spectrum of the linearised map of circle
perturbations.

A perturbation v of the circle u(theta) is carried by the time-T map to the perturbation of its image,
read at the same angles: D Phi_T(u(theta)) v(theta) = lambda v(theta + 2 pi rho) for an eigenfunction.
With the nodes' derivatives of the invariance rows (A_k along the node, B_k along its target) the
discrete map is L = -(W(-2 pi rho) x I) blockdiag(B_k^-1 A_k), W(-2 pi rho) the exact inverse of the
shift (odd K). Its spectrum is not a set of points but of circles: if v is an eigenfunction, so is e^{i
m theta} v with lambda e^{-2 pi i m rho}, for every integer m. Each of the n directions of a state gives
one circle, and its radius is what stability is: exp(T x the direction's Lyapunov exponent). From each
circle the member whose eigenvector is smoothest in theta is kept (the circular mean of its Fourier
content nearest zero, ideally within half a mode: one member per real direction, one each for a complex
pair's two), n in all; the high members alias at K nodes and are not. (The strongly damped directions,
|lambda| << 1, have ill-defined centres and fill the last places: harmless for stability.) Two of the n
are the torus's own directions (the flow and d/dtheta, |lambda| = 1 where the circle is resolved); the
rest are its normal multipliers. The matrix is dense (K n, the size of the Jacobian the Newton steps
invert), so LAPACK computes all of it."""
import numpy as np

from ..problems.torus import interpolation
from ..states.torus import COLLAPSED, circle_radius


def transfer_matrix(blocks, K, n, rho):
    """L (K n x K n) from the nodes' (A_k, B_k, ...) blocks."""
    W_back, _ = interpolation(K, -2 * np.pi * rho)
    D = np.zeros((K * n, K * n))
    for k, (A, B, *_) in enumerate(blocks):
        D[k * n:(k + 1) * n, k * n:(k + 1) * n] = -np.linalg.solve(B, A)
    return np.kron(W_back, np.eye(n)) @ D


def fourier_centre(v, K):
    """The circular mean (in modes, within (-K/2, K/2]) of a circle vector's Fourier content over the
    nodes."""
    power = (np.abs(np.fft.fft(v.reshape(K, -1), axis=0)) ** 2).sum(axis=1)
    return float(K * np.angle(np.sum(power * np.exp(2j * np.pi * np.arange(K) / K))) / (2 * np.pi))


def circle_multipliers(L, K, n, own):
    """The n multipliers (smoothest member of each circle) of L, by decreasing modulus, as a dict:
    multipliers (complex), own (bool: one of the two most aligned with the columns of `own`, the
    torus's flow and angular derivative), alignment with them and Fourier centre."""
    lam, V = np.linalg.eig(L)
    centres = np.array([fourier_centre(V[:, j], K) for j in range(len(lam))])
    keep = np.argsort(np.abs(centres), kind="stable")[:n]
    Q, _ = np.linalg.qr(own)
    alignment = np.linalg.norm(Q.conj().T @ V[:, keep], axis=0)      # eig's columns have unit norm
    order = np.argsort(-np.abs(lam[keep]), kind="stable")
    is_own = np.zeros(n, dtype=bool)
    is_own[np.argsort(-alignment)[:2]] = True
    return {"multipliers": lam[keep][order], "own": is_own[order], "alignment": alignment[order],
            "centre": centres[keep][order]}


# own multipliers further than this from the unit circle: the kept members are not to be trusted (at
# QP1*'s turn near the 1:8 resonance, tail 0.007, one own |mu| was 0.1 off and the unstable one was lost)
OWN_RESOLVED = 1e-2


def torus_stability(problem, point, margin=None):
    """The circle's multipliers (circle_multipliers) and its stability (judged); ArithmeticError for a
    circle collapsed onto an orbit (no angular derivative to tell its own directions by)."""
    if circle_radius(point.c) < COLLAPSED:
        raise ArithmeticError(f"the circle is collapsed (radius {circle_radius(point.c):.1e} rad): an orbit")
    fil = problem.filament(point.lam)
    X = problem.unknowns(point)
    c, blocks = problem.node_derivatives(fil, X)
    L = transfer_matrix(blocks, problem.K, problem.n, point.rho)
    _, dW = interpolation(problem.K, 0.0)
    flow = np.array([problem.chart_flow(fil, ck) for ck in c]).ravel()
    return judged(circle_multipliers(L, problem.K, problem.n, np.column_stack([flow, (dW @ c).ravel()])),
                  point.T, margin)


def judged(out, T, margin=None):
    """circle_multipliers' dict with the stability: `unstable` normal multipliers with |lambda| > 1 +
    margin, margin (default) ten times the own multipliers' distance from the unit circle (their error,
    the circle's resolution) and at least 1e-6; `resolved` False (and no count) where that distance
    passes OWN_RESOLVED. Exponents log|lambda| / T (T in tau: 1/tau)."""
    moduli = np.abs(out["multipliers"])
    own_error = float(np.max(np.abs(moduli[out["own"]] - 1.0)))
    margin = max(10 * own_error, 1e-6) if margin is None else margin
    normal = moduli[~out["own"]]
    resolved = own_error <= OWN_RESOLVED
    out.update(moduli=moduli, own_error=own_error, margin=margin, resolved=resolved,
               exponents=np.log(moduli) / T, leading_normal=float(normal.max()),
               unstable=int(np.sum(normal > 1 + margin)) if resolved else None,
               undecided=int(np.sum(np.abs(normal - 1) <= margin)) if resolved else None)
    return out
