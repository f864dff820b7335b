"""A branch of steady states or periodic orbits followed in one parameter, with its located bifurcations,
in one call: the branch of `fila continue`.

    branch = make_branch(FilamentParams(N=10, f=30), BranchSpec("steady", param="f"))
    result = continue_branch(branch, steady_start(branch), stepper_settings("f", 30, 40))
    result.lam, result.points[-1].n_unstable, result.special[0]["type"]

The start is a Start (continuation/arclength.py): a steady state (`steady_start`), an orbit
(`orbit_start`), or a special point of another branch (`special_start`: the orbit born at a Hopf point,
the other branch at a branch point). Points and special points go to a writer as they are found
(io.branch_file.BranchWriter for a file; by default a BranchRecord, in memory)."""
import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np

from ..continuation.arclength import Start, param_scale
from ..continuation.branch import BranchSettings, run_branch
from ..continuation.branches import PeriodicBranch, SteadyBranch
from ..continuation.switching import branch_switch, hopf_orbit
from ..integrate.bdf import ORDERS
from ..io.branch_file import ESTIMATE_KEYS, BranchWriter, read_branch
from ..io.hdf5 import plain, read_attrs
from ..model.geometry import onto_plane
from ..model.params import FilamentParams
from ..problems.periodic import HALVES, SYMMETRIES, PeriodicProblem, excursion, segments_for
from ..problems.point import Point
from ..problems.steady import PARAMS, SPACING, SteadyProblem, param_value
from ..solvers.accuracy import Accuracy
from ..solvers.newton import SolveFailure
from ..states.orbit import segments_needed, solve_orbit, steady_collapse
from ..states.steady import solve_steady, steady_from_rest
from . import check_choices
from .orbit import DERIVATIVES, PLANAR_CHOICES, planar_guess

BRANCHES = ("steady", "periodic")


class StartError(ValueError):
    """A special point that starts no branch of the kind asked; the message says why."""


@dataclass(frozen=True)
class BranchSpec:
    """What is followed (the -cont_* and -orbit_* options of `fila continue -help`): steady states or
    periodic orbits, in the parameter `param` (f, kappa0, beta; an array's also its spacing), solved to
    `accuracy`, with `nev` eigenvalues or multipliers a point; orbits by the time-T map of `orbit_steps`
    steps of BDF `order` over `segments` shooting segments (0: chosen at the start from its growth,
    segments_at_hopf or segments_for_guess, before make_branch), with `derivatives` (tangent |
    differences; `corrector_fd` forward | central for the latter) and `symmetry` (none | mirror);
    planar="auto" solves a branch of planar orbits of the 3D model in the planar model, its off-plane
    multipliers from their block; `layout` an array's (model/array.py: its steady states, or its
    phase-locked orbits with products by differences of the coupled flow)."""
    kind: str = "steady"
    param: str = "f"
    accuracy: float = 1e-10
    nev: int = 6
    orbit_steps: int = 200
    segments: int = 0
    order: int = 2
    derivatives: str = "tangent"
    symmetry: str = "none"
    corrector_fd: str = "forward"
    planar: str = "auto"
    layout: object = None

    def __post_init__(self):
        check_choices(self, kind=BRANCHES, param=PARAMS + (SPACING,), order=ORDERS, derivatives=DERIVATIVES,
                      symmetry=SYMMETRIES, corrector_fd=("forward", "central"), planar=PLANAR_CHOICES)
        if self.array is not None and self.symmetry != "none":
            raise ValueError("an array's branch is followed without a symmetry")
        if self.param == SPACING and self.array is None:
            raise ValueError("BranchSpec.param = 'spacing' is an array's: give a layout of two or more filaments")

    @property
    def array(self):
        """The layout of an array of two or more filaments, else None."""
        return self.layout if self.layout is not None and self.layout.M > 1 else None

    @property
    def products(self):
        """The derivatives the orbits' products take: an array's are differences of its flow (the
        tangent-linear steps are one filament's)."""
        return self.derivatives if self.array is None else "differences"


def start_value(params, spec):
    """The continuation parameter's value at the model `params`: the model's own, or an array's spacing
    [a] (its closest bases)."""
    return param_value(params, spec.array, spec.param)


