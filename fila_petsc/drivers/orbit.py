"""A periodic orbit and its Floquet multipliers from a guess, in one call: the workflow of `fila orbit`.

    settings = OrbitSettings(accuracy=1e-8)
    result = periodic_orbit(FilamentParams(f=40), q0, T0, settings)
    result.T, result.multipliers, result.summary["stable"]
    result.save("orbit.h5")

The shooting problem is chosen from the settings and the guess (the steps from the accuracy, the
segments from the guess's growth, a planar guess of the 3D model solved in the planar model with its
off-plane multipliers from their block, a mirror orbit over half a period); the result carries what
`fila orbit` prints and stores. With a `layout` (model/array.py) the orbit is an array's: a phase-locked
state, its summary with each filament's phase lag, the relative-phase multipliers and the locking
strength (model/locking.py). Every rank of `comm` runs the same solve (the segments' integrations
and the dense Floquet columns split over them) and holds the same result."""
import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..io.hdf5 import plain, read_array_layout, read_attrs, read_points, versions, write_points
from ..model.array import ArrayLayout
from ..model.filament import Filament
from ..model.locking import phase_lags, phase_shares
from ..model.params import FilamentParams
from ..model.tau import relaxation_time
from ..model import geometry
from ..integrate.bdf import ORDERS
from ..problems.periodic import HALVES, SYMMETRIES, PeriodicProblem, WaveShift, excursion, fewest_segments
from ..solvers.accuracy import Accuracy
from ..solvers.newton import SolveFailure
from ..spectra.floquet import (exponents, multipliers, split_multipliers, split_trivial, symmetry_blocks,
                               trivial_indices, wave_multipliers)
from ..states.guess import initial_guess, last_quarter_period, replicated
from ..states.orbit import segments_needed, solve_orbit, steady_collapse
from ..states.resolution import resolve_orbit
from . import check_choices

START_STEPS = 50      # the first level when the steps are chosen
# the map's order when the steps are chosen: BDF5 reached the whirling period to 1e-9 at 200 steps, where
# order 4 needed 800 and Richardson-extrapolated BDF2 1400 (docs/numerics.md)
CHOSEN_ORDER = 5
# Newton stops at |R|_inf <= A/100 rad (a residual r moves the period by ~r relative: far below the step
# error the estimates measure), but not below 1e-10 (N/20)^2: the steps inside are solved to a hundredth
# of it, and their residual's round-off grows with N (~1e-12 at N = 20, 2-3e-12 at N = 40)
NEWTON_SHARE, NEWTON_FLOOR = 0.01, 1e-10
# an orbit whose spectrum reaches inside the unit circle with none of its symmetries' multipliers within
# UNIT_MISS of 1 is not the orbit they describe
UNIT_MISS = 0.1
FLOQUET_METHODS = ("slepc", "dense", "both", "none")
DERIVATIVES = ("tangent", "differences")
PLANAR_CHOICES = ("auto", "false")
PLANAR_GUESS = 1e-8   # rad: a 3D guess this close to the (x, z) plane is a planar orbit's
# a multiplier whose vector lies mostly (by this share of its norm) in the filaments' relative time shifts
# is a relative-phase multiplier of an array's orbit
PHASE_SHARE = 0.5


def planar_guess(params, q):
    """Whether a 3D model's orbit guess q lies in the (x, z) plane (to PLANAR_GUESS)."""
    return not params.planar and geometry.off_plane(q) <= PLANAR_GUESS


