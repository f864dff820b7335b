"""What continuation reads from a branch's spectrum: a problem (problems/) with its eigensolver, the
unstable count, whether the spectrum is resolved, and the type of a bifurcation where the count changes.

Steady branches: the rightmost eigenvalues (1/tau), unstable where Re > 0. Periodic branches: the
largest Floquet multipliers, unstable where |mu| > 1 among the non-trivial ones (those symmetry does not
pin to 1); a branch of planar orbits of the 3D model may be solved in the planar model, its off-plane
multipliers from the off-plane block of the 3D problem (`off_plane`)."""
import numpy as np

from ..problems.periodic import segments_for
from ..solvers.newton import SolveFailure
from ..spectra.floquet import multipliers, split_multipliers, split_trivial, trivial_indices
from ..spectra.steady import rightmost
from ..states.orbit import solve_orbit

MAX_GROWN_PERTURBATION = 0.1         # rad: monodromy products beyond it are not linear
# tangent-linear products carry ~1e-10 of their input's size, so single shooting's multipliers near the
# unit circle (where bifurcations are detected) carry ~1e-10 |mu_max|: at most 1e-4 is accepted
LARGEST_RESOLVED_MULTIPLIER = 1e6
# the crossing functions of the located bifurcations of orbits, zero at the crossing
CROSSING = {"torus": lambda mu: abs(mu) - 1.0, "branch point": lambda mu: mu.real - 1.0,
            "period doubling": lambda mu: mu.real + 1.0, "symmetry breaking": lambda mu: mu.real + 1.0}
COARSER = (2, 4)                     # the coarser maps of a located crossing's error estimate: steps / 2, / 4


def steady_bifurcation(values, turned_back, change):
    """The type of a steady bifurcation and the index of the eigenvalue that crossed. `change` (the
    unstable count's) decides real against complex: an odd change is a real crossing."""
    values = np.asarray(values)
    k = int(np.argmin(np.abs(values.real)))
    if abs(change) % 2 == 1 or abs(values[k].imag) <= 1e-6 * max(1.0, abs(values[k])):
        return ("fold" if turned_back else "branch point"), k
    return "hopf", k


def periodic_bifurcation(values, nontrivial, turned_back, change):
    """The type of a bifurcation of orbits and the index (in `values`) of the multiplier that crossed,
    among the non-trivial ones: an odd change is a real crossing, whatever small imaginary part the
    finite differences give a multiplier that meets the trivial one. A branch that turns back has a
    multiplier at +1 (a fold): there the one nearest +1 crossed, even where another real one lies as
    near -1 (the mirror P1 at (3pi/4, 1, 301.05), just past a symmetry breaking: -1.0126 against 1.0135)."""
    values = np.asarray(values)
    real_crossing = abs(change) % 2 == 1
    if real_crossing and turned_back:
        z0 = nontrivial[np.argmin(np.abs(nontrivial - 1))]
    elif real_crossing:                    # the one nearest +1 or -1
        z0 = nontrivial[np.argmin(np.minimum(np.abs(nontrivial - 1), np.abs(nontrivial + 1)))]
    else:
        z0 = nontrivial[np.argmin(np.abs(np.abs(nontrivial) - 1))]
    k = int(np.argmin(np.abs(values - z0)))
    z = complex(values[k])
    if not real_crossing and abs(z.imag) > 1e-6 * max(1.0, abs(z)):
        return "torus", k
    if z.real < 0:
        return "period doubling", k
    return ("fold" if turned_back else "branch point"), k


