"""Periodic orbits as fixed points of the time-T map of a fixed-step BDF2 integration (shooting).

Chart about a base state q_b: X = (w, T), x0 = q_b (+) w, T the period in tau. Residual
    R(X) = [ Phi_T(x0) (-) x0 ,  F_hat . w ]   (rad),
the second row the phase condition: the hyperplane through q_b normal to F_hat, the unit flow F(q_b)/|F|
(or a given phase vector where F vanishes: the trivial orbit at a Hopf point)."""
import numpy as np

from ..integrate.bdf2 import BDF2Integrator, StepFailure, flow_map
from ..model import filament_ref
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..solvers.accuracy import Accuracy
from ..solvers.differences import CentralDifferenceJacobian, ForwardDifferenceJacobian
from ..solvers.newton import guarded
from .steady import PARAMS

DIFFERENCES = ("forward", "central")


class Shooting:
    """The time-T map and the shooting residual of one filament, times in tau."""

    def __init__(self, fil, tau, steps, inner_tol):
        self.fil, self.tau, self.steps, self.inner_tol = fil, tau, int(steps), float(inner_tol)
        self.maps = 0

    def flow(self, q, T):
        self.maps += 1
        return flow_map(self.fil, q, T * self.tau, self.steps, tol=self.inner_tol)

    def residual(self, base, fhat, X):
        """R(X); raises ArithmeticError or StepFailure for an unphysical trial (T <= 0, through the wall,
        a step that did not converge)."""
        q = self.fil.perturb(base, X[:-1])
        if not X[-1] > 0:
            raise ArithmeticError(f"non-positive period T = {X[-1]:.4g}")
        return np.append(self.fil.difference(self.flow(q, X[-1]), q), fhat @ X[:-1])

    def solver_residual(self, base, fhat):
        """R inside a PETSc solve: a failed trial gives a huge residual (its reason in .last_failure)."""
        return guarded(lambda X: self.residual(base, fhat, X), self.fil.ndof + 1, (ArithmeticError, StepFailure))


class PeriodicProblem:
    kind = "periodic"

    def __init__(self, params, param="f", steps=200, accuracy=Accuracy(), differences="forward"):
        if param not in PARAMS:
            raise ValueError(f"parameter {param!r}: allowed {PARAMS}")
        if differences not in DIFFERENCES:
            raise ValueError(f"differences {differences!r}: allowed {DIFFERENCES}")
        self.params, self.param, self.accuracy = params, param, accuracy
        self.steps = int(steps)
        # corrector products: forward (one time-T map each) or central (two, O(h^2): unstable orbits)
        self.differences = differences
        self.tau = relaxation_time(params)
        self.ndof = params.ndof
        self.nu = self.ndof + 1
        self.in_norm = np.append(np.ones(self.ndof, dtype=bool), False)   # the period is left out

    def filament(self, lam=None):
        return Filament(self.params if lam is None else self.params.with_(**{self.param: float(lam)}))

    def lam(self):
        return float(getattr(self.params, self.param))

    def shooting(self, fil):
        return Shooting(fil, self.tau, self.steps, self.accuracy.inner_tol)

    # -- chart ------------------------------------------------------------------------------
    def unknowns(self, point):
        return np.append(np.zeros(self.ndof), point["T"])

    def point_from(self, base, u, lam):
        return {"q": self.filament(lam).perturb(base["q"], u[:-1]), "T": float(u[-1]), "lam": float(lam)}

    def chart(self, point, base):
        return np.append(self.filament(base["lam"]).difference(point["q"], base["q"]), point["T"])

    # -- residual and Jacobians ---------------------------------------------------------------
    @staticmethod
    def flow_normal(fil, q):
        fq = fil.rhs(q)
        return fq / np.linalg.norm(fq)

    def residual_function(self, base):
        """R(u, lam) about the point `base`, guarded (continuation correctors)."""
        fhat = base["phase_vector"] if "phase_vector" in base else self.flow_normal(self.filament(base["lam"]),
                                                                                     base["q"])

        def residual(u, lam):
            return self.shooting(self.filament(lam)).solver_residual(base["q"], fhat)(u)
        return residual

    def newton_jacobian(self, residual):
        return ForwardDifferenceJacobian(residual, self.accuracy.orbit().fd_step)

    def corrector_tolerances(self, n):
        return self.accuracy.corrector(n, "periodic", self.differences)

    def corrector_jacobian(self, H, n):
        h = self.corrector_tolerances(n).fd_step
        if self.differences == "forward":
            return ForwardDifferenceJacobian(H, h)
        return CentralDifferenceJacobian(H, h)

    def monodromy_operator(self, fil, q, T, h):
        """Shell-ready context for D Phi_T at q in the chart at q (central differences of step h, two
        time-T maps per product) and the Shooting that counts the maps."""
        shoot = self.shooting(fil)
        ctx = CentralDifferenceJacobian(lambda w: fil.difference(shoot.flow(fil.perturb(q, w), T), q), h)
        ctx.set_base(np.zeros(fil.ndof))
        return ctx, shoot

    # -- symmetries and measures ----------------------------------------------------------------
    def symmetry_directions(self, fil, q):
        """The state directions of the unit multipliers that symmetry gives an orbit through q: the time
        shift (the flow F(q)), and in the isotropic 3D case the rotation about z (frames turned back about
        t), unless the orbit is a rotating wave, whose time shift is that rotation. Unit vectors."""
        out = [self.flow_normal(fil, q)]
        p = fil.p
        if p.planar or p.kappa0 != 0 or p.beta != 1:
            return out
        t = filament_ref.frames(q)[0][1:]
        generator = (np.array([0.0, 0.0, 1.0]) - t).ravel()
        generator /= np.linalg.norm(generator)
        if abs(generator @ out[0]) <= 0.999:
            out.append(generator)
        return out

    def trivial_count(self, fil, q):
        """Unit multipliers by symmetry (see symmetry_directions)."""
        return len(self.symmetry_directions(fil, q))

    def one_period(self, fil, q, T):
        """States over one period (steps + 1, N, 4) and the mean of the curvature energy (K_B/L)."""
        integ = BDF2Integrator(fil, T * self.tau / self.steps, tol=self.accuracy.inner_tol)
        integ.start(q)
        states = [integ.q]
        for _ in range(self.steps):
            states.append(integ.step())
        energy = np.mean([fil.curvature_energy(s) for s in states[:-1]])   # periodic: the rectangle rule
        return np.array(states), float(energy)

    def measures(self, point):
        fil = self.filament(point["lam"])
        _, energy = self.one_period(fil, point["q"], point["T"])
        return {"mean_bending_energy": energy, "tip": fil.tip(point["q"]),
                "n_trivial": self.trivial_count(fil, point["q"])}
