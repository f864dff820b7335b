"""Where a class of steady eigenvalues crosses the imaginary axis, located in f by Illinois regula falsi.

Classes: "in-plane" (eigenvector rotations about y: the (x, z) plane of the base state), "off-plane",
or "any". Each trial point recomputes the steady state (continuation from the rest arc) and its
spectrum (dense path: exact for small N and cheap).
"""
import numpy as np

from ..problems.steady import SteadyProblem
from ..states.steady import steady_from_rest
from .dense import in_plane_fraction
from .steady import dense_spectrum

KINDS = ("in-plane", "off-plane", "any")


def spectrum_at(params, h=2e-4):
    problem = SteadyProblem(params)
    fil = problem.filament()
    q, _ = steady_from_rest(problem)
    w, V = dense_spectrum(problem, fil, q, h)
    return fil, w, V


def leading(params, kind="any"):
    """Rightmost eigenvalue (1/tau) whose eigenvector is of the given class."""
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r}: allowed {KINDS}")
    fil, w, V = spectrum_at(params)
    for k in range(len(w)):
        frac = in_plane_fraction(fil, V[:, k])
        if kind == "any" or (kind == "in-plane") == (frac > 0.5):
            return w[k]
    raise ValueError(f"no {kind} eigenvalue")


def locate_crossing(params, f_lo, f_hi, kind="any", ftol=1e-4):
    """f in [f_lo, f_hi] where Re of the leading `kind` eigenvalue is 0; returns (f, eigenvalue)."""
    g = lambda f: leading(params.with_(f=f), kind)  # noqa: E731
    a, b = f_lo, f_hi
    la, lb = g(a), g(b)
    if np.sign(la.real) == np.sign(lb.real):
        raise ValueError(f"no {kind} crossing bracketed in f = [{f_lo}, {f_hi}] "
                         f"(Re lambda = {la.real:.4g}, {lb.real:.4g})")
    side = 0
    while b - a > ftol:
        c = b - lb.real * (b - a) / (lb.real - la.real)
        lc = g(c)
        if np.sign(lc.real) == np.sign(lb.real):
            b, lb = c, lc
            if side == -1:
                la = complex(la.real / 2, la.imag)
            side = -1
        else:
            a, la = c, lc
            if side == 1:
                lb = complex(lb.real / 2, lb.imag)
            side = 1
        if abs(lc.real) < 1e-10:
            return c, lc
    f = 0.5 * (a + b)
    return f, g(f)