@dataclass(frozen=True)
class OrbitSettings:
    """How an orbit is solved (the -orbit_* and -floquet_* options of `fila orbit -help`).

    steps: steps per period of the time-T map; 0: chosen from `accuracy`, doubled from START_STEPS until
        the estimated errors of the period, the mean bending energy and the multipliers meet it.
    segments: shooting segments; 0: the fewest over which the guess's growth per segment stays below 100.
    order: the map's BDF order; 0: CHOSEN_ORDER when the steps are chosen, else 2.
    planar: "auto" solves a 3D orbit whose guess lies in the (x, z) plane in the planar model; "false" in 3D.
    symmetry: "mirror" shoots a P1 orbit over half a period onto its reflection; "wave" an array's wave of
        wavenumber `wave` on a ring over 1/M' of a period onto its filaments moved on, its multipliers from
        the blocks of its monodromy (problems/periodic.py).
    floquet_method: slepc | dense | both | none; nev multipliers, floquet_fd_step the difference step
        (rad) of monodromy products with derivatives="differences"."""
    steps: int = 0
    segments: int = 1
    max_it: int = 25
    max_steps: int = 6400
    accuracy: float = 1e-6
    order: int = 0
    derivatives: str = "tangent"
    planar: str = "auto"
    symmetry: str = "none"
    wave: int = 0
    floquet_method: str = "slepc"
    floquet_fd_step: float = 1e-4
    nev: int = 6

    def __post_init__(self):
        check_choices(self, order=(0,) + ORDERS, derivatives=DERIVATIVES, planar=PLANAR_CHOICES, symmetry=SYMMETRIES,
                      floquet_method=FLOQUET_METHODS)

    @property
    def chosen(self):
        """Whether the steps are chosen from the accuracy."""
        return self.steps == 0

    @property
    def map_order(self):
        return self.order or (CHOSEN_ORDER if self.chosen else 2)

    def newton_target(self, N):
        """|R|_inf (rad) at which Newton stops."""
        return max(NEWTON_SHARE * self.accuracy, NEWTON_FLOOR * max(1.0, (N / 20) ** 2))

    @property
    def methods(self):
        return {"slepc": ["slepc"], "dense": ["dense"], "both": ["slepc", "dense"], "none": []}[self.floquet_method]


@dataclass
class OrbitResult:
    """A converged orbit: its parameters, start state q ((N, 4) quaternions; an array's (M, N, 4)) and
    period T (tau), the states over one period, the multipliers (complex, the first method's), and
    `summary`, the record `fila orbit -summary` writes (units in summary["units"]); `data` holds the arrays
    a file stores; `layout` an array's ArrayLayout, else None."""
    params: object
    q: np.ndarray
    T: float
    tau: float
    states: np.ndarray
    summary: dict
    data: dict = field(repr=False)
    layout: object = None

    @property
    def multipliers(self):
        return _complex(self.summary.get("floquet_multipliers", []))

    def save(self, path, options_text="", identity=None):
        """The orbit file (docs/hdf5_layout.md: a points file of one point); identity: the run's fingerprint,
        which a rerun that would replace the file compares."""
        attrs = {k: self.summary[k] for k in ("converged", "residual", "period", "mean_bending_energy")}
        attrs["summary"] = json.dumps(self.summary)
        write_points(path, "orbit", self.tau, options_text, [{"params": self.params, "attrs": attrs,
                                                              "data": self.data}], self.summary, identity,
                     layout=self.layout)

    @classmethod
    def load(cls, path):
        """The OrbitResult an orbit file holds (what `save` wrote)."""
        attrs, points = read_points(path)
        if attrs.get("command") != "orbit":
            raise ValueError(f"{path}: not an orbit file (written by fila {attrs.get('command')})")
        point, array = points[0], read_array_layout(path)
        return cls(params=FilamentParams(**{k: plain(v) for k, v in point["params"].items()}), q=point["data"]["q"],
                   T=float(point["attrs"]["period"]), tau=float(read_attrs(path)["tau"]),
                   states=point["data"]["orbit_q"], summary=json.loads(point["attrs"]["summary"]), data=point["data"],
                   layout=None if array is None else ArrayLayout(*array))


def guess_from_file(path, params, T=0.0, at_time=None, M=None):
    """(q0, T0 tau) from a fila file: an IVP trajectory's last frame (or the frame nearest `at_time` tau), the
    period by recurrence unless T is given; an orbit; or a periodic branch's point nearest `params`. With
    M, an array's file of M filaments gives its state (M, N, 4) too."""
    return initial_guess(path, params.N, T, params, at_time, M)


def array_guess(params, layout, q0, T0, phases=None, mirrored=()):
    """(q, T0 tau): an array's orbit guess from (q0, T0): an array's state (M, N, 4) as it is, or one
    filament's (N, 4) orbit guess replicated with the lags `phases` (periods, one per filament; None: in
    phase), filament m at phi_m T0 along one filament's flow from q0, those numbered in `mirrored`
    reflected (y -> -y in their frames: the other sense of whirling; states/guess.py)."""
    q0 = np.asarray(q0, dtype=float)
    check_array_guess(layout, q0, phases, mirrored)
    if q0.ndim == 3:
        return q0, T0
    phases = np.zeros(layout.M) if phases is None else np.asarray(phases, dtype=float)
    return replicated(Filament(params), q0, T0 * relaxation_time(params), phases, tuple(mirrored)), T0


