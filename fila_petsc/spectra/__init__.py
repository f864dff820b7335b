"""Spectra: steady-state eigenvalues (Jacobian of the ODE) and Floquet multipliers of orbits."""
