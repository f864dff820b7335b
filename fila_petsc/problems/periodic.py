"""Periodic orbits as fixed points of the time-T map of a fixed-step BDF integration (order 2..6), by
single or multiple shooting.

The period T (tau) is split into M segments (`segments`, 1: single shooting) of T/M, each integrated
with steps/M steps; the orbit is carried by its M stations x_0..x_{M-1} (x_0 = the point's q). Chart
about base stations b_j: X = (w_0, .., w_{M-1}, T), x_j = b_j (+) w_j. Residual (rad)
    R(X) = [ Phi_{T/M}(x_j) (-) x_{j+1 mod M}  (j = 0..M-1) ,  F_hat . w_0 ],
the last row the phase condition: the hyperplane through b_0 normal to F_hat, the unit flow F(b_0)/|F|
(or a given phase vector where F vanishes: the trivial orbit at a Hopf point). A perturbation then
grows over one segment only (by about |mu|^(1/M) for a multiplier mu), which keeps difference quotients
linear on orbits too unstable for single shooting.

Mirror symmetry (`symmetry="mirror"`): an orbit with x(t + T/2) = S x(t), S the reflection y -> -y of
the rest plane (P1, which beats to one side of it), is the fixed point of the half-period map
S Phi_{T/2}. The stations then cover half a period, and the last row closes on the reflected start:
    R_{M-1} = S y_{M-1} (-) x_0 = sigma (y_{M-1} (-) S x_0),   sigma = (-wx, wy, -wz) per segment.
The discrete orbit is then exactly symmetric (a full-period map, started at one phase, is not: its start
breaks the shift), so a symmetry-breaking pitchfork stays a pitchfork: a multiplier of S Phi_{T/2}
crossing -1, where symmetric bifurcations cross +1. The multipliers computed are those of S Phi_{T/2}
(mu_h); the orbit's own are their squares.

With a `layout` (model/array.py) the orbit is an array's: its states are the M filaments' (M, N, 4), the
chart every filament's increments in turn, and its products differences of the coupled flow (the
tangent-linear steps are one filament's).

A ring of M filaments (each turned by its polar angle) is invariant under the rotation g by 2 pi / M about
its centre, which in the filaments' own frames moves filament m's state to filament m + 1. A wave of
wavenumber k (`symmetry="wave"`, `wave=k`: filament m leads filament 0 by k m / M periods) satisfies
g x(t) = x(t - k T / M), so with c = gcd(k, M), M' = M / c and j the inverse of k / c modulo M', it is the
fixed point of g^j Phi_{T/M'}: the stations cover T/M', and the last row closes on g^-j x_0, seen from x_0's
side (the increments turned by g^j). The orbit's states are invariant under g^M' (filament m and m + M'
are one another's, k M' / M being whole), with which the monodromy of g^j Phi_{T/M'} then commutes: its
eigenvectors split into c blocks p = 0..c-1 (FourierBlock), perturbations with dx_{m + i M'} = dx_m
exp(2 pi i p i / c), each of the size of M' filaments, and its eigenvalues mu_h give the orbit's multipliers
mu_h^M' exp(-2 pi i p j / c) (g^(j M') on block p). A synchronous state (k = 0) has M blocks of one
filament's size, block p its stability to a wave of wavenumber p; a wave with k and M coprime, one block
and the M-th root of its monodromy."""
import dataclasses
import math

import numpy as np

from ..integrate.bdf import ORDERS, BDFIntegrator, StepFailure, flow_map
from ..integrate.tangent import RecordedFlow
from ..model.locking import phase_lags
from ..model.tau import relaxation_time
from ..solvers.accuracy import Accuracy
from ..solvers.differences import CentralDifferenceJacobian, CyclicOperator, ForwardDifferenceJacobian
from ..solvers.newton import guarded
from ..solvers.parallel import shared
from .point import Point
from .shooting_tangent import BorderedTangent, SegmentTangent, ShootingTangent
from .steady import check_param, model_at, param_value

