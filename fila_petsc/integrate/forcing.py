"""The perturbation that starts an IVP: seeded random forces on the free segments for a short time."""
import numpy as np


def perturbation_forces(p, seed, amplitude, filaments=None):
    """Seeded Gaussian forces (N, 3) on segments 2..N, r.m.s. amplitude * K_B / L^2 per component; for an
    array of `filaments`, (filaments, N, 3) drawn in turn from the one generator (the first filament's
    are the single filament's)."""
    rng = np.random.default_rng(seed)
    lead = () if filaments is None else (filaments,)
    F = amplitude * p.KB / p.L**2 * rng.standard_normal(lead + (p.N, 3))
    F[..., 0, :] = 0.0
    if p.planar:
        F[..., 1] = 0.0
    return F
