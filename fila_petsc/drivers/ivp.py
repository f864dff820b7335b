"""An initial-value problem in one call: the run of `fila ivp`, and the start that `fila sweep` shares.

    trajectory = integrate(FilamentParams(f=40), IVPSettings(t_final=5))
    trajectory.t, trajectory.tip, trajectory.summary["tip_final"]

Frames every `output_dt` are held in memory (a Trajectory) and, when a writer is given
(io.hdf5.TrajectoryWriter), written as they are made with the integrator's checkpoint after each, so
that a stopped run resumes from its file bit for bit."""
import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..integrate.bdf import ORDERS, BDFIntegrator, StepFailure
from ..integrate.forcing import perturbation_forces
from ..io.hdf5 import read_array_layout, read_attrs, read_state, read_trajectory, versions
from ..model.array import ArrayLayout, FilamentArray, Share
from ..model.filament import Filament
from ..model.mobility import mobility_product, pair_rows
from ..model.params import FilamentParams
from ..model.tau import relaxation_time
from ..petsc_env import petsc
from ..problems.steady import SteadyProblem
from ..solvers.newton import SolveFailure
from ..states.resolution import error_estimate
from ..states.steady import steady_from_rest
from . import check_choices

INITS = ("upright", "arc", "steady", "file")
# start steps of a higher-order trajectory: a start's fast transients decay under the extrapolated
# backward Euler (strongly damping) before the formula takes over (docs/numerics.md)
IVP_START_STEPS = 10
# the BDF order of `fila ivp -accuracy`, as the orbits' (drivers/orbit.py CHOSEN_ORDER): BDF5 is 5-8 times
# faster than scipy's best at equal error on the tip after 1 tau (docs/benchmarks.md)
ACCURACY_ORDER = 5
# the most halvings of the first level's step, and the most levels whose steps fail (each halved too):
# past 2^8 steps per perturbation window an error that still does not fall is the amplification of an
# unstable or chaotic trajectory, not the steps'
ACCURACY_HALVINGS = 8
GRID = 1e-9            # relative: times that are whole multiples of a step to within this are on its grid


def ivp_integrator(fil, dt, order, start_steps=IVP_START_STEPS, **solver):
    """The integrator of `fila ivp -ivp_order order`: BDF2 with its one backward-Euler step, or above
    order 2 with start_steps extrapolated backward-Euler steps (None: the fewest, order - 1)."""
    return BDFIntegrator(fil, dt, order, start_steps=start_steps if order > 2 else None, **solver)


def initial_state(fil, init="upright", init_file=""):
    """The IVP's first state: the last frame of `init_file` if given, else the upright state, the rest arc
    or the steady state (SNES, continued from the rest arc), as `init` says (one of INITS). An array's
    filaments each start from it (its steady state: each filament's own, alone)."""
    if isinstance(fil, FilamentArray):
        return np.stack([initial_state(fil.single, init, init_file)] * fil.M)
    if init_file:
        return fil.canonical(read_state(init_file, fil.p.N))
    if init == "arc":
        return fil.arc()
    if init == "steady":
        return steady_from_rest(SteadyProblem(fil.p))[0]
    return fil.upright()


@dataclass(frozen=True)
class IVPSettings:
    """The -ivp_* options of `fila ivp -help`: times in tau (t_final, the fixed step dt, output_dt between
    stored frames), the BDF order, each step's Broyden tolerance (a, rad) and iterations, the start
    (init, init_file) and its perturbation forces (seed, r.m.s. perturb in K_B/L^2 over perturb_time)."""
    t_final: float = 30.0
    dt: float = 1e-3
    output_dt: float = 0.05
    order: int = 2
    tol: float = 1e-10
    maxit: int = 50
    seed: int = 1
    perturb: float = 0.1
    perturb_time: float = 0.01
    init: str = "upright"
    init_file: str = ""

    def __post_init__(self):
        check_choices(self, init=INITS, order=ORDERS)
        if self.init == "file" and not self.init_file:
            raise ValueError("IVPSettings.init = 'file' needs init_file")