def make_branch(params, spec, group=None, planar=False):
    """The branch (continuation/branches.py) of `spec` at model parameters `params`; a periodic one shared
    by the ranks of `group` (their segments' integrations split), and with planar=True solved in the planar
    model with the off-plane multipliers from their block."""
    accuracy = Accuracy(spec.accuracy)
    if spec.kind == "steady":
        return SteadyBranch(SteadyProblem(params, spec.param, accuracy, layout=spec.array), nev=spec.nev)

    if spec.segments < 1:
        raise ValueError("BranchSpec.segments = 0 is chosen at the start (segments_at_hopf, segments_for_guess) "
                         "before the branch is made")

    def problem(model):
        return PeriodicProblem(model, spec.param, spec.orbit_steps, accuracy, spec.corrector_fd, spec.segments,
                               derivatives=spec.products, order=spec.order, symmetry=spec.symmetry,
                               comm=group if group is not None and group.Get_size() > 1 else None, layout=spec.array)
    if planar:
        return PeriodicBranch(problem(params.with_(planar=True)), nev=spec.nev, off_plane=problem(params))
    return PeriodicBranch(problem(params), nev=spec.nev)


def solved_planar(params, spec, q0):
    """Whether a periodic branch of the 3D model started from the orbit guess q0 is solved in the planar
    model (planar="auto" and q0 in the (x, z) plane; never for a mirror orbit or an array's)."""
    return spec.planar == "auto" and spec.symmetry != "mirror" and spec.array is None and planar_guess(params, q0)


def segments_at_hopf(special, steps, symmetry="none", least=1):
    """The fewest shooting segments for the orbit born at a Hopf point: its growth over a period is the
    trivial orbit's, exp(max Re lambda T), from the steady eigenvalues stored with the special point."""
    lam = np.asarray(special["eigenvalues"])
    T = 2 * np.pi / abs(lam[np.argmin(np.abs(lam.real))].imag)
    return _segments(float(np.exp(min(np.max(lam.real) * T, 700.0))), steps, symmetry, least)


def segments_for_guess(params, spec, q0, T0, least=1):
    """The fewest shooting segments for the guess's estimated growth over a period."""
    growth = segments_needed(PeriodicProblem(params, spec.param, spec.orbit_steps, derivatives=spec.products,
                                             layout=spec.array), q0, T0)[1]
    return _segments(growth, spec.orbit_steps, spec.symmetry, least)


