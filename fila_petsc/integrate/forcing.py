"""The perturbation that starts an IVP: seeded random forces on the free segments for a short time."""
import numpy as np


def perturbation_forces(p, seed, amplitude):
    """Seeded Gaussian forces (N, 3) on segments 2..N, r.m.s. amplitude * K_B / L^2 per component."""
    rng = np.random.default_rng(seed)
    F = amplitude * p.KB / p.L**2 * rng.standard_normal((p.N, 3))
    F[0] = 0.0
    if p.planar:
        F[:, 1] = 0.0
    return F