@dataclass
class Trajectory:
    """An IVP's frames held in memory (those of this run: a resumed run's earlier ones are in its file):
    t (tau), q ((n, N, 4) quaternions), centres (n, N, 3) and tip (n, 3)
    in a, curvature_energy (K_B/L), and the run's `summary` (what `fila ivp -summary` writes; with
    stopped=True the run was stopped before t_final). An array's (its `layout` an ArrayLayout) carry a
    filament axis after the frame index."""
    params: object
    tau: float
    t: np.ndarray
    q: np.ndarray
    centres: np.ndarray = field(repr=False)
    tip: np.ndarray = field(repr=False)
    curvature_energy: np.ndarray = field(repr=False)
    summary: dict = field(default=None, repr=False)
    stopped: bool = False
    layout: object = None

    @classmethod
    def load(cls, path):
        """The Trajectory a trajectory file holds (fila ivp, a sweep's point, fila bisect): all its
        frames; `stopped` where the file is not complete."""
        attrs = read_attrs(path)
        params, frames = read_trajectory(path, ("t", "q", "centres", "tip", "curvature_energy"))
        summary = json.loads(attrs["summary"]) if isinstance(attrs.get("summary"), str) else None
        array = read_array_layout(path)
        return cls(params=FilamentParams(**params), tau=float(attrs["tau"]), summary=summary,
                   stopped=not attrs.get("complete", True), layout=None if array is None else ArrayLayout(*array),
                   **frames)


class RankShare(Share):
    """An array's filaments split over the ranks of `comm` as PETSc lays out a Vec of M entries (blocks
    in rank order, nearly equal): each rank factorises and steps its block `own`, the lab centres and
    loads are gathered from every rank, and the pairs of each coupled mobility product are split between
    the ranks (rows balanced by work; model.mobility.pair_rows) and their parts summed: for every
    particle (`product`: the same bits on every rank, summed in rank order) or for each rank's own
    (`own_product`: a reduce-scatter). The products equal one rank's to round-off; everything else is
    the same arithmetic for any number of ranks."""

    def __init__(self, params, layout, comm):
        super().__init__(params, layout)
        PETSc = petsc()
        counter = PETSc.Vec().createMPI((PETSc.DECIDE, layout.M), comm=comm)
        edges = [int(e) for e in counter.getOwnershipRanges()]
        counter.destroy()
        self.comm, self.edges, self.distributed = comm, edges, True
        self.own = range(edges[comm.Get_rank()], edges[comm.Get_rank() + 1])
        self.filaments = np.diff(edges)            # each rank's count

    def _part(self, X, g):
        edges, rank = pair_rows(len(X), self.comm.Get_size()), self.comm.Get_rank()
        p = self.p
        return mobility_product(X, g, p.a, p.eta, p.mobility, rows=(edges[rank], edges[rank + 1]),
                                wall_check=False, coupled=self.coupled)

    def product(self, X, g):
        part = self._part(X, g)
        parts = np.empty((self.comm.Get_size(), part.size))
        self.comm.Allgather(part, parts)
        return np.sum(parts, axis=0)

    def own_product(self, X, g):
        part, per = self._part(X, g), 6 * self.p.N
        rows = np.empty(len(self.own) * per)
        self.comm.Reduce_scatter(part, rows, recvcounts=[int(c) * per for c in self.filaments])
        return rows

    def gather(self, part):
        part = np.ascontiguousarray(part)
        per = int(np.prod(part.shape[1:]))
        out = np.empty((int(self.edges[-1]),) + part.shape[1:], dtype=part.dtype)
        counts = [int(c) * per for c in self.filaments]
        self.comm.Allgatherv(part, [out, counts])
        return out

    def total(self, parts):
        return float(np.sum(self.gather(np.asarray(parts, dtype=float))))

    def largest(self, value):
        return max(self.comm.allgather(value))