def check_array_guess(layout, q0, phases=None, mirrored=()):
    """ValueError where the guess q0, the lags and the reflected filaments cannot make the array's guess
    (array_guess)."""
    if np.ndim(q0) == 3:
        if len(q0) != layout.M:
            raise ValueError(f"the guess holds {len(q0)} filaments' states: the layout has {layout.M}")
        if phases is not None or len(mirrored):
            raise ValueError("phase lags and reflections replicate one filament's guess: this guess is already an "
                             "array's")
    elif phases is not None and np.shape(phases) != (layout.M,):
        raise ValueError(f"{np.size(phases)} phase lags: the layout has {layout.M} filaments")
    if any(not 0 <= m < layout.M for m in mirrored):
        raise ValueError(f"reflected filaments {list(mirrored)}: allowed 0..{layout.M - 1}")


def guess_from_trajectory(trajectory, T=0.0):
    """(q0, T0 tau) from a Trajectory in memory (drivers/ivp.py): its last frame, the period by recurrence
    of the tip over its last quarter unless T is given. Raises ValueError where it does not recur."""
    if T:
        return trajectory.q[-1], T
    T0 = last_quarter_period(trajectory.t, trajectory.tip)
    if T0 is None:
        raise ValueError("the last quarter of the trajectory does not recur: integrate longer or give T")
    return trajectory.q[-1], T0


