"""Steady states: zeros of tau * Omega(q), Omega the angular velocities of the free segments.

Chart about a base state q_b: q = q_b (+) u, u the Lie-algebra increments (rad); residual
G(u, lam) = tau Omega(q_b (+) u) in rad/tau, the units in which eigenvalues are reported."""
import numpy as np

from ..model.array import SPACING, FilamentArray
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..solvers.accuracy import Accuracy
from ..solvers.differences import CentralDifferenceJacobian
from ..solvers.newton import guarded
from .point import Point

PARAMS = ("f", "kappa0", "beta")


def check_param(param, layout):
    """ValueError unless `param` can be continued in: a model parameter, or an array's spacing."""
    allowed = PARAMS + ((SPACING,) if layout is not None else ())
    if param not in allowed:
        raise ValueError(f"parameter {param!r}: allowed {allowed}" + (" (spacing: an array's)" if param == SPACING
                                                                      else ""))


def model_at(params, layout, param, lam=None):
    """The model with `param` at lam (None: as given): a Filament, or the FilamentArray of `layout`, which
    the spacing stretches (ArrayLayout.scaled)."""
    if lam is not None and param == SPACING:
        layout = layout.scaled(float(lam))
    elif lam is not None:
        params = params.with_(**{param: float(lam)})
    return Filament(params) if layout is None else FilamentArray(params, layout)


def param_value(params, layout, param):
    return layout.closest_bases() if param == SPACING else float(getattr(params, param))


class SteadyProblem:
    """Steady states of the filament, or with a `layout` (model/array.py) of an array of M >= 2
    filaments coupled through the fluid (its unknowns every filament's increments, one after another)."""
    kind = "steady"

    def __init__(self, params, param="f", accuracy=Accuracy(), layout=None):
        self.layout = layout if layout is not None and layout.M > 1 else None
        check_param(param, self.layout)
        self.params, self.param, self.accuracy = params, param, accuracy
        self.tau = relaxation_time(params)
        self.ndof = params.ndof * (1 if self.layout is None else self.layout.M)
        self.nu = self.ndof                      # unknowns besides the parameter
        self.in_norm = np.ones(self.nu, dtype=bool)

    def filament(self, lam=None):
        return model_at(self.params, self.layout, self.param, lam)

    def lam(self):
        return param_value(self.params, self.layout, self.param)

    # -- chart ------------------------------------------------------------------------------
    def unknowns(self, point):
        return np.zeros(self.nu)

    def point_from(self, base, u, lam):
        return Point(self.filament(lam).perturb(base.q, u), None, float(lam))

    def chart(self, point, base):
        """The unknowns u that represent `point` in the chart about `base`."""
        return self.filament(base.lam).difference(point.q, base.q)

    # -- residual and Jacobian ----------------------------------------------------------------
    def state_residual(self, fil, q_base):
        """u -> tau Omega(q_base (+) u) for the filament fil; raises ArithmeticError through the wall."""
        return lambda u: self.tau * fil.rhs(fil.perturb(q_base, u))

    def solver_residual(self, fil, base):
        """The residual about the point `base` inside a PETSc solve: a trial through the wall gives a huge
        residual instead."""
        return guarded(self.state_residual(fil, base.q), self.nu)

    def residual_function(self, base, phase_vector=None):
        """G(u, lam) about the point `base`, guarded (continuation correctors); steady states have no
        phase condition (phase_vector is for orbits)."""
        def residual(u, lam):
            return self.solver_residual(self.filament(lam), base)(u)
        return residual

    def newton_jacobian(self, fil, base, residual):
        """The Jacobian context of the Newton solve's residual (solver_residual): central differences."""
        return CentralDifferenceJacobian(residual, self.accuracy.steady().fd_step)

    def preconditioner(self):
        return None

    def corrector_tolerances(self, n):
        return self.accuracy.corrector(n, "steady")

    def corrector_jacobian(self, H, n, base=None, phase_vector=None, border=None, lam_scale=None):
        """Differences of H; the bordering (used by the periodic problem's tangent products) is not needed."""
        return CentralDifferenceJacobian(H, self.corrector_tolerances(n).fd_step)

    def jacobian_operator(self, fil, q, h):
        """Shell-ready context for the Jacobian of tau Omega at q (1/tau): 4th-order central differences
        of step h, whose round-off and truncation both stay near 1e-12 at h = 2e-4 (spectra)."""
        ctx = CentralDifferenceJacobian(self.state_residual(fil, q), h, order=4)
        ctx.set_base(np.zeros(fil.ndof))
        return ctx

    # -- measures -----------------------------------------------------------------------------
    def measures(self, point):
        """The curvature energy (an array's: its filaments' mean) and the tip (an array's: every tip)."""
        fil = self.filament(point.lam)
        return {"mean_bending_energy": float(np.mean(fil.curvature_energy(point.q))), "tip": fil.tip(point.q)}