def run_summary(params, settings, fil, integ, tau, wall, layout=None):
    """What `fila ivp -summary` writes of a run that ended with the integrator `integ`."""
    summary = {
        "command": "ivp", "tau": tau, "t_final": integ.t / tau, "tip_final": fil.tip(integ.q).tolist(),
        "steps": integ.n, "wall_s": wall, "dt": settings.dt, "order": settings.order,
        "broyden_iterations": integ.total_iters, "jacobians": integ.jacobians,
        "lte_max_rad": integ.lte_max, "lte_sum_rad": integ.lte_sum,
        "curvature_energy_final": np.asarray(fil.curvature_energy(integ.q)).tolist(),
        "params": params.as_dict(), "versions": versions(),
        "units": {"tau": "code time", "t_final": "tau", "tip_final": "a", "dt": "tau", "wall_s": "s",
                  "lte": "rad (order 2: per-step local error estimate of the orientations; order 4: the "
                         "extrapolation's correction to the finest level, an estimate of that level's error)",
                  "curvature_energy_final": "K_B/L"},
    }
    if layout is not None:
        summary["layout"] = {"bases": [list(b) for b in layout.bases], "angles": list(layout.angles),
                             "cutoff": None if np.isinf(layout.cutoff) else layout.cutoff}
        summary["units"]["layout"] = ("bases in a on the wall, angles in rad about its normal, cutoff in a "
                                      "(null: every pair coupled)")
    return summary