class _Shooting:
    """The shooting problems of one orbit solve: the model solved in (planar for a planar guess of the 3D
    model; an array's at its layout), the segments and the first level's steps, and the multipliers of a
    problem's orbit."""

    def __init__(self, params, q0, T0, settings, comm, say, layout=None):
        self.params, self.settings, self.comm = params, settings, comm
        s = settings
        self.layout = layout if layout is not None and layout.M > 1 else None
        # the tangent-linear steps are one filament's: an array's products are differences of its flow
        self.derivatives = s.derivatives if self.layout is None else "differences"
        if self.layout is not None:
            say(f"fila orbit: an array of {self.layout.M} filaments coupled through the fluid; its Jacobian and "
                "monodromy products are differences of the coupled flow")
        if s.symmetry == "wave" and self.layout is None:
            raise ValueError("symmetry 'wave' is a ring's: give the ring's layout")
        self.halves = WaveShift(self.layout, s.wave).parts if s.symmetry == "wave" else HALVES[s.symmetry]
        self.split = self.layout is None and s.planar == "auto" and planar_guess(params, q0)
        self.solved = params.with_(planar=True) if self.split else params
        if self.split:
            say(f"fila orbit: the guess lies in the (x, z) plane (to {geometry.off_plane(q0):.1e} rad): solved in "
                "the planar model, off-plane multipliers from the 3D linearisation's off-plane block (-orbit_planar "
                "false: 3D)")
            q0 = geometry.onto_plane(q0)
        steps, self.segments = s.steps or START_STEPS, s.segments
        if self.segments == 0:
            self.segments, growth, T0 = segments_needed(
                PeriodicProblem(self.solved, steps=s.steps or 200, symmetry=s.symmetry, derivatives=self.derivatives,
                                layout=self.layout, wave=s.wave), q0, T0)
            if s.chosen:
                self.segments = fewest_segments(growth ** (1 / self.halves))
            say(f"fila orbit: the guess grows perturbations by about {growth:.3g} per period: {self.segments} "
                "segment(s)")
        if s.chosen:    # the first level: at least 5 steps per segment, a multiple of the segments (x 2: mirror)
            unit = self.halves * self.segments
            steps = unit * -(-max(steps, 5 * unit) // unit)
        self.q0, self.T0, self.steps = q0, T0, steps
        self.accuracy = Accuracy(s.newton_target(params.N))

    def problem_at(self, n, model=None):
        s = self.settings
        return PeriodicProblem(model or self.solved, steps=n, accuracy=self.accuracy, segments=self.segments,
                               comm=self.comm, derivatives=self.derivatives, order=s.map_order, symmetry=s.symmetry,
                               layout=self.layout, wave=s.wave)

    def spectrum(self, problem, point, method):
        """(mu, V, info): the orbit's multipliers by `method` (a mirror orbit's: the squares of those of
        S Phi_{T/2}, kept in info; a planar split's: both blocks, in info), each one's symmetry block in
        info["blocks"] (a mirror orbit's: one block, "whole")."""
        s = self.settings
        solve = dict(h=s.floquet_fd_step, nev=s.nev, method=method, column_comm=self.comm)
        if self.split:
            return split_multipliers(problem, self.problem_at(problem.steps, self.params), point, **solve)
        if s.symmetry == "wave":
            return wave_multipliers(problem, point, **solve)
        mu, V, finfo = multipliers(problem, point, **solve)
        mu, V = mu[:s.nev], V[:, :s.nev]
        finfo["blocks"] = symmetry_blocks(V, not self.solved.planar)
        if s.symmetry == "mirror":     # those of S Phi_{T/2}; the orbit's are their squares (same vectors, same order)
            finfo["half_period_multipliers"] = mu
            finfo["blocks"] = np.array(["whole"] * len(mu))
            mu = mu ** 2
        return mu, V, finfo


def periodic_orbit(params, q0, T0, settings=OrbitSettings(), comm=None, log=None, layout=None):
    """The orbit of model `params` from the guess (q0, T0 tau), solved as `settings` say; returns an
    OrbitResult. `log(line)` receives the progress lines (None: quiet). Raises SolveFailure (with the
    solver's reasons) when Newton or the accuracy target fails. With a `layout` (model/array.py) the orbit
    is the array's, q0 its (M, N, 4) guess (array_guess)."""
    say = log or (lambda line: None)
    comm = comm if comm is not None and comm.Get_size() > 1 else None
    s, p = settings, params
    if layout is not None and layout.M > 1 and np.ndim(q0) != 3:
        raise ValueError("an array's orbit needs every filament's guess (M, N, 4): array_guess makes one")
    shooting = _Shooting(params, q0, T0, settings, comm, say, layout)
    q0, T0, steps, methods = shooting.q0, shooting.T0, shooting.steps, s.methods

    def newton_monitor(it, rn, T):
        say(f"  Newton {it:2d}: |R|_inf = {rn:.3e} rad, T = {T:.9f} tau")

    say(f"fila orbit: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g}; guess T = {T0:.6f} tau, "
        + (f"steps chosen for a relative accuracy {s.accuracy:g} (order {s.map_order}, from {steps} per period)"
           if s.chosen else f"{steps} steps per period (order {s.map_order})")
        + (f" in {shooting.segments} segments" if shooting.segments > 1 else ""))
    t0 = time.perf_counter()
    resolution = None
    if s.chosen:
        def level_monitor(level, result):
            say(f"  level {level.steps} steps: T = {level.point.T:.10f} tau, mean bending energy "
                f"{level.energy:.10g} K_B/L" + (f"; error estimates {result.period_error:.2e} tau, "
                                                f"{result.energy_error:.2e} K_B/L" if result else ""))
        first = (lambda problem, point: shooting.spectrum(problem, point, methods[0])) if methods else None
        resolution = resolve_orbit(shooting.problem_at, q0, T0, steps, s.accuracy, s.max_steps, spectrum=first,
                                   level_monitor=level_monitor, max_it=s.max_it, monitor=newton_monitor)
        level = resolution.level
        problem, point, info, states, energy = level.problem, level.point, level.info, level.states, level.energy
    else:
        problem = shooting.problem_at(steps)
        point, info = solve_orbit(problem, q0, T0, max_it=s.max_it, monitor=newton_monitor)
        states, energy = problem.one_period(problem.filament(), point)
    wall = time.perf_counter() - t0
    if info.get("period_divided_by", 1) > 1:
        say(f"fila orbit: the orbit first converged was traversed {info['period_divided_by']} times over the "
            f"period guessed: solved again over its own period")
    summary = _summary(shooting, problem, point, info, energy, wall, resolution)
    data = {"q": point.q, "orbit_q": states}
    if problem.segments > 1:
        data["stations"] = point.stations
    _refuse_trivial(problem, states, shooting.accuracy.orbit().atol, energy)
    _add_multipliers(shooting, problem, point, resolution, summary, data, say)
    _refuse_missing_unit(summary)
    if shooting.layout is not None:
        _add_locking(problem, point, states, summary, data, say)
    return OrbitResult(params=params, q=point.q, T=point.T, tau=problem.tau, states=states, summary=summary,
                       data=data, layout=shooting.layout)


def _refuse_trivial(problem, states, target, energy):
    """SolveFailure for a converged 'orbit' that is a steady state (states.orbit.steady_collapse)."""
    why = steady_collapse(excursion(problem.filament(), states), target)
    if why:
        raise SolveFailure(f"orbit: {why}, mean bending energy {energy:.2g} K_B/L: start from a guess farther "
                           "from the steady state (a later IVP frame, or a point of the branch farther from its "
                           "Hopf point)")


def _add_locking(problem, point, states, summary, data, say):
    """An array's phase locking into its summary: each filament's lag on filament 0 and mean bending energy,
    and among the multipliers computed those of the relative phases (their vectors' share in the
    filaments' relative time shifts over PHASE_SHARE), with the locking strength -ln|mu| / T of each."""
    fil = problem.filament()
    lags, mirrored = phase_lags(fil, states)
    summary["phase_lags"], summary["mirrored"] = [float(x) for x in lags], [bool(x) for x in mirrored]
    summary["mean_bending_energy_per_filament"] = [float(e) for e in
                                                   np.mean([fil.curvature_energy(x) for x in states[:-1]], axis=0)]
    summary["array"] = {"count": fil.M, "bases": [list(b) for b in problem.layout.bases],
                        "angles": list(problem.layout.angles), "cutoff": problem.layout.cutoff}
    summary["units"].update(phase_lags="periods (filament m's lead on filament 0, on its path reflected y -> -y "
                                       "where mirrored)", locking_strength="1/tau",
                            array="a (bases), rad (angles), a (cutoff)")
    if "floquet_vectors" in data:
        mu = _complex(summary["floquet_multipliers"])
        shares = phase_shares(fil, point.q, data["floquet_vectors"].T)
        phase = [k for k, share in enumerate(shares) if share > PHASE_SHARE]
        summary["phase_shares"] = [float(x) for x in shares]
        summary["phase_multipliers"] = _pairs(mu[phase])
        summary["locking_strength"] = [float(-np.log(abs(mu[k])) / point.T) for k in phase]
    say("  phase lags (periods): " + ", ".join(f"{x:.6f}" + (" (mirrored)" if r else "")
                                               for x, r in zip(lags, mirrored))
        + ("; relative-phase multipliers " + ", ".join(f"{complex(*z):.6f}" for z in summary["phase_multipliers"])
           + " (locking strength " + ", ".join(f"{x:.4g}" for x in summary["locking_strength"]) + " /tau)"
           if summary.get("phase_multipliers") else ""))


def _refuse_missing_unit(summary):
    """SolveFailure where the orbit's symmetries promise unit multipliers and none is near 1, though the
    multipliers computed (the largest) reach inside the unit circle, past where they would lie."""
    moduli = [abs(complex(*z)) for z in summary.get("floquet_multipliers", [])]
    if (summary.get("unit_multipliers") and moduli and min(moduli) < 1 - UNIT_MISS
            and summary["trivial_multiplier_error"] > UNIT_MISS):
        raise SolveFailure(f"orbit: no Floquet multiplier is within {UNIT_MISS:g} of 1 (the nearest "
                           f"{summary['trivial_multiplier_error']:.2g} away), where the orbit's symmetries put "
                           f"{summary['unit_multipliers']}: it is not the periodic orbit it seems (more "
                           "-orbit_steps, or another guess)")


def _summary(shooting, problem, point, info, energy, wall, resolution):
    """The orbit's summary record, without its multipliers (units in summary["units"])."""
    p, s, T = shooting.params, shooting.settings, point.T
    summary = {"command": "orbit", "converged": True, "residual": info["residual"],
               "relative_residual": info["relative_residual"], "period": T, "frequency": 1 / T,
               "mean_bending_energy": energy, "newton_iterations": info["iterations"],
               "time_maps": info["time_maps"], "orbit_wall_s": wall, "tau": problem.tau,
               "steps": problem.steps, "segments": problem.segments, "map_order": problem.order,
               "derivatives": problem.derivatives, "resolution": "accuracy" if s.chosen else "fixed",
               "symmetry": s.symmetry, "period_divided_by": info.get("period_divided_by", 1),
               "solved_in": "planar model (off-plane block of the 3D linearisation)" if shooting.split else
               ("planar model" if p.planar else "3D model"),
               "params": p.as_dict(), "versions": versions(),
               "units": {"period": "tau", "frequency": "1/tau", "residual": "rad", "floquet_exponents": "1/tau",
                         "mean_bending_energy": "K_B/L", "orbit_wall_s": "s"}}
    if resolution is not None:
        summary.update(accuracy_target=s.accuracy, period_error_estimate=resolution.period_error,
                       mean_bending_energy_error_estimate=resolution.energy_error,
                       estimates_asymptotic=resolution.asymptotic, period_extrapolated=resolution.period_extrapolated(),
                       levels=[{"steps": lv.steps, "period": lv.point.T, "mean_bending_energy": lv.energy,
                                "newton_iterations": lv.info["iterations"]} for lv in resolution.levels])
        summary["units"].update(period_error_estimate="tau", period_extrapolated="tau",
                                mean_bending_energy_error_estimate="K_B/L", multiplier_error_estimate="-")
    return summary


def _add_multipliers(shooting, problem, point, resolution, summary, data, say):
    """The multipliers by each method asked into the summary and the stored data: the first method's with
    their exponents, blocks, the unit ones (the symmetries') and the stability of the rest."""
    # the model's own problem at the finest level: the 3D one for a planar split (its symmetries, unit multipliers)
    model = shooting.problem_at(problem.steps, shooting.params) if shooting.split else problem
    fil, q, T = model.filament(), point.q, point.T
    for i, method in enumerate(shooting.settings.methods):
        if i == 0 and resolution is not None:
            mu, V, finfo = resolution.level.spectrum
            summary["multiplier_error_estimate"] = [float(e) for e in resolution.multiplier_errors]
            summary["multiplier_relative_error_estimate"] = [float(e) for e in
                                                             resolution.multiplier_relative_errors()]
            summary["multiplier_roundoff_floor"] = [float(e) for e in resolution.multiplier_floors]
            summary["multipliers_roundoff_limited"] = [
                int(k) for k in np.flatnonzero(resolution.roundoff_limited(shooting.settings.accuracy))]
            summary["multiplier_blocks"] = [str(b) for b in finfo["blocks"]]
            summary["multipliers_resolved"] = resolution.multipliers_resolved
        else:
            mu, V, finfo = shooting.spectrum(problem, point, method)
        key = "floquet_multipliers" if i == 0 else "dense_floquet_multipliers"
        summary[key] = _pairs(mu)
        summary[f"floquet_{method}_wall_s"] = finfo["wall_s"]
        data[key] = np.array(summary[key])
        if key == "floquet_multipliers":
            summary["floquet_exponents"] = _pairs(exponents(mu, T))
            if shooting.settings.symmetry == "mirror":
                summary["half_period_multipliers"] = _pairs(finfo["half_period_multipliers"])
            if shooting.settings.symmetry == "wave":
                summary["multiplier_blocks"] = [str(b) for b in finfo["blocks"]]
                summary["block_multipliers"] = {str(p): _pairs(mu_p) for p, mu_p in
                                                sorted(finfo["block_multipliers"].items())}
            if shooting.split:
                for block in ("in_plane", "off_plane"):
                    summary[f"{block}_multipliers"] = _pairs(finfo[block])
            trivial, nontrivial = split_trivial(mu, model.trivial_count(fil, q),
                                                trivial_indices(mu, V, model.symmetry_directions(fil, q)))
            summary["unit_multipliers"] = len(trivial)
            summary["unit_multiplier_errors"] = [float(abs(z - 1)) for z in trivial]
            summary["trivial_multiplier_error"] = float(min(abs(z - 1) for z in mu))
            summary["stable"] = bool(all(abs(z) < 1 for z in nontrivial))
            data["floquet_vectors"] = V.T
        say(f"  Floquet ({method}, {finfo['wall_s']:.1f} s): " + ", ".join(f"{z.real:+.6f}{z.imag:+.6f}i"
                                                                           for z in mu))


def converged_line(result):
    """The one line that reports a converged orbit."""
    s = result.summary
    return (f"fila orbit: converged, T = {s['period']:.9f} tau, |R| = {s['residual']:.2e} rad (relative "
            f"{s['relative_residual']:.1e}), {s['orbit_wall_s']:.1f} s" +
            (f"; period error estimate {s['period_error_estimate']:.1e} tau" if "period_error_estimate" in s else "") +
            (f"; {s['unit_multipliers']} unit multiplier(s), {'stable' if s['stable'] else 'unstable'}"
             if "stable" in s else "") +
            (_multipliers_text(s) if "multipliers_resolved" in s else ""))


def _multipliers_text(s):
    """How well the multipliers are known: within the target, but for those limited by round-off."""
    within = f", multipliers estimated within {s['accuracy_target']:g} (relative to max(1, |mu|))"
    limited = s["multipliers_roundoff_limited"]
    if not limited:
        return within
    floor = max(s["multiplier_roundoff_floor"][k] for k in limited)
    return f"{within} but {len(limited)} limited by round-off to +-{floor:.1e}"


def _pairs(z):
    return [[float(x.real), float(x.imag)] for x in z]


def _complex(pairs):
    pairs = np.asarray(pairs, dtype=float).reshape(-1, 2)
    return pairs[:, 0] + 1j * pairs[:, 1]
