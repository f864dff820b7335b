"""What continuation needs from a branch type: a residual in a chart about the last point, and a spectrum.

A point is (q, T, lam): the state, the period in tau (None for steady states) and the parameter value.
Unknowns about a base point q_b: u = w (steady) or (w, T) (periodic), w the Lie-algebra increments.
Residuals are those of the state solvers: tau * Omega (rad/tau) for steady states; Phi_T(x) (-) x with
the phase condition through q_b (rad) for orbits.
"""
import numpy as np

from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..states.orbit import Shooting

PARAMS = ("f", "kappa0", "beta")
MAX_GROWN_PERTURBATION = 0.1         # rad: monodromy products beyond it are not linear


class SteadyBranch:
    kind = "steady"

    def __init__(self, params, param, nev=6, fd_step=2e-4):
        self.params, self.param, self.nev, self.fd_step = params, param, nev, fd_step
        self.tau = relaxation_time(params)
        self.ndof = params.ndof
        self.nu = self.ndof                      # unknowns besides the parameter
        self.in_norm = np.ones(self.nu, dtype=bool)

    def filament(self, lam):
        return Filament(self.params.with_(**{self.param: float(lam)}))

    def unknowns(self, point):
        return np.zeros(self.nu)

    def point_from(self, base, u, lam):
        return {"q": self.filament(lam).perturb(base["q"], u), "T": None, "lam": float(lam)}

    def chart(self, point, base):
        """The unknowns u that represent `point` in the chart about `base`."""
        return self.filament(base["lam"]).difference(point["q"], base["q"])

    def residual_function(self, base):
        def residual(u, lam):
            fil = self.filament(lam)
            try:
                return self.tau * fil.rhs(fil.perturb(base["q"], u))
            except ArithmeticError:
                return np.full(self.nu, 1e10)       # a trial through the wall: let the line search back off
        return residual

    def spectrum(self, point, nev=None):
        """Rightmost eigenvalues (1/tau) and vectors at a steady point (SLEPc, plain Krylov-Schur)."""
        from ..cli.states import jacobian_operator
        from ..spectra.eps import PETSc, eigensolve
        from ..states.steady import make_shell
        fil = self.filament(point["lam"])
        ctx = jacobian_operator(fil, point["q"], self.tau, self.fd_step)
        J = make_shell(ctx, self.ndof, PETSc.COMM_SELF)
        w, V, _ = eigensolve(J, nev or self.nev, "real")
        J.destroy()
        return w, V

    def nontrivial(self, values, point):
        return np.asarray(values)

    def unstable(self, values, point):
        return int(np.sum(np.real(values) > 0))

    def resolved(self, values):
        return True

    def measures(self, point):
        fil = self.filament(point["lam"])
        return {"mean_bending_energy": fil.curvature_energy(point["q"]), "tip": fil.tip(point["q"])}


class PeriodicBranch(SteadyBranch):
    kind = "periodic"

    def __init__(self, params, param, steps=200, accuracy=1e-10, nev=6, fd_step=1e-4, corrector_fd="forward"):
        super().__init__(params, param, nev, fd_step)
        self.steps, self.inner_tol = steps, accuracy / 100
        self.corrector_fd = corrector_fd      # forward: one time-T map per product; central: two, O(h^2)
        self.nu = self.ndof + 1
        self.in_norm = np.append(np.ones(self.ndof, dtype=bool), False)   # the period is left out

    def unknowns(self, point):
        return np.append(np.zeros(self.ndof), point["T"])

    def point_from(self, base, u, lam):
        return {"q": self.filament(lam).perturb(base["q"], u[:-1]), "T": float(u[-1]), "lam": float(lam)}

    def chart(self, point, base):
        return np.append(self.filament(base["lam"]).difference(point["q"], base["q"]), point["T"])

    def residual_function(self, base):
        if "phase_vector" in base:            # the trivial orbit at a Hopf point, where F = 0
            fhat = base["phase_vector"]
        else:
            fq = self.filament(base["lam"]).rhs(base["q"])
            fhat = fq / np.linalg.norm(fq)

        def residual(u, lam):
            return Shooting(self.filament(lam), self.tau, self.steps, self.inner_tol).residual(base["q"], fhat, u)
        return residual

    def spectrum(self, point, nev=None):
        from ..spectra.floquet import multipliers
        mu, V, _ = multipliers(self.filament(point["lam"]), point["q"], point["T"], self.tau, steps=self.steps,
                               inner_tol=self.inner_tol, h=self.fd_step, nev=nev or self.nev)
        return mu, V

    def trivial_count(self, point):
        from ..spectra.floquet import trivial_count
        return trivial_count(self.filament(point["lam"]), point["q"])

    def nontrivial(self, values, point):
        from ..spectra.floquet import split_trivial
        return split_trivial(values, self.trivial_count(point))[1]

    def unstable(self, values, point):
        return int(np.sum(np.abs(self.nontrivial(values, point)) > 1))

    def resolved(self, values):
        """Whether the monodromy products stayed linear: a perturbation of fd_step grows to fd_step |mu|
        over a period, and beyond ~0.1 rad the difference quotients see the nonlinear map, so that every
        multiplier is wrong (they grow as fd_step falls)."""
        return bool(np.max(np.abs(values)) * self.fd_step <= MAX_GROWN_PERTURBATION)

    def measures(self, point):
        from ..cli.orbit import one_period
        fil = self.filament(point["lam"])
        _, energy = one_period(fil, point["q"], point["T"], self.tau, self.steps, self.inner_tol)
        return {"mean_bending_energy": energy, "tip": fil.tip(point["q"]), "n_trivial": self.trivial_count(point)}
