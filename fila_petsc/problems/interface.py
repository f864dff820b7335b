"""The interface every problem offers, declared: what the state solvers (states/), the stepper
(continuation/arclength.py) and the branch runner ask of SteadyProblem, PeriodicProblem and TorusProblem.
A point is a Point (problems/point.py: q, T, lam, an orbit's stations, and what continuation attaches),
a torus's a TorusPoint (its nodes c about q_ref, T, rho, lam); u are the unknowns in the chart about a
base point; lam the value of the parameter `param`."""
from typing import Protocol, runtime_checkable


@runtime_checkable
class Problem(Protocol):
    """What continuation asks of a problem: its parameters, chart, guarded residual and corrector."""
    kind: str          # steady | periodic | torus
    param: str         # the parameter continued: f, kappa0 or beta
    tau: float         # the relaxation time, code time units

    def filament(self, lam=None):
        """The filament at the parameter value lam (default the problem's own)."""

    def lam(self):
        """The problem's own parameter value."""

    def unknowns(self, point):
        """The unknowns u of a point in its own chart."""

    def point_from(self, base, u, lam):
        """The point at unknowns u about `base`, at parameter value lam."""

    def chart(self, point, base):
        """The unknowns of `point` in the chart about `base`."""

    def residual_function(self, base, phase_vector=None):
        """G(u, lam) about `base`, guarded against unphysical trials; the phase condition (orbits, tori)
        normal to `phase_vector` where given."""

    def preconditioner(self):
        """y = P^-1 x for the corrector's GMRES, or None."""

    def corrector_tolerances(self, n):
        """The corrector's tolerances for n unknowns."""

    def corrector_jacobian(self, H, n, base, phase_vector, border, lam_scale):
        """The Jacobian context of the bordered corrector's residual H."""


@runtime_checkable
class NewtonProblem(Problem, Protocol):
    """A problem solved for one state by Newton (states/steady.py, states/orbit.py) besides continuation."""

    def solver_residual(self, fil, base):
        """The residual about the point `base` inside a PETSc solve, guarded."""

    def newton_jacobian(self, fil, base, residual):
        """The Jacobian context of that residual."""

    def measures(self, point):
        """The values stored with a point (energies, tip)."""