class SteadyBranch:
    def __init__(self, problem, nev=6, fd_step=2e-4):
        self.problem, self.nev, self.fd_step = problem, nev, fd_step
        self.ndof = problem.ndof

    def measures(self, point):
        return self.problem.measures(point)

    def spectrum(self, point, nev=None):
        """Rightmost eigenvalues (1/tau) and vectors at a steady point (SLEPc, plain Krylov-Schur)."""
        pb = self.problem
        w, V, _ = rightmost(pb, pb.filament(point.lam), point.q, nev or self.nev, self.fd_step)
        return w, V

    def unstable(self, values, point):
        return int(np.sum(np.real(values) > 0))

    def resolved(self, values):
        return True

    def bifurcation_type(self, values, point, turned_back, change):
        return steady_bifurcation(values, turned_back, change)

    def crossing_error(self, kind, state, mu, lo, hi):
        """A steady state carries no time-step error: the bracket is the located point's error."""
        return None


class PeriodicBranch:
    def __init__(self, problem, nev=6, fd_step=1e-4, off_plane=None):
        """off_plane: for a branch of planar orbits of the 3D model solved in the planar model (`problem`),
        the 3D problem whose off-plane block gives the other multipliers."""
        self.problem, self.nev, self.fd_step, self.off_plane = problem, nev, fd_step, off_plane
        self.model = off_plane or problem          # the model's own problem: symmetries, unit multipliers
        self.ndof = self.model.ndof
        self.rings_agree = True           # multiple shooting: the last spectrum's rings of roots agreed

    def measures(self, point):
        out = self.problem.measures(point)
        out["n_trivial"] = self.model.trivial_count(self.model.filament(point.lam), point.q)
        return out

    def spectrum(self, point, nev=None):
        solve = dict(h=self.fd_step, nev=nev or self.nev, strict=False)
        if self.off_plane is None:
            mu, V, info = multipliers(self.problem, point, **solve)
        else:
            mu, V, info = split_multipliers(self.problem, self.off_plane, point, **solve)
        self.rings_agree = info.get("resolved", True)
        if self.problem.comm is not None:      # ranks sharing a branch decide on the same numbers
            mu, V, self.rings_agree = self.problem.comm.bcast((mu, V, self.rings_agree), root=0)
        fil = self.model.filament(point.lam)
        # which multipliers are the symmetries' (point.trivial: indices into mu), by their vectors
        point.trivial = trivial_indices(mu, V, self.model.symmetry_directions(fil, point.q))
        return mu, V

    def segments_for_growth(self, values):
        """The fewest segments (problems.periodic.segments_for) for the growth over a period that the
        multipliers `values` say, their largest |mu| (a mirror orbit's: of S Phi_{T/2}, over its half)."""
        pb = self.problem
        growth = float(np.max(np.abs(values))) if len(values) else 1.0
        return segments_for(growth, pb.steps // pb.halves)

    def resegment(self, segments):
        """Shoot over `segments` from here on (the branch's problems, its off-plane block's too)."""
        self.problem = self.problem.with_(segments=segments)
        if self.off_plane is not None:
            self.off_plane = self.off_plane.with_(segments=segments)
        self.model = self.off_plane or self.problem
        self.rings_agree = True

    def nontrivial(self, values, point):
        """The multipliers of `values` (the point's last spectrum) that no symmetry pins to 1."""
        fil = self.model.filament(point.lam)
        return split_trivial(values, self.model.trivial_count(fil, point.q), point.trivial)[1]

    def unstable(self, values, point):
        return int(np.sum(np.abs(self.nontrivial(values, point)) > 1))

    def resolved(self, values):
        """Whether the multipliers near the unit circle are worth detecting bifurcations by. Multiple
        shooting: whether the rings of roots of the block-cyclic operator agreed (they part when a
        segment's products are not linear). Single shooting with tangent-linear products: whether the
        largest multiplier is at most LARGEST_RESOLVED_MULTIPLIER; with differences of the map, whether
        the products stayed linear: a perturbation of fd_step grows to fd_step |mu| over a period, and
        beyond ~0.1 rad the difference quotients see the nonlinear map, so that every multiplier is
        wrong (they grow as fd_step falls)."""
        if self.problem.segments > 1:                # the multipliers' rings of roots tell
            return self.rings_agree and len(values) > 0
        if self.problem.derivatives == "tangent":
            return bool(np.max(np.abs(values)) <= LARGEST_RESOLVED_MULTIPLIER)
        return bool(np.max(np.abs(values)) * self.fd_step <= MAX_GROWN_PERTURBATION)

    def bifurcation_type(self, values, point, turned_back, change):
        kind, k = periodic_bifurcation(values, self.nontrivial(values, point), turned_back, change)
        if kind == "period doubling" and self.problem.symmetry == "mirror":
            kind = "symmetry breaking"      # S Phi_{T/2} through -1: the orbit's +1, a pitchfork to asymmetric orbits
        return kind, k

    def coarser(self, divisor):
        """This branch on the map with steps/divisor per period (order, segments, accuracy kept), or None
        where its segments could not have 5 steps each."""
        pb = self.problem
        steps, unit = pb.steps // divisor, pb.halves * pb.segments
        if pb.steps % divisor or steps % unit or steps // unit < 5:
            return None
        off = None if self.off_plane is None else self.off_plane.with_(steps=steps)
        return PeriodicBranch(pb.with_(steps=steps), self.nev, self.fd_step, off)

    def crossing_error(self, kind, state, mu, lo, hi):
        """The time-step error of a located crossing's parameter. The orbit at the located state
        (`state`, at its lam, critical multiplier mu) is solved again on the maps with steps/2 and
        steps/4 (COARSER) and its non-trivial multiplier nearest mu found; with the crossing function g (CROSSING) and
        its slope s across the bracket's ends lo, hi ((point, multipliers) each), the crossing moves by
        d_k = -(g(mu_k) - g(mu)) / s on map k. The estimate is |d_2| / (2^p - 1) (Richardson, p the map's
        order) when |d_4 - d_2| / |d_2| is within a factor 2 of 2^p, else |d_2| itself (also where only
        steps/2 divides into the segments). None for a fold, whose multiplier meets 1 where the slope is
        infinite, or where the coarser maps cannot be solved (the reason in "lam_error_note")."""
        g = CROSSING.get(kind)
        if g is None:
            return {"lam_error_note": f"a {kind}: not estimated (its multiplier crosses where the parameter turns)"}

        def critical(values, point):          # the trivial multipliers' own error is not the crossing's
            return nearest(self.nontrivial(values, point), mu)
        slope = (g(critical(hi[1], hi[0])) - g(critical(lo[1], lo[0]))) / (hi[0].lam - lo[0].lam)
        if not np.isfinite(slope) or slope == 0:
            return {"lam_error_note": "the crossing function does not change across the bracket"}
        shifts, note = [], {}
        for divisor in COARSER:
            coarse = self.coarser(divisor)
            if coarse is None:
                note = {"lam_error_note": f"steps/{divisor} cannot be split into the segments"}
                break
            try:
                point, _ = solve_orbit(coarse.problem, state.q, state.T, lam=state.lam, stations=state.stations,
                                       guess_is_orbit=True)
                values, _ = coarse.spectrum(point)
            except (SolveFailure, ArithmeticError) as err:
                return {"lam_error_note": f"the orbit on the map with steps/{divisor} failed: {err}"}
            shifts.append(-(g(critical(values, point)) - g(mu)) / slope)
        if not shifts:
            return note
        if len(shifts) == 1:                 # the order cannot be checked: the shift itself
            return {"lam_error_estimate": abs(shifts[0]), "lam_error_asymptotic": False,
                    "lam_coarser_shifts": shifts, **note}
        d2, d4 = abs(shifts[0]), abs(shifts[1] - shifts[0])
        rate = 2.0 ** self.problem.order
        asymptotic = bool(d2 > 0 and 0.5 * rate <= d4 / d2 <= 2 * rate)
        return {"lam_error_estimate": d2 / (rate - 1) if asymptotic else d2, "lam_error_asymptotic": asymptotic,
                "lam_coarser_shifts": shifts}


def nearest(values, mu):
    """The multiplier among `values` nearest mu."""
    values = np.asarray(values)
    return complex(values[np.argmin(np.abs(values - mu))])