def _segments(growth, steps, symmetry, least):
    """At least `least` segments (ranks sharing the branch) that divide the steps."""
    halves = HALVES[symmetry]        # mirror: segments of half a period
    m = segments_for(growth ** (1 / halves), steps // halves)
    return m if m >= least else min(d for d in range(least, steps + 1) if steps % (halves * d) == 0)


def steady_start(branch, q0=None):
    """The first point of a steady branch: the steady state near q0, or from the rest arc."""
    problem = branch.problem
    q, _ = solve_steady(problem, q0) if q0 is not None else steady_from_rest(problem)
    return Start(Point(q, None, problem.lam()))


def orbit_start(branch, q0, T0, log=None):
    """The first point of a periodic branch: the orbit from the guess (q0, T0 tau)."""
    if branch.off_plane is not None:
        q0 = onto_plane(q0)
        (log or _quiet)("  the start orbit lies in the (x, z) plane: the branch is solved in the planar model, "
                        "its off-plane multipliers from the 3D linearisation's off-plane block (-orbit_planar false: 3D)")
    problem = branch.problem
    point, _ = solve_orbit(problem, q0, T0)
    fil = problem.filament(point.lam)
    why = steady_collapse(excursion(fil, problem.one_period(fil, point)[0]), problem.accuracy.orbit().atol)
    if why:
        raise SolveFailure(f"the start orbit: {why}: start from a guess farther from the steady state")
    return Start(point)


def special_start(branch, special, family, side=1, rotating=False, log=None):
    """The first point at a special point (a record of a branch of kind `family`): at a branch point of a
    branch of this kind, the other branch through it (leaving along the null vector on `side`, 1 or -1);
    at a Hopf point of a steady branch, for a periodic branch, the orbit born there (rotating: the
    rotating wave of the isotropic case); else the special point's state itself. Raises StartError for a
    special point that starts no branch of this kind, BranchSwitchError where the switch fails."""
    say = log or _quiet
    problem = branch.problem
    sp = special
    if sp["type"] in ("branch point", "symmetry breaking") and family == problem.kind:
        if problem.kind == "periodic" and problem.segments > 1:
            raise NotImplementedError("-orbit_segments > 1 does not yet switch branches at a branch point of "
                                      "orbits: switch with single shooting and continue from its file")
        say(f"  branch point at {problem.param} = {float(sp['lam']):.6f}: leaving along the null vector "
            f"(side {side:+d})")
        return branch_switch(branch, sp, side)
    if problem.kind == "periodic":
        if sp["type"] != "hopf" or family != "steady":
            raise StartError(f"a {sp['type']} of a {family} branch: a periodic branch starts at a Hopf point of a "
                             "steady branch or at a branch point of a periodic one")
        start = hopf_orbit(problem, sp, rotating=rotating)
        T = start.point.T
        say(f"  Hopf at {problem.param} = {start.point.lam:.6f}: omega = {2 * np.pi / T:.6f}/tau, "
            f"T = {T:.6f} tau")
        return start
    return Start(Point(sp["q"], None, float(sp["lam"])))


class BranchRecord:
    """The writer interface of io.branch_file.BranchWriter in memory: the points (Points, as the writer
    gets them: state, parameter, period, spectrum, measures) and special points (dicts: type, parameter,
    the state's q, T and lam_state, spectrum, vector, counts, bracket) as they are found, each also passed
    on to `forward` (a file's writer) when given. A resumed run's record starts from the points it
    resumes; the special points located before it are the file's."""

    def __init__(self, forward=None, resumed=()):
        self.forward, self.resumed = forward, len(resumed)
        self.points, self.special = [dataclasses.replace(p) for p in resumed], []
        self._before = forward.special_count if forward is not None else 0
        self.calls = []        # (method, args) in order: a file written later is the one written as it ran

    @property
    def special_count(self):
        return self._before + len(self.special)

    def add_point(self, point):
        if self.forward is not None:
            self.forward.add_point(point)
        point = dataclasses.replace(point, eigenvalues=np.asarray(point.eigenvalues), measures=dict(point.measures))
        self.calls.append(("add_point", (dataclasses.replace(point),)))
        self.points.append(point)

    def add_special(self, kind, state, lam, values, vector, n_before, n_after, lam_bracket, estimate=None):
        if self.forward is not None:
            self.forward.add_special(kind, state, lam, values, vector, n_before, n_after, lam_bracket, estimate)
        state = dataclasses.replace(state)
        self.calls.append(("add_special", (kind, state, lam, values, vector, n_before, n_after, lam_bracket,
                                           estimate)))
        self.special.append({"q": state.q, "T": state.T, "lam": lam, "lam_state": state.lam,
                             **({"stations": state.stations} if state.stations is not None else {}),
                             **({"trivial": state.trivial} if state.trivial is not None else {}),
                             "type": kind, "eigenvalues": np.asarray(values), "vector": vector,
                             "n_before": n_before, "n_after": n_after, "lam_bracket": list(lam_bracket),
                             "after_point": len(self.points), **(estimate or {})})

    def retype_special(self, k, kind, estimate=None):
        if self.forward is not None:
            self.forward.retype_special(k, kind, estimate)
        self.calls.append(("retype_special", (k, kind, estimate)))
        if k >= self._before:
            sp = self.special[k - self._before]
            for key in [key for key in sp if key.startswith(ESTIMATE_KEYS)]:
                del sp[key]
            sp.update(type=kind, **(estimate or {}))


@dataclass
class Branch:
    """A followed branch: its kind (steady | periodic), parameter, model parameters, points (Points,
    problems/point.py: `lam`, `q`, `T` (tau, None for steady), `eigenvalues` (1/tau or multipliers),
    `n_unstable`, `measures`, ...) and special points (dicts as BranchRecord holds them: `type`, `lam`,
    `lam_bracket`, `n_before`, `n_after`, `q`, `T`, `eigenvalues`, `vector`), why it ended, and what `save`
    needs: tau and the file's branch record `meta`."""
    kind: str
    param: str
    params: object
    points: list = field(repr=False)
    special: list
    end_reason: str
    tau: float = field(repr=False, default=None)
    meta: dict = field(repr=False, default=None)
    record: BranchRecord = field(repr=False, default=None)

    @property
    def lam(self):
        return np.array([p.lam for p in self.points])

    @property
    def T(self):
        return np.array([np.nan if p.T is None else p.T for p in self.points])

    @classmethod
    def load(cls, path):
        """The Branch a branch file holds (a finished one, or a .partial's points so far), its points and
        special points as a run holds them (with the file's per-point records: Newton steps, step length,
        stability), to start another branch from or to read. It is its file: `save` refuses it."""
        meta, params, points, special = read_branch(path)
        attrs = read_attrs(path)
        if meta["branch"] == "steady":           # a steady special point has no period (NaN in the file)
            for sp in special:
                sp["T"] = None
        params = FilamentParams(**{k: plain(v) for k, v in params.items()})
        return cls(kind=meta["branch"], param=meta["param"], params=params, points=points, special=special, end_reason=attrs.get("end_reason"), tau=float(attrs["tau"]), meta=meta,
                   record=BranchRecord(resumed=points))

    def save(self, path, options_text=""):
        """The branch file (docs/hdf5_layout.md) `fila continue` writes for this branch, point for point
        (a branch resumed from a file has that file: it is not written again)."""
        if self.record.resumed:
            raise ValueError("a branch resumed from a file is that file: it holds the points before the resume")
        if os.path.exists(path + ".partial"):       # the writer would resume it
            raise ValueError(f"{path}.partial exists (a run writing there, or stopped): remove it or save elsewhere")
        writer = BranchWriter(path, self.meta, self.params, options_text, self.tau, {})
        try:
            for method, args in self.record.calls:
                getattr(writer, method)(*args)
        except BaseException:
            writer.close()
            raise
        writer.finish(self.end_reason)


def stepper_settings(param, start, end, ds=0.05, ds_min=1e-4, ds_max=0.5, scale=0.0, **rest):
    """The BranchSettings of a branch in `param` from `start` toward `end`: arclength steps (the
    parameter scaled by `scale`, 0: 10 for f, 1 else) and the rest of BranchSettings' fields."""
    return BranchSettings(start=start, end=end, ds=ds, ds_min=ds_min, ds_max=ds_max, lam_scale=param_scale(param, scale),
                          **rest)


def branch_meta(spec, settings, source="", special=-1, hopf_mode="standing"):
    """The branch record a branch file stores (io/branch_file.py): kind, parameter, range, start."""
    meta = {"branch": spec.kind, "param": spec.param, "start": settings.start, "end": settings.end,
            "init_file": source, "special": special, "orbit_steps": spec.orbit_steps, "hopf_mode": hopf_mode}
    if spec.segments > 1:
        meta["orbit_segments"] = spec.segments
    if spec.kind == "periodic" and spec.symmetry != "none":
        meta["orbit_symmetry"] = spec.symmetry     # its multipliers are those of S Phi_{T/2}
    if np.isfinite(settings.bound):                # only when set: NaN is no value to store
        meta["bound"] = settings.bound
    return meta


def continue_branch(branch, start, settings, writer=None, resumed=(), log=None, stop=None, meta=None):
    """Follow `branch` from `start` (a Start) as `settings` (continuation.branch.BranchSettings) say,
    going on after the points `resumed` of a stopped run (their file's writer as `writer`); returns the
    Branch held in memory with its end reason, every point and located special point also passed to
    `writer` (io.branch_file.BranchWriter) as it is found. `log(line)` receives the progress lines;
    `stop()` is asked before each step (a signal, a time limit); `meta` (branch_meta) is what the
    Branch's `save` stores of it."""
    record = BranchRecord(writer, resumed)
    reason = run_branch(branch, start, settings, record, log or _quiet, stop=stop or (lambda: False),
                        resumed=resumed)
    problem = branch.problem
    model = getattr(branch, "off_plane", None) or problem          # a planar-split branch is of the 3D model
    return Branch(kind=problem.kind, param=problem.param, params=model.params, points=record.points,
                  special=record.special, end_reason=reason, tau=problem.tau, meta=meta, record=record)


def _quiet(line):
    pass
