"""The accuracy rule: one number A (`-accuracy`) from which every solver takes its tolerances,
finite-difference steps and inner tolerances. The rule, in one place (and in `fila <command> -help`):

- steady states: SNES stops at |tau Omega|_inf <= A (rad/tau); the Jacobian's central-difference step
  is (1e-6 A)^(1/3) (truncation h^2 against round-off 1e-6 A / h); GMRES to 1e-6 relative.
- time steps inside shooting, Floquet and one-period integrals: Broyden to A/100.
- periodic orbits: Newton stops at |Phi_T(x) (-) x|_inf <= A (rad); forward-difference step
  sqrt(A/100) (one time-T map per product, round-off A/100); GMRES to 1e-6 relative. `fila orbit` takes
  its -accuracy as the relative error of what it reports (states/resolution.py chooses the steps) and
  gives this rule max(A/100, 1e-10 (N/20)^2).
- continuation correctors: |H|_2 <= A sqrt(n) (|H|_inf ~ A); GMRES to 1e-8; difference steps 1e-6
  (steady, central), sqrt(A/100) (periodic, forward) or (A/100)^(1/3) (periodic, central).
- every GMRES also stops once its residual is below a tenth of its Newton target: a smaller one cannot
  change whether the next Newton point converges, and asking for it ran GMRES into its products' noise
  floor (to max_it) on the last Newton step of a corrector near a Hopf point.
- eigensolvers: steady spectra to 1e-12 relative (4th-order products of round-off ~1e-12), Floquet
  multipliers to 1e-10 absolute (products carry ~ (A/100)/h + h^2 of difference noise).
"""
from dataclasses import dataclass

import numpy as np

RANGE = (0.0, 1e-3)         # (exclusive, inclusive): above 1e-3 no state is worth its name
RANGE_TEXT = "(0, 1e-3]"


@dataclass(frozen=True)
class Tolerances:
    """What one Newton-Krylov solve is asked: stop at |F| <= atol; difference step fd_step (the state's
    units); GMRES relative tolerance ksp_rtol, and absolute ksp_atol = atol / 10."""
    atol: float
    fd_step: float
    ksp_rtol: float

    @property
    def ksp_atol(self):
        return self.atol / 10


class AccuracyError(ValueError):
    """An accuracy outside RANGE."""


@dataclass(frozen=True)
class Accuracy:
    target: float = 1e-10

    def __post_init__(self):
        if not RANGE[0] < self.target <= RANGE[1]:
            raise AccuracyError(f"accuracy {self.target} is out of range: allowed {RANGE_TEXT}")

    @property
    def inner_tol(self):
        """Broyden tolerance of the time steps of a time-T map (rad, a)."""
        return self.target / 100

    def steady(self):
        return Tolerances(self.target, float(np.cbrt(max(self.target * 1e-6, 1e-16))), 1e-6)

    def orbit(self):
        return Tolerances(self.target, float(np.sqrt(self.inner_tol)), 1e-6)

    def corrector(self, n, kind, differences="forward"):
        """The bordered corrector of n unknowns on a `kind` branch ("steady" or "periodic")."""
        if kind == "steady":
            h = 1e-6
        elif differences == "forward":
            h = float(np.sqrt(self.inner_tol))
        else:
            h = float(np.cbrt(self.inner_tol))
        return Tolerances(self.target * float(np.sqrt(n)), h, 1e-8)

    steady_eigen_tol = 1e-12
    floquet_eigen_tol = 1e-10