def integrate(params, settings=IVPSettings(), q0=None, writer=None, checkpoint=None, stop=None, log=None,
              layout=None, comm=None):
    """Integrate the model `params` from q0 (default the start settings.init names) to settings.t_final, or
    from the integrator state `checkpoint` of a stopped run; every output_dt a frame is held and passed to
    `writer` (its append, with the checkpoint). `stop()` is asked after each step: a stopped run saves its
    checkpoint and returns with stopped=True. `log(line)` receives the progress lines. Raises StepFailure
    when a step does not converge. With an ArrayLayout of M >= 2 filaments, the array's IVP: q (frames,
    M, N, 4), each filament perturbed by its own forces, tips (frames, M, 3) (a writer made with the
    layout); with `comm`, its ranks share the array (RankShare: each steps a block of its filaments, the
    pairs of every mobility product split between them; each holds the result; the writer and stop()
    are the caller's, on each rank alike)."""
    say = log or (lambda line: None)
    array = layout is not None and layout.M > 1
    share = RankShare(params, layout, comm) if array and comm is not None and comm.Get_size() > 1 else None
    fil = FilamentArray(params, layout, share=share) if array else Filament(params)
    tau = relaxation_time(params)
    s = settings
    nsteps = int(round(s.t_final / s.dt))
    every = max(1, int(round(s.output_dt / s.dt)))
    forces = perturbation_forces(params, s.seed, s.perturb, layout.M if array else None)
    t_pert = s.perturb_time * tau
    integ = ivp_integrator(fil, s.dt * tau, s.order, tol=s.tol, maxit=s.maxit)
    frames = {name: [] for name in ("t", "q", "centres", "tip", "curvature_energy")}

    # the ranks of a share gather the state for rank 0's writer together (each holds a part of it)
    checkpoints = writer is not None if share is None else comm.bcast(writer is not None, root=0)

    def checkpoint_state():
        """The integrator's state for the writer, or None where no rank writes."""
        return integ.state() if checkpoints else None

    def record():
        tip, energy = fil.tip(integ.q), fil.curvature_energy(integ.q)
        for name, value in (("t", integ.t / tau), ("q", integ.q), ("centres", integ.Y), ("tip", tip),
                            ("curvature_energy", energy)):
            frames[name].append(value)
        state = checkpoint_state()
        if writer is not None:
            writer.append(integ.t / tau, integ.n, integ.q, integ.Y, tip, energy, state)

    if checkpoint is not None:
        integ.restore(checkpoint)
    else:
        integ.start(initial_state(fil, s.init, s.init_file) if q0 is None else fil.canonical(q0))
        record()
    wall0 = time.perf_counter()
    progress = max(1, nsteps // 20)
    stopped = False
    while integ.n < nsteps:
        integ.step(forces if integ.t < t_pert else None)
        if integ.n % every == 0 or integ.n == nsteps:
            record()
        if integ.n % progress == 0 or integ.n == nsteps:
            tp = fil.tip(integ.q) if not array else fil.tip(integ.q)[0]
            say(f"  step {integ.n:>7d}/{nsteps}  t = {integ.t / tau:8.3f} tau  tip = ({tp[0]:7.3f}, {tp[1]:7.3f}, "
                f"{tp[2]:7.3f}) a  Broyden its = {integ.iters:2d}  LTE = {integ.lte:.1e} rad")
        if stop is not None and stop():
            if integ.n % every:                           # no off-grid frame: only the state
                state = checkpoint_state()
                if writer is not None:
                    writer.save_checkpoint(state)
            stopped = True
            break
    wall = time.perf_counter() - wall0
    summary = run_summary(params, s, fil, integ, tau, wall, layout if array else None)
    lead = (layout.M,) if array else ()
    empty = {"t": (), "q": (0, *lead, params.N, 4), "centres": (0, *lead, params.N, 3), "tip": (0, *lead, 3),
             "curvature_energy": (0, *lead)}
    arrays = {name: np.array(values) if values else np.zeros(empty[name]) for name, values in frames.items()}
    return Trajectory(params=params, tau=tau, summary=summary, stopped=stopped, layout=layout if array else None,
                      **arrays)


def accuracy_first_step(settings):
    """The first level's step (tau) of integrate_to_accuracy: the largest on which every stored frame, the
    end of the perturbation forces and t_final fall (the forces' end restarts the formula: a multistep
    formula across their jump loses its order). ValueError naming the options where none is."""
    s = settings
    times = [s.output_dt] + ([s.perturb_time] if s.perturb > 0 and s.perturb_time > 0 else [])
    dt = min(times)
    for name, value in (("-ivp_output_dt", s.output_dt), ("-ivp_perturb_time", s.perturb_time if len(times) > 1
                                                          else dt), ("-ivp_t_final", s.t_final)):
        if abs(value / dt - round(value / dt)) > GRID * value / dt:
            raise ValueError(f"{name} {value:g} is not a whole multiple of {dt:g} tau: with -accuracy the steps fall "
                             "on every stored frame and on the end of the perturbation forces (-ivp_output_dt, "
                             "-ivp_perturb_time and -ivp_t_final whole multiples of the smallest of the first two)")
    return dt


class _Stopped(Exception):
    """A stop asked during a level of integrate_to_accuracy."""


def _frames_at(fil, tau, q0, settings, dt, forces, tol, stop):
    """The stored frames (t tau, q) of one level: BDF ACCURACY_ORDER at the step dt (tau), started
    again where the forces end; with the integrators' counts and the steps taken. Raises _Stopped where
    stop() says so (asked at every frame)."""
    s = settings
    total, per_frame = int(round(s.t_final / dt)), int(round(s.output_dt / dt))
    forced = int(round(s.perturb_time / dt)) if s.perturb > 0 else 0
    integ = ivp_integrator(fil, dt * tau, ACCURACY_ORDER, tol=tol, maxit=s.maxit)
    integ.start(q0)
    t, q, counts = [0.0], [integ.q], {"broyden_iterations": 0, "jacobians": 0, "lte_max_rad": 0.0}
    for n in range(1, total + 1):
        if n == forced + 1 and forced:        # the forces end: the formula starts again from here
            counts["broyden_iterations"] += integ.total_iters
            counts["jacobians"] += integ.jacobians
            counts["lte_max_rad"] = max(counts["lte_max_rad"], integ.lte_max)
            integ.start(integ.q, integ.t)
        integ.step(forces if n <= forced else None)
        if n % per_frame == 0:
            t.append(n * dt)
            q.append(integ.q)
            if stop():
                raise _Stopped
    counts["broyden_iterations"] += integ.total_iters
    counts["jacobians"] += integ.jacobians
    counts["lte_max_rad"] = max(counts["lte_max_rad"], integ.lte_max)
    return np.array(t), np.array(q), counts, total


def integrate_to_accuracy(params, settings=IVPSettings(), accuracy=1e-6, q0=None, log=None, stop=None):
    """The IVP of `params` as `settings` say (their dt and order aside) with its steps chosen: BDF of order
    ACCURACY_ORDER at the step accuracy_first_step(settings), halved until the estimated error of the
    stored states (the largest orientation error of any frame, rad) is at most `accuracy`; the finest
    level's Trajectory, its summary with the estimate and every level. One filament (an array's IVP keeps
    its fixed steps). `stop()` is asked at every frame: a stopped run returns a Trajectory without frames and
    stopped=True (its levels are not resumable). Raises SolveFailure with the estimates reached past
    ACCURACY_HALVINGS halvings."""
    say = log or (lambda line: None)
    s = settings
    fil = Filament(params)
    tau = relaxation_time(params)
    start = initial_state(fil, s.init, s.init_file) if q0 is None else fil.canonical(q0)
    forces = perturbation_forces(params, s.seed, s.perturb)
    tol = min(s.tol, accuracy / 100)          # each step's residual far below the error asked (as the orbits')
    dt, levels, differences, previous = accuracy_first_step(s), [], [], None
    wall0 = time.perf_counter()
    failed = 0              # levels whose steps failed
    while True:
        try:
            t, q, counts, steps = _frames_at(fil, tau, start, s, dt, forces, tol, stop or (lambda: False))
        except _Stopped:
            return Trajectory(params=params, tau=tau, summary={"command": "ivp", "levels": levels}, stopped=True,
                              t=np.zeros(0), q=np.zeros((0, params.N, 4)), centres=np.zeros((0, params.N, 3)),
                              tip=np.zeros((0, 3)), curvature_energy=np.zeros(0))
        except StepFailure as err:
            # a step too long for the model's stiffest motion there: no level, but a sign to shorten it
            say(f"  level dt = {dt:.6g} tau failed ({err}): halved")
            failed += 1
            if failed > ACCURACY_HALVINGS:
                raise SolveFailure(f"ivp: the steps fail down to dt = {dt:.3g} tau, after {ACCURACY_HALVINGS} halvings "
                                   f"of the first ({err})") from None
            levels, differences, previous, dt = [], [], None, dt / 2
            continue
        levels.append({"dt": dt, "steps": steps, **counts})
        if len(levels) > 1:
            differences.append(max(float(np.max(np.abs(fil.difference(a, b)))) for a, b in zip(q, previous)))
            estimate, asymptotic = error_estimate(differences[-1], differences[-2] if len(differences) > 1 else None,
                                                  ACCURACY_ORDER)
            levels[-1].update(difference_rad=differences[-1], error_estimate_rad=estimate)
            say(f"  level dt = {dt:.6g} tau ({steps} steps): the stored states differ from the last level's by "
                f"{differences[-1]:.2e} rad; error estimate {estimate:.2e} rad"
                + ("" if asymptotic else " (not asymptotic: the difference itself)"))
            if estimate <= accuracy:
                break
        else:
            say(f"  level dt = {dt:.6g} tau ({steps} steps)")
        if len(levels) > ACCURACY_HALVINGS:
            raise SolveFailure(f"ivp: the stored states' error estimate is {estimate:.2e} rad at dt = {dt:.3g} tau, "
                               f"after {ACCURACY_HALVINGS} halvings, above -accuracy {accuracy:g}: the trajectory "
                               "amplifies its errors faster than the steps shrink them (ask less accuracy, or a "
                               "shorter -ivp_t_final)")
        previous, dt = q, dt / 2
    wall = time.perf_counter() - wall0
    centres = np.array([fil.positions(x) for x in q])
    tips = np.array([fil.tip(x) for x in q])
    energy = np.array([fil.curvature_energy(x) for x in q])
    summary = {"command": "ivp", "tau": tau, "t_final": float(t[-1]), "tip_final": tips[-1].tolist(),
               "steps": steps, "wall_s": wall, "dt": dt, "order": ACCURACY_ORDER, "resolution": "accuracy",
               "accuracy_target": accuracy, "state_error_estimate": estimate, "estimates_asymptotic": asymptotic,
               "broyden_iterations": levels[-1]["broyden_iterations"], "jacobians": levels[-1]["jacobians"],
               "lte_max_rad": levels[-1]["lte_max_rad"], "levels": levels,
               "curvature_energy_final": float(energy[-1]), "params": params.as_dict(), "versions": versions(),
               "units": {"tau": "code time", "t_final": "tau", "tip_final": "a", "dt": "tau", "wall_s": "s",
                         "state_error_estimate": "rad (the largest orientation error of any stored frame)",
                         "lte": "rad (per-step local error estimate of the orientations)",
                         "curvature_energy_final": "K_B/L"}}
    return Trajectory(params=params, tau=tau, summary=summary, t=t, q=q, centres=centres, tip=tips,
                      curvature_energy=energy)