DIFFERENCES = ("forward", "central")
# Jacobian and monodromy products: tangent-linear steps (no difference of a flow, so none amplified),
# or differences of the flow (DIFFERENCES for the corrector; central for monodromies)
DERIVATIVES = ("tangent", "differences")
SYMMETRIES = ("none", "mirror", "wave")
# the parts of a period the stations of each symmetry cover one of (a wave's: M / gcd(k, M), WaveShift)
HALVES = {"none": 1, "mirror": 2}
SEGMENT_GROWTH = 100.0      # the most a perturbation may grow over one segment: h = 1e-4 stays linear


def fewest_segments(growth):
    """The fewest segments over which a perturbation growing by `growth` in a period grows by at most
    SEGMENT_GROWTH per segment (growth^(1/M))."""
    return max(1, int(np.ceil(np.log(max(growth, 1.0)) / np.log(SEGMENT_GROWTH) - 1e-12)))


def segments_for(growth, steps, min_steps=5):
    """The fewest segments M (fewest_segments) that divide `steps` with at least min_steps steps each; the
    most segments allowed if none is enough."""
    allowed = [m for m in range(1, steps // min_steps + 1) if steps % m == 0]
    least = fewest_segments(growth)
    enough = [m for m in allowed if m >= least]
    return enough[0] if enough else allowed[-1]


class Shooting:
    """The flow of one filament over a duration with a fixed number of steps of the BDF of the given
    order, times in tau; each call is counted in periods (`counter`: a segment of 1/M period counts 1/M)."""

    def __init__(self, fil, tau, steps, inner_tol, order=2, counter=None, share=1.0):
        self.fil, self.tau, self.steps, self.inner_tol = fil, tau, int(steps), float(inner_tol)
        self.order, self.counter, self.share = order, counter, share

    def flow(self, q, duration, steps=None):
        """The flow over `duration` (tau) with this map's steps, or `steps` of the same order (a part of
        the work, counted as such)."""
        steps = self.steps if steps is None else int(steps)
        if self.counter is not None:
            self.counter.maps += self.share * steps / self.steps
        return flow_map(self.fil, q, duration * self.tau, steps, self.order, tol=self.inner_tol)


class PeriodicProblem:
    kind = "periodic"

    def __init__(self, params, param="f", steps=200, accuracy=Accuracy(), differences="forward", segments=1,
                 comm=None, derivatives="tangent", order=2, symmetry="none", layout=None, wave=0):
        layout = layout if layout is not None and layout.M > 1 else None
        check_param(param, layout)
        if differences not in DIFFERENCES:
            raise ValueError(f"differences {differences!r}: allowed {DIFFERENCES}")
        if order not in ORDERS:
            raise ValueError(f"order {order}: allowed {ORDERS[0]}..{ORDERS[-1]}")
        if derivatives not in DERIVATIVES:
            raise ValueError(f"derivatives {derivatives!r}: allowed {DERIVATIVES}")
        if symmetry not in SYMMETRIES:
            raise ValueError(f"symmetry {symmetry!r}: allowed {SYMMETRIES}")
        if symmetry == "mirror":
            mirror_allowed(params)
        if layout is not None and derivatives == "tangent":
            raise ValueError("tangent derivatives are one filament's: an array's orbit takes differences")
        if layout is not None and symmetry == "mirror":
            raise ValueError("symmetry 'mirror': an array's orbit takes none or wave")
        self.layout = layout
        self.wave = WaveShift(layout, wave) if symmetry == "wave" else None
        # the part of a period the stations cover: half of it with the mirror symmetry, 1/M' for a wave
        self.symmetry = symmetry
        self.halves = self.wave.parts if self.wave is not None else HALVES[symmetry]
        if segments < 1 or steps % (self.halves * segments):
            raise ValueError(f"{segments} segments" + (" over half a period" if self.halves == 2 else "")
                             + f" must divide {steps // self.halves} steps")
        self.segment_steps = steps // (self.halves * segments)
        if self.segment_steps < order:
            raise ValueError(f"{self.segment_steps} steps per segment: the BDF{order} map needs at least {order}")
        self.params, self.param, self.accuracy = params, param, accuracy
        self.steps, self.segments = int(steps), int(segments)
        # corrector products: forward (one time-T map each) or central (two, O(h^2): unstable orbits)
        self.differences = differences
        self.derivatives = derivatives
        # the time-T map: the fixed-step BDF of this order (its start: integrate/bdf.py)
        self.order = order
        self.tau = relaxation_time(params)
        self.ndof = params.ndof * (1 if layout is None else layout.M)
        self.nu = self.segments * self.ndof + 1
        self.in_norm = np.append(np.ones(self.nu - 1, dtype=bool), False)   # the period is left out
        self.maps = 0.0                  # periods integrated so far (a segment counts 1/M), all ranks'
        # the segments' integrations are spread over comm's ranks (mpi4py), which all run the same solve
        self.comm = comm
        self._recorded = {}              # the last `segments` recorded segment flows (recorded_segment)

    def filament(self, lam=None):
        """The model at parameter lam (this problem's by default): a Filament, or the FilamentArray."""
        return model_at(self.params, self.layout, self.param, lam)

    def with_(self, steps=None, symmetry=None, segments=None):
        """This problem with another number of steps per period, symmetry or segments (everything else kept)."""
        return PeriodicProblem(self.params, self.param, steps or self.steps, self.accuracy, self.differences,
                               segments or self.segments, self.comm, self.derivatives, self.order,
                               symmetry or self.symmetry, self.layout, 0 if self.wave is None else self.wave.k)

    def lam(self):
        return param_value(self.params, self.layout, self.param)

    def period_map(self, fil):
        """The flow over whole periods (steps steps), counted."""
        return Shooting(fil, self.tau, self.steps, self.accuracy.inner_tol, self.order, self)

    def segment_map(self, fil):
        """The flow over one segment (its segment_steps), counted as its part of a period."""
        return Shooting(fil, self.tau, self.segment_steps, self.accuracy.inner_tol, self.order, self,
                        self.segment_steps / self.steps)

    def segment_duration(self, T):
        """One segment's part of the period T: T/M, or T/(2M) over the half period of a mirror orbit."""
        return T / (self.halves * self.segments)

    def next_station(self, fil, x, j):
        """The state segment j ends on at a solution: x_{j+1}; after the last, x_0, S x_0 (mirror) or
        g^-j x_0 (wave)."""
        if j + 1 < self.segments:
            return x[j + 1]
        if self.wave is not None:
            return self.wave.back(x[0])
        return fil.mirror(x[0]) if self.halves == 2 else x[0]

    def next_station_tangent(self, fil, dx, j):
        """The lab rotation of next_station along the stations' lab rotations dx."""
        if j + 1 < self.segments:
            return dx[j + 1]
        return fil.mirror_increments(dx[0]) if self.halves == 2 else dx[0]

    def closing_row(self, fil, r, j):
        """Residual row j from r = y_j (-) next_station: the last row of a mirror orbit seen from x_0's
        side, sigma r = S y (-) x_0, so that its derivative in w_0 is -I at a solution, as the others'; a
        wave's likewise g^j y (-) x_0, the increments r turned by g^j."""
        if j + 1 < self.segments or self.halves == 1:
            return r
        return self.wave.forward_increments(r) if self.wave is not None else fil.mirror_increments(r)

    # -- stations and chart ----------------------------------------------------------------------
    def stations(self, point):
        """The point's M stations (M, N, 4): stored with the point, else integrated from its q."""
        if point.stations is not None:
            return point.stations
        out = [point.q]
        if self.segments > 1:
            seg = self.segment_map(self.filament(point.lam))
            for _ in range(self.segments - 1):
                out.append(seg.flow(out[-1], self.segment_duration(point.T)))
        return np.array(out)

    def with_stations(self, point):
        """The point with its stations attached (multiple shooting; single shooting needs none)."""
        if self.segments == 1 or point.stations is not None:
            return point
        return dataclasses.replace(point, stations=self.stations(point))

    def unknowns(self, point):
        return np.append(np.zeros(self.nu - 1), point.T)

    def point_from(self, base, u, lam):
        fil = self.filament(lam)
        n, b = self.ndof, self.stations(base)
        x = [fil.perturb(b[j], u[j * n:(j + 1) * n]) for j in range(self.segments)]
        return Point(x[0], float(u[-1]), float(lam), stations=np.array(x) if self.segments > 1 else None)

    def chart(self, point, base):
        fil = self.filament(base.lam)
        a, b = self.stations(point), self.stations(base)
        return np.concatenate([fil.difference(a[j], b[j]) for j in range(self.segments)] + [[point.T]])

    # -- residual and Jacobians ---------------------------------------------------------------
    @staticmethod
    def flow_normal(fil, q):
        fq = fil.rhs(q)
        return fq / np.linalg.norm(fq)

    def recorded_segment(self, fil, x, T):
        """The recorded flow (RecordedFlow) of one segment from x over T/M (tau), counted. The last
        `segments` flows are kept, keyed by the start, period and parameters, so that the Jacobian and the
        monodromy at a point whose residual was just evaluated linearise those very flows instead of
        integrating them again."""
        key = (fil.p, x.tobytes(), float(T))
        flow = self._recorded.pop(key, None)
        if flow is None:
            flow = RecordedFlow(fil, x, T * self.tau / self.steps, self.segment_steps, self.order,
                                tol=self.accuracy.inner_tol)
            self.maps += self.segment_steps / self.steps
        self._recorded[key] = flow
        while len(self._recorded) > self.segments:
            self._recorded.pop(next(iter(self._recorded)))
        return flow

    def shooting_residual(self, fil, stations, fhat, X):
        """R(X) about the base stations; raises ArithmeticError or StepFailure for an unphysical trial
        (T <= 0, through the wall, a step that did not converge). With tangent derivatives the segments'
        flows are recorded (recorded_segment) for the Jacobian that follows."""
        M, n = self.segments, self.ndof
        x = [fil.perturb(stations[j], X[j * n:(j + 1) * n]) for j in range(M)]
        if not X[-1] > 0:
            raise ArithmeticError(f"non-positive period T = {X[-1]:.4g}")
        if self.derivatives == "tangent":
            def end(j):
                return self.recorded_segment(fil, x[j], X[-1]).q
        else:
            seg = self.segment_map(fil)

            def end(j):
                return seg.flow(x[j], self.segment_duration(X[-1]))
        rows = self.over_segments(
            lambda j: self.closing_row(fil, fil.difference(end(j), self.next_station(fil, x, j)), j))
        return np.concatenate(rows + [[fhat @ X[:n]]])

    def over_segments(self, compute):
        """[compute(j) for each segment j], spread over the ranks of comm and gathered on every rank, with
        the integrations of every rank counted; a failed step on one rank fails every rank alike."""
        if self.comm is None or self.comm.Get_size() == 1:
            return [compute(j) for j in range(self.segments)]
        before = self.maps
        out = shared(self.comm, self.segments, compute, (ArithmeticError, StepFailure))
        self.maps = before + self.comm.allreduce(self.maps - before)
        return out

    def phase_normal(self, base, phase_vector=None):
        """The phase condition's normal: phase_vector where given, else the unit flow at base."""
        if phase_vector is not None:
            return phase_vector
        return self.flow_normal(self.filament(base.lam), base.q)

    def solver_residual(self, fil, base):
        """R about the point `base` inside a PETSc solve: a failed trial gives a huge residual (its reason
        in .last_failure)."""
        stations, fhat = self.stations(base), self.flow_normal(fil, base.q)
        return guarded(lambda X: self.shooting_residual(fil, stations, fhat, X), self.nu,
                       (ArithmeticError, StepFailure))

    def residual_function(self, base, phase_vector=None):
        """R(u, lam) about the point `base`, guarded (continuation correctors); the phase condition normal
        to `phase_vector` where given (the flow vanishes on a Hopf point's trivial orbit)."""
        stations, fhat = self.stations(base), self.phase_normal(base, phase_vector)

        def residual(u, lam):
            fil = self.filament(lam)
            return guarded(lambda X: self.shooting_residual(fil, stations, fhat, X), self.nu,
                           (ArithmeticError, StepFailure))(u)
        return residual

    def newton_jacobian(self, fil, base, residual):
        """The Jacobian context of the orbit solve's residual about `base` (solver_residual)."""
        if self.derivatives == "tangent":
            return ShootingTangent(self, fil, self.stations(base), self.flow_normal(fil, base.q))
        return ForwardDifferenceJacobian(residual, self.accuracy.orbit().fd_step)

    def preconditioner(self):
        """y = P^-1 x for the cyclic system (multiple shooting), P the block shift of its -I blocks
        (row j: -w_{j+1}); the period and any later unknowns (the corrector's parameter) are kept. The
        right-preconditioned operator is I minus the block-cyclic operator of the segment monodromies,
        whose eigenvalues cluster at 1 for this stiff flow, where the unpreconditioned cyclic system's
        lie around the M-th roots of unity (about M times the GMRES iterations). None for single
        shooting, whose system needs none."""
        M, n = self.segments, self.ndof
        if M == 1:
            return None

        def apply(x):
            y = x.copy()
            y[:M * n] = -np.roll(x[:M * n], n)          # w_k = -x_{k-1}
            return y
        return apply

    def corrector_tolerances(self, n):
        return self.accuracy.corrector(n, "periodic", self.differences)

    def corrector_jacobian(self, H, n, base, phase_vector, border, lam_scale):
        """The Jacobian context of the corrector's H(X) = [G(u, s lam_scale); border . (X - X_pred)], G the
        residual_function(base, phase_vector)."""
        h = self.corrector_tolerances(n).fd_step
        if self.derivatives == "tangent":            # the parameter's column by central differences
            return BorderedTangent(self, H, self.stations(base), self.phase_normal(base, phase_vector), border,
                                   lam_scale, self.accuracy.corrector(n, "periodic", "central").fd_step)
        if self.differences == "forward":
            return ForwardDifferenceJacobian(H, h)
        return CentralDifferenceJacobian(H, h)

    def segment_monodromies(self, fil, point, h):
        """Shell-ready contexts for D Phi_{T/M} at each station, from the chart at b_j to the chart at
        b_{j+1} (central differences of step h, two segment maps per product)."""
        if self.derivatives == "tangent":
            return [SegmentTangent(self, fil, point, j) for j in range(self.segments)]
        b, M, T = self.stations(point), self.segments, point.T
        seg = self.segment_map(fil)
        out = []
        for j in range(M):
            ctx = CentralDifferenceJacobian(
                lambda w, j=j: self.closing_row(fil, fil.difference(seg.flow(fil.perturb(b[j], w),
                                                                             self.segment_duration(T)),
                                                                    self.next_station(fil, b, j)), j), h)
            ctx.set_base(np.zeros(fil.ndof))
            out.append(ctx)
        return out

    def monodromy_dimension(self, fil):
        """The size of a segment monodromy block (the state's)."""
        return fil.ndof

    def monodromy_operator(self, fil, point, h):
        """Shell-ready context whose eigenvalues give the multipliers: the monodromy D Phi_T in the chart
        at q (single shooting; D (S Phi_{T/2}) for a mirror orbit), or the block-cyclic operator of the
        segment monodromies, whose eigenvalues are the M-th roots of the multipliers (multiple shooting). No perturbation then grows past one
        segment's amplification, and no product of huge and tiny factors is formed: the difference noise
        stays relative to a segment's amplification, not to the largest multiplier's."""
        blocks = self.segment_monodromies(fil, point, h)
        n = self.monodromy_dimension(fil)
        return blocks[0] if self.segments == 1 else CyclicOperator(blocks, n, self.over_segments)

    # -- symmetries and measures ----------------------------------------------------------------
    def symmetry_directions(self, fil, q):
        """The state directions of the unit multipliers that symmetry gives an orbit through q: the time
        shift (the flow F(q)), and in the isotropic 3D case the rotation about z (frames turned back about
        t), unless the orbit is a rotating wave, whose time shift is that rotation. Unit vectors."""
        out = [self.flow_normal(fil, q)]
        p = fil.p
        # an array's bases break the rotation about each filament's own axis
        if p.planar or p.kappa0 != 0 or not p.isotropic or self.layout is not None:
            return out
        generator = (np.array([0.0, 0.0, 1.0]) - fil.tangents(q)[1:]).ravel()
        generator /= np.linalg.norm(generator)
        if abs(generator @ out[0]) <= 0.999:
            out.append(generator)
        return out

    def trivial_count(self, fil, q):
        """Unit multipliers by symmetry (see symmetry_directions)."""
        return len(self.symmetry_directions(fil, q))

    def one_period(self, fil, point):
        """States over one period (steps + 1, N, 4), each segment integrated from its station as the
        shooting map does (a mirror orbit's second half reflected from its first), and the mean of the
        curvature energy (K_B/L; an array's: of each filament's, averaged over the filaments)."""
        T, n = point.T, self.segment_steps
        states = []
        for b in self.stations(point):
            integ = BDFIntegrator(fil, T * self.tau / self.steps, self.order, tol=self.accuracy.inner_tol)
            integ.start(b)
            segment = [integ.q] + [integ.step() for _ in range(n)]
            states.extend(segment[:-1])          # the segment's end is the next station's start
        end = segment[-1]
        if self.wave is not None:      # part i of the period: the first part's states turned by g^-(j i)
            first = list(states)
            for part in range(1, self.halves):
                states += [self.wave.back(s, part) for s in first]
            end = self.wave.back(end, self.halves - 1)
        elif self.halves == 2:
            states += [fil.mirror(s) for s in states]
            end = fil.mirror(end)
        states.append(end)
        energy = np.mean([fil.curvature_energy(s) for s in states[:-1]])   # periodic: the rectangle rule
        return np.array(states), float(energy)

    def measures(self, point):
        """The mean bending energy (K_B/L), the tip, the unit multipliers' count and the excursion: how far
        the states over the period move from the start (rad); an array's also each filament's tip (M, 3)
        and its phase lag on filament 0 (periods) and whether it runs filament 0's path reflected
        (model/locking.py)."""
        fil = self.filament(point.lam)
        states, energy = self.one_period(fil, point)
        out = {"mean_bending_energy": energy, "tip": fil.tip(point.q), "n_trivial": self.trivial_count(fil, point.q),
               "excursion": excursion(fil, states)}
        if self.layout is not None:
            lags, mirrored = phase_lags(fil, states)
            out.update(phase_lags=lags, mirrored=mirrored.astype(int))
        return out


def excursion(fil, states):
    """How far the states over a period move from the first (rad, the largest component)."""
    return max(float(np.max(np.abs(fil.difference(q, states[0])))) for q in states)


class WaveShift:
    """The wave of wavenumber k on a ring layout (module docstring): its parts M' = M / gcd(k, M) of the
    period, the shift j (g^j Phi_{T/M'} fixes the orbit), the c = gcd(k, M) blocks of its monodromy, and
    the moves of states and increments by g^-j."""

    def __init__(self, layout, k):
        if layout is None or not layout.ring_symmetric():
            raise ValueError("symmetry 'wave' needs a ring of filaments (each turned by its polar angle), which the "
                             "rotation by 2 pi / M maps onto itself")
        self.M, self.k = layout.M, int(k)
        self.blocks = math.gcd(self.k % self.M, self.M)
        self.parts = self.M // self.blocks
        self.shift = pow((self.k % self.M) // self.blocks, -1, self.parts) if self.parts > 1 else 0

    def back(self, x, times=1):
        """g^-(j times) x for states x (M, N, 4): filament m's state moved to filament m - j times."""
        return np.roll(x, -self.shift * times, axis=0)

    def forward_increments(self, r):
        """g^j of increments r (M ndof,): filament m's moved to filament m + j."""
        return np.roll(np.reshape(r, (self.M, -1)), self.shift, axis=0).ravel()

    def multiplier(self, mu_h, p):
        """The orbit's multiplier from an eigenvalue mu_h of block p of g^j Phi_{T/M'}'s monodromy."""
        return mu_h ** self.parts * np.exp(-2j * np.pi * p * self.shift / self.blocks)


class FourierBlock:
    """Block p of a wave problem's monodromy (module docstring): its products are the problem's, on the
    perturbations dx_{r + i M'} = Re(v_r exp(2 pi i p i / c)) of the first M' filaments' v, read back by the
    same Fourier sum. Blocks 0 and c/2 are real (v real, M' ndof); any other is realified with its
    conjugate block c - p (v = a + i b, 2 M' ndof unknowns (a, b)): its eigenvalues are both blocks'."""

    def __init__(self, problem, p):
        self.problem, self.p = problem, p

    def __getattr__(self, name):
        return getattr(self.problem, name)

    @property
    def real(self):
        return self.p == 0 or 2 * self.p == self.problem.wave.blocks

    def monodromy_dimension(self, fil):
        return (1 if self.real else 2) * self.problem.wave.parts * fil.p.ndof

    def segment_monodromies(self, fil, point, h):
        wave = self.problem.wave
        return [FourierRestricted(block, wave.blocks, wave.parts * fil.p.ndof, self.p)
                for block in self.problem.segment_monodromies(fil, point, h)]

    def monodromy_operator(self, fil, point, h):
        return PeriodicProblem.monodromy_operator(self, fil, point, h)


class FourierRestricted:
    """Shell-ready context of a block's products on Fourier mode p over c repeats of n unknowns
    (FourierBlock)."""

    def __init__(self, block, c, n, p):
        self.block, self.c, self.n, self.p = block, c, n, p
        self.phase = np.exp(2j * np.pi * p * np.arange(c) / c)
        self.real = p == 0 or 2 * p == c

    @property
    def failure(self):
        return getattr(self.block, "failure", None)

    def apply(self, w):
        v = w if self.real else w[:self.n] + 1j * w[self.n:]
        u = self.block.apply(np.real(np.outer(self.phase, v)).ravel()).reshape(self.c, self.n)
        back = (1 if self.real else 2) / self.c * (np.conj(self.phase) @ u)
        return np.real(back) if self.real else np.concatenate([back.real, back.imag])

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)


def mirror_allowed(params):
    """Mirror-symmetric shooting needs the 3D model, and a rest plane that is the only one: in the
    isotropic straight case (kappa0 = 0, beta = 1) the rotation about z turns the mirror plane, and its
    unit multiplier becomes one of S Phi_{T/2} at -1."""
    if params.planar:
        raise ValueError("mirror symmetry (y -> -y with a half-period shift) needs the 3D model: a planar orbit "
                         "lies in the mirror plane")
    if params.kappa0 == 0 and params.isotropic:
        raise ValueError("mirror symmetry needs kappa0 != 0 or beta != 1: the isotropic straight filament has "
                         "no one mirror plane (every plane through z is one)")


class OffPlaneBlock:
    """The off-plane block of a 3D PeriodicProblem at a planar orbit. The reflection y -> -y leaves the
    (x, z) plane and the model invariant, so the linearisation about an orbit in that plane does not mix
    rotations about y (in-plane: the planar model's) with those about x and z (off-plane): the 3D
    multipliers are those of the planar model's monodromy and of this block. The block's products are
    the 3D problem's, restricted to the off-plane components of the chart at each station; everything
    else is the 3D problem's."""

    def __init__(self, problem):
        self.problem = problem

    def __getattr__(self, name):
        return getattr(self.problem, name)

    @staticmethod
    def components(fil):
        """Indices of the off-plane components (about x and z) among the 3D chart's (N - 1, 3)."""
        return np.array([3 * i + k for i in range(fil.p.N - 1) for k in (0, 2)])

    def monodromy_dimension(self, fil):
        return len(self.components(fil))

    def segment_monodromies(self, fil, point, h):
        index = self.components(fil)
        return [Restricted(block, index, fil.ndof) for block in self.problem.segment_monodromies(fil, point, h)]

    def monodromy_operator(self, fil, point, h):
        return PeriodicProblem.monodromy_operator(self, fil, point, h)


class Restricted:
    """Shell-ready context of a block's products restricted to the components `index` of its n."""

    def __init__(self, block, index, n):
        self.block, self.index, self.n = block, index, n

    @property
    def failure(self):
        return getattr(self.block, "failure", None)

    def apply(self, w):
        full = np.zeros(self.n)
        full[self.index] = w
        return self.block.apply(full)[self.index]

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)
