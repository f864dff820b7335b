"""fila from Python (docs/python.md): the solvers as calls that return results held in memory, and any
result file as one object.

    import fila_petsc
    s = fila_petsc.steady({"N": 10, "f": 20, "kappa0": 0.5}, spectrum=True)
    s.q, s.residual, s.eigenvalues
    o = fila_petsc.orbit({"f": 40}, "whirl_ivp.h5", accuracy=1e-8)
    o.T, o.multipliers, o.summary["stable"]
    b = fila_petsc.open("results/study3_steady_k000.h5")
    [(s.type, s.lam) for s in b.special]
    whirl = fila_petsc.continue_branch({"f": 35.275}, 40, start=fila_petsc.load("steady.h5"), special=0,
                                       kind="periodic", rotating=True)

`ivp`, `settle`, `steady`, `orbit`, `continue_branch`, `torus` and `track_edge` call the drivers
(fila_petsc/drivers/) that `fila ivp`, `fila sweep`, `fila steady`, `fila spectrum`, `fila orbit`, `fila
continue`, `fila torus` and `fila bisect` call; `load` reads a file back as the type its call returns,
`open` gives any file one table-like view (states, measures, spectra, special points); `run` runs any
solver command in this process through the command line's own option reading and checks (cli/main.py:
run_in_process) and returns its result file opened.
"""
import contextlib
import dataclasses
import glob
import json
import os
import sys
import tempfile

import numpy as np

from .cli.main import run_in_process
from .drivers import continuation as following
from .drivers import edge as edge_tracking
from .drivers.continuation import Branch, BranchSpec
from .drivers.ivp import IVPSettings, Trajectory, integrate
from .drivers.orbit import (OrbitResult, OrbitSettings, array_guess, guess_from_file, guess_from_trajectory,
                            periodic_orbit)
from .drivers.steady import SpectrumSettings, SteadyResult, SteadySettings, steady_state
from .drivers.sweep import SettleSettings, settle_point
from .drivers.torus import (TorusBranch, TorusSettings, circle_from_orbit, circle_from_torus_point,
                            circle_from_trajectory, follow_torus)
from .io.branch_file import FORMAT as BRANCH, point_attributes, read_branch
from .io.hdf5 import (FORMAT as TRAJECTORY, POINTS_FORMAT, plain, read_array_layout, read_attrs, read_points,
                      read_state, read_trajectory)
from .model.array import ArrayLayout
from .model.locking import parse_phases
from .io.sweep_file import FORMAT as PHASE_MAP, read_map
from .model.params import FilamentParams
from .solvers.newton import SolveFailure  # noqa: F401  what steady, orbit and continue_branch raise


class FilaError(RuntimeError):
    """A command that did not finish: `status` is its exit status (1 failed, 2 bad input, 75 the output is
    held by another job, 143 stopped), the message its last line on stderr."""

    def __init__(self, status, message):
        super().__init__(message)
        self.status = status


@dataclasses.dataclass
class Special:
    """A located bifurcation of a branch: `type` (hopf, fold, branch point, torus, period doubling,
    symmetry breaking: a mirror orbit's S Phi_{T/2} through -1), the
    parameter `lam` (bracket midpoint) and its `lam_bracket`, the period T (NaN for steady branches),
    unstable counts before and after, the state q at the first trial past it with its spectrum, and the
    critical eigenvector."""
    type: str
    lam: float
    lam_bracket: np.ndarray
    T: float
    n_before: int
    n_after: int
    q: np.ndarray
    eigenvalues: np.ndarray
    vector: np.ndarray


@dataclasses.dataclass
class Result:
    """A fila result file read into memory (layouts: docs/hdf5_layout.md).

    kind: trajectory (fila ivp, a sweep point, bisect), points (steady, spectrum, orbit), branch
        (continue) or phase_map (sweep); command: the command that wrote it, where the file says.
    params: the model parameters (of the first point for a points file of several).
    states: (n, N, 4) segment quaternions: the frames, the points, the branch points (a phase map: None).
    measures: {name: array over the n states}: t, tip, centres, curvature_energy (trajectory); lam, T,
        n_unstable, stable, mean_bending_energy, tip (branch); the swept param_* values, converged,
        residual, mean_bending_energy, period (points); every column of a phase map.
    spectra: per state, eigenvalues (1/tau) or Floquet multipliers as complex arrays (empty if none).
    special: the branch's located bifurcations (Special), [] for other kinds.
    param: the continuation parameter of a branch (f, kappa0 or beta), else None.
    summary, attrs: the stored JSON summary ({} if none: branches keep theirs in attrs["meta"]) and the
        file's attributes.
    layout: an array's ArrayLayout (its states and measures then carry a filament axis), else None."""
    path: str
    kind: str
    command: str
    params: dict
    states: np.ndarray
    measures: dict
    spectra: list
    special: list
    param: str
    summary: dict
    attrs: dict
    layout: object = None


def open(path):
    """The result file at `path` (any fila HDF5 output) as a Result."""
    attrs = read_attrs(path)
    fmt = attrs.get("format", "")
    summary = json.loads(attrs["summary"]) if isinstance(attrs.get("summary"), str) else {}
    base = {"path": str(path), "summary": summary, "attrs": attrs, "special": [], "param": None, "spectra": []}
    if fmt == TRAJECTORY:
        params, measures = read_trajectory(path)
        array = read_array_layout(path)
        return Result(kind="trajectory", command=summary.get("command"), params=params, states=measures.pop("q"),
                      measures=measures, layout=None if array is None else ArrayLayout(*array), **base)
    if fmt == POINTS_FORMAT:
        _, points = read_points(path)
        array = read_array_layout(path)
        return Result(kind="points", command=attrs.get("command"), params=points[0]["params"] if points else {},
                      layout=None if array is None else ArrayLayout(*array),
                      states=np.array([p["data"]["q"] for p in points]), measures=_points_measures(points),
                      **{**base, "spectra": [_complex(p["data"].get("floquet_multipliers", p["data"].get(
                          "eigenvalues", np.zeros((0, 2))))) for p in points]})
    if fmt == BRANCH:
        meta, params, points, special = read_branch(path)
        stored = [point_attributes(p) for p in points]       # each point's attributes, as its group holds them
        names = sorted({k for attrs in stored for k in attrs})
        measures = {k: _per_point([attrs.get(k, np.nan) for attrs in stored]) for k in names}
        array = read_array_layout(path)
        return Result(kind="branch", command="continue", params={k: plain(v) for k, v in params.items()},
                      states=np.array([p.q for p in points]), measures=measures,
                      layout=None if array is None else ArrayLayout(*array),
                      **{**base, "param": meta["param"], "spectra": [p.eigenvalues for p in points],
                         "special": [_special(s) for s in special]})
    if fmt == PHASE_MAP:
        data, map_attrs = read_map(path)
        return Result(kind="phase_map", command="sweep", params={}, states=None, measures=data,
                      **{**base, "attrs": map_attrs})
    raise ValueError(f"{path}: not a fila result file (format {fmt!r}; expected {TRAJECTORY}, {POINTS_FORMAT}, "
                     f"{BRANCH} or {PHASE_MAP})")


def load(path):
    """The result a fila file holds, as the type the call that makes it returns: a Trajectory (fila ivp,
    a sweep's point file, fila bisect), an OrbitResult (fila orbit), a Branch (fila continue: start
    another branch from its special points with continue_branch(..., start=branch, special=k)), a
    TorusBranch (fila torus), or a list of SteadyResult (fila steady, fila spectrum; None for a point
    that did not converge). A phase map has no such type: `open` reads it."""
    attrs = read_attrs(path)
    fmt, command = attrs.get("format", ""), attrs.get("command")
    if fmt == TRAJECTORY:
        return Trajectory.load(str(path))
    if fmt == BRANCH:
        return Branch.load(str(path))
    if fmt == POINTS_FORMAT:
        loaders = {"orbit": OrbitResult.load, "torus": TorusBranch.load, "steady": SteadyResult.load_all,
                   "spectrum": SteadyResult.load_all}
        if command in loaders:
            return loaders[command](str(path))
    raise ValueError(f"{path}: no result type for this file (format {fmt!r}, command {command!r}): "
                     "fila_petsc.open reads any fila file")


def model(params):
    """FilamentParams from a FilamentParams or a dict of its fields ({"N": 10, "f": 40})."""
    return params if isinstance(params, FilamentParams) else FilamentParams(**dict(params))


def steady(params, guess=None, init="rest", accuracy=1e-10, spectrum=None, comm=None, layout=None):
    """The steady state of the model `params` (FilamentParams or a dict of its fields) as a SteadyResult.

    guess: a start state ((N, 4) quaternions) or a fila file (its last state); else `init`: "rest"
        (natural continuation in f from the rest arc), "upright" or "arc".
    accuracy: the target |F|_inf (rad/tau).
    spectrum: True or a SpectrumSettings for the rightmost eigenvalues (1/tau) too.
    comm: an mpi4py communicator over which the dense spectrum's columns are spread; every rank of it
        solves and holds the same result (without one, each process solves alone).
    layout: an ArrayLayout (fila_petsc.model.array): the steady state of the array (q (M, N, 4), every
        filament from the start state or guess: one (N, 4) state for all, or (M, N, 4)) and its spectrum.
    Raises fila_petsc.SolveFailure with the solver's reasons when it does not converge."""
    p = model(params)
    if isinstance(guess, (str, os.PathLike)):
        guess = read_state(str(guess), p.N)
    if layout is not None and guess is not None and np.ndim(guess) == 2:      # every filament from one state
        guess = np.stack([guess] * layout.M)
    settings = SpectrumSettings() if spectrum is True else (spectrum or None)
    return steady_state(p, SteadySettings(init=init, accuracy=accuracy), guess, settings,
                        comm if comm is not None and comm.Get_size() > 1 else None, layout=layout)


def ivp(params, q0=None, log=None, layout=None, **settings):
    """The initial-value problem of the model `params` (FilamentParams or a dict of its fields) from q0
    ((N, 4) quaternions; default the start `init` names: upright, arc, steady, or `init_file`), as a
    Trajectory held in memory: t (tau), q, centres and tip (a), curvature_energy (K_B/L) per frame, and the
    `summary` `fila ivp -summary` writes. settings: the fields of IVPSettings (t_final, dt, output_dt in
    tau; order, tol, maxit, seed, perturb, perturb_time, init, init_file), as `fila ivp -help` documents
    their options. `log` receives the progress lines. Raises StepFailure (a RuntimeError) when a step does
    not converge. layout: an ArrayLayout (fila_petsc.model.array) of M filaments coupled through the fluid:
    q0 (M, N, 4), each filament's in its own frame, and the frames' arrays with a filament axis after the
    time axis."""
    return integrate(model(params), IVPSettings(**settings), q0=q0, log=log, layout=layout)


def settle(params, init="upright", init_file="", seed=1, perturb=0.1, perturb_time=0.01, dt_halvings=3,
           dt_tol=0.05, layout=None, start="random", **settings):
    """Which state the IVP of the model `params` (FilamentParams or a dict of its fields) settles into,
    as `fila sweep` finds it for one point: a SettledPoint (`classification.label`, `.confidence`,
    `.periods` in tau; the last window's `frames`; the `summary` a sweep's point file stores).

    init, init_file, seed, perturb (K_B/L^2), perturb_time (tau): the perturbed start, as for `ivp`.
    dt_halvings, dt_tol: a settled periodic state is continued at halved steps until two agree (periods
        to dt_tol), at most dt_halvings times (0: not checked).
    settings: the fields of SettleSettings (dt, t_min, t_max, check, window, sample_dt in tau; the
        tolerances of the settling test; `locking`, an array's thresholds), the -ivp_* and -sweep_* options
        of `fila sweep -help`.
    layout: an ArrayLayout of M >= 2: the array's state, from `start` ("random": one filament's settled
        state at random lags and senses, from `seed`; "upright"), its classification the filaments' state
        and their locking (docs/arrays.md)."""
    return settle_point(model(params), SettleSettings(**settings), init, init_file, seed, perturb, perturb_time,
                        dt_halvings, dt_tol, layout=layout, start=start)


def orbit(params, guess, T=0.0, at_time=None, comm=None, log=None, layout=None, phases=None, mirrored=(),
          **settings):
    """The periodic orbit of the model `params` (FilamentParams or a dict of its fields) and its Floquet
    multipliers, as an OrbitResult (`T` in tau, `multipliers`, `summary` as `fila orbit -summary`
    writes it, `save(path)` for the orbit file).

    guess: a fila file (an IVP trajectory: its last frame, or the frame nearest `at_time` tau, the period by
        recurrence; an orbit; a periodic branch: its point nearest params), a Trajectory (its last frame,
        the period by recurrence), an OrbitResult, or (q, T).
    T: the period guess (tau; 0: from the guess).
    settings: the fields of OrbitSettings (steps, segments, accuracy, order, derivatives, planar, symmetry,
        floquet_method, nev, ...), as `fila orbit -help` documents their options.
    comm: an mpi4py communicator whose ranks share the segments' integrations; every rank holds the result.
    log: a function that receives the progress lines (print, for instance); None: quiet.
    layout: an ArrayLayout (fila_petsc.model.array): the phase-locked orbit of the array, from an array's
        guess (its states (M, N, 4)) or one filament's replicated with the lags `phases` (periods, one per
        filament, filament m leading filament 0 by phases[m]; None: in phase; model/locking.parse_phases
        reads "wave:k"), the filaments numbered in `mirrored` reflected (y -> -y in their frames: the other
        sense of whirling). Its summary adds phase_lags, the relative-phase multipliers and their
        locking_strength (docs/arrays.md). On a ring, symmetry="wave" with wave=k shoots the wave of
        wavenumber k over 1/M' of a period (its guess, with phases None, replicated with those lags) and
        takes its multipliers block by block.
    Raises fila_petsc.SolveFailure with the solver's reasons when it does not converge."""
    p = model(params)
    M = None if layout is None or layout.M == 1 else layout.M
    q0, T0 = orbit_guess(guess, p, T, at_time, M)
    if M is not None:
        if phases is None and settings.get("symmetry") == "wave" and np.ndim(q0) == 2:
            phases = parse_phases(f"wave:{settings.get('wave', 0)}", M)
        q0, T0 = array_guess(p, layout, q0, T0, phases, mirrored)
    return periodic_orbit(p, q0, T0, OrbitSettings(**settings), comm=comm, log=log, layout=layout)


def orbit_guess(guess, params, T=0.0, at_time=None, M=None):
    """(q0, T0 tau) of an orbit guess: a fila file, a Trajectory, an OrbitResult (or anything with q and
    T), or a pair (q, T); T, if given, replaces the guess's period. With M, an array's file of M filaments
    gives its state (M, N, 4) too."""
    if isinstance(guess, (str, os.PathLike)):
        return guess_from_file(str(guess), params, T, at_time, M)
    if isinstance(guess, Trajectory):
        return guess_from_trajectory(guess, T)
    q0, T0 = (guess.q, guess.T) if hasattr(guess, "q") and hasattr(guess, "T") else guess
    return np.asarray(q0), T or T0


def continue_branch(params, end, start=None, kind="steady", param="f", special=None, side=1, rotating=False,
                    ds=0.05, ds_min=1e-4, ds_max=0.5, param_scale=0.0, bound=float("nan"), max_points=200,
                    detect=True, locate_tol=1e-3, log=None, **spec):
    """The branch of steady states (kind="steady") or periodic orbits ("periodic") of the model `params`
    followed in `param` (f, kappa0, beta, or an array's "spacing" [a]: its closest bases, the layout
    given as spec's layout stretched about its centre) from its value at the start toward `end`, with its bifurcations
    located, as a Branch held in memory (`lam`, `T`, `points`, `special`, `end_reason`; `save(path)`
    writes the branch file `fila continue` writes).

    start: None (steady: from the rest arc), a state or fila file to start a steady branch from, an orbit
        guess for a periodic one (a fila file, an OrbitResult or (q, T)), or a Branch whose special point
        number `special` starts this one (a Hopf point of a steady branch: the orbit born there, `rotating`
        for the whirling wave; a branch point: the other branch, leaving on `side`).
    ds, ds_min, ds_max, param_scale, bound, max_points, detect, locate_tol: the stepper's settings, as the
        -cont_* options of `fila continue -help` (param_scale 0: 10 for f and spacing, 1 else).
    spec: the fields of BranchSpec (accuracy, nev, orbit_steps, segments, order, derivatives, symmetry,
        corrector_fd, planar, layout).
    Raises fila_petsc.SolveFailure when the first point does not converge, ValueError for a start that
    cannot begin this branch (a special point of another kind)."""
    p = model(params)
    spec = BranchSpec(kind=kind, param=param, **spec)
    resegment = spec.kind == "periodic" and spec.segments == 0     # chosen at the start, and along the branch
    if isinstance(start, Branch):
        sp = start.special[special]
        if spec.segments == 0:      # at a Hopf point from the steady eigenvalues; a branch point switches in one
            segments = (following.segments_at_hopf(sp, spec.orbit_steps, spec.symmetry)
                        if sp["type"] == "hopf" and start.kind == "steady" else 1)
            spec = dataclasses.replace(spec, segments=segments)
        branch = following.make_branch(p, spec)
        first = following.special_start(branch, sp, start.kind, side, rotating, log)
    elif kind == "steady":
        branch = following.make_branch(p, spec)
        first = following.steady_start(branch, read_state(str(start), p.N) if isinstance(start, (str, os.PathLike))
                                      else start)
    else:
        q0, T0 = orbit_guess(start, p)
        if spec.segments == 0:
            spec = dataclasses.replace(spec, segments=following.segments_for_guess(p, spec, q0, T0))
        branch = following.make_branch(p, spec, planar=following.solved_planar(p, spec, q0))
        first = following.orbit_start(branch, q0, T0, log)
    stepper = dict(ds=ds, ds_min=ds_min, ds_max=ds_max, scale=param_scale, bound=bound, max_points=max_points,
                   nev=spec.nev, detect=detect, locate_tol=locate_tol)
    settings = following.stepper_settings(param, first.point.lam, float(end), resegment=resegment, **stepper)
    meta = following.branch_meta(spec, following.stepper_settings(param, following.start_value(p, spec), float(end),
                                                                  **stepper),
                                special=-1 if special is None else special,
                                hopf_mode="rotating" if rotating else "standing")
    return following.continue_branch(branch, first, settings, log=log, meta=meta)


def torus(params, start, end=float("nan"), comm=None, log=None, iterates=16, f1=0.0, fm=0.0, at_time=-1.0,
          **settings):
    """The quasi-periodic state of the model `params` (FilamentParams or a dict of its fields) as an
    invariant circle of the time-T map with its normal multipliers, and with a finite `end` its branch
    in settings' `param` to there, as a TorusBranch (`rows`: each circle's T and f1, fm in 1/tau, rho,
    radius, Fourier tail, normal moduli; `ended`; `save(path, tau, settings)` for the torus file).

    start: a Trajectory or a trajectory file near the torus (`iterates` iterates of the map from
        `at_time` tau, -1 its last; f1, fm the frequency guesses in 1/tau, 0 from its tip spectrum); an
        OrbitResult or orbit file near its Neimark-Sacker point (the torus grown out of its multiplier
        pair nearest the unit circle: give `end`); a TorusBranch or torus file (from its last circle, the
        first step along the secant of it and the one before).
    settings: the fields of TorusSettings (nodes, steps, order, accuracy, max_it, tail_max, stability,
        param, ds, ds_min, ds_max, param_scale, max_points), as `fila torus -help` documents them.
    comm: an mpi4py communicator whose ranks share the nodes' flows; every rank holds the result.
    Raises ValueError (StartError) for a start that cannot begin a torus, SolveFailure for a first circle that
    does not converge or collapsed onto a periodic orbit or the steady state; a later circle that collapsed
    ends the branch without it (`collapsed` True, `ended` naming it)."""
    p = model(params)
    s = TorusSettings(end=float(end), **settings)
    if isinstance(start, (str, os.PathLike)):
        start = str(start)
        command = read_attrs(start).get("command")
        if command in ("orbit", "torus"):
            points = read_points(start)[1]
            if command == "torus":
                first = circle_from_torus_point(p, s, points, label=start)
            else:
                data = points[0]["data"]
                first = circle_from_orbit(p.with_(**{s.param: float(points[0]["params"][s.param])}), s, data["q"],
                                          float(points[0]["attrs"]["period"]),
                                          json.loads(points[0]["attrs"].get("summary", "{}")),
                                          _complex(data["floquet_multipliers"]), data.get("floquet_vectors"),
                                          label=start, log=log)
        else:
            traj = read_trajectory(start, ("t", "q", "tip"))[1]
            first = circle_from_trajectory(p, s, traj["t"], traj["q"], traj["tip"], iterates, f1, fm, at_time,
                                           label=start, log=log)
    elif isinstance(start, Trajectory):
        first = circle_from_trajectory(p, s, start.t, start.q, start.tip, iterates, f1, fm, at_time,
                                       label="the trajectory", log=log)
    elif isinstance(start, OrbitResult):
        first = circle_from_orbit(start.params, s, start.q, start.T, start.summary, start.multipliers,
                                  start.data.get("floquet_vectors"), label="the orbit", log=log)
    elif isinstance(start, TorusBranch):
        first = circle_from_torus_point(p, s, start.entries, label="the torus branch")
    else:
        raise TypeError(f"torus start {type(start).__name__}: allowed a Trajectory, OrbitResult, TorusBranch or a "
                        "fila file")
    return follow_torus(p.with_(**{s.param: first.lam}), first, s, comm, log=log)


def track_edge(params, a, b, log=None, orbit=True, **settings):
    """The edge trajectory of the model `params` (FilamentParams or a dict of its fields) between the
    states a and b, whose trajectories end in two different attractors, as `fila bisect` tracks it: an
    EdgeTrack held in memory (`t` in tau, `tip`, `q`, `centres` per frame; `ends`, the two attractors'
    classifications; `refinements`, `trials`; `summary`, what `fila bisect -summary` writes) with, where
    the edge trajectory returns closely, its periodic edge state shot from there (`orbit`, an OrbitResult;
    None where it does not return or the shooting fails: the summary says which).

    a, b: (N, 4) quaternions, a fila state file (its last state), or "upright" or "arc".
    orbit: True (the edge orbit with OrbitSettings' defaults, as the command's), an OrbitSettings, or
        False (none sought).
    settings: the fields of EdgeSettings (dt, horizon, window, delta, segment, total: the -ivp_dt and
        -bisect_* options of `fila bisect -help`; sample_dt, tol, maxit, max_apart, halvings).
    log: a function that receives the progress lines (print, for instance); None: quiet.
    Raises attractors.edge.EdgeFailure (a RuntimeError) where both end in one state or a trial between
    them ends in a third."""
    p = model(params)
    track = edge_tracking.track_edge(p, edge_tracking.end_state(p, a), edge_tracking.end_state(p, b),
                                     edge_tracking.EdgeSettings(**settings), log=log)
    if orbit:
        track.orbit = edge_tracking.edge_orbit(p, track.t, track.tip, track.q, track.refinements, track.summary,
                                               OrbitSettings() if orbit is True else orbit, log=log)
    return track


def run(command, options=(), output=None):
    """Run the solver command `fila COMMAND` (steady, spectrum, orbit, continue, ivp, sweep, torus, bisect) in
    this process and return its result file opened (a list of them for several branches or curves of
    `continue`; None when it wrote none, as for -help).

    options: {"fil_f": 40, "quiet": True, "fil_kappa0": [0, 0.5], "options_file": "x.opts"} (names as on
        the command line without the '-'; True is a bare flag, a list a swept v1,v2,...) or the command
        line's own list ["-fil_f", "40", ...].
    output: the -o path; default the options' own -o, else a temporary file, read and removed.
    A failing command (bad option, failed solve) raises FilaError with its message and exit status."""
    argv = _argv(options)
    named = [argv[k + 1] for k in range(len(argv) - 1) if argv[k] == "-o"]
    with tempfile.TemporaryDirectory(prefix="fila-run-") as scratch:
        out = output or (named[-1] if named else os.path.join(scratch, f"{command}.h5"))
        if not named or output:
            argv += ["-o", str(out)]
        status, message = _captured(run_in_process, command, argv)
        if status:
            raise FilaError(status, message or f"fila {command} exited with status {status}")
        if os.path.exists(out):
            return open(out)
        stem = str(out)[:-3] if str(out).endswith(".h5") else str(out)
        return [open(p) for p in sorted(glob.glob(stem + "_[ks][0-9][0-9][0-9].h5"))] or None


def _argv(options):
    if isinstance(options, dict):
        argv = []
        for name, value in options.items():
            name = "-" + name.lstrip("-")
            if value is True:
                argv.append(name)
            elif isinstance(value, (list, tuple, np.ndarray)):      # integers stay integers (-cont_special 0,1)
                argv += [name, ",".join(str(int(v)) if isinstance(v, (int, np.integer)) else repr(float(v))
                                        for v in value)]
            else:
                argv += [name, "false" if value is False else str(value)]
        return argv
    return [str(a) for a in options]


class _Tee:
    """stderr as it is, with the last line kept: the command's own message for FilaError."""

    def __init__(self, stream):
        self.stream, self.last = stream, ""

    def write(self, text):
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if lines:
            self.last = lines[-1]
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()


def _captured(function, *args):
    tee = _Tee(sys.stderr)
    with contextlib.redirect_stderr(tee):
        status = function(*args)
    return status, tee.last


def _complex(pairs):
    pairs = np.asarray(pairs, dtype=float).reshape(-1, 2)
    return pairs[:, 0] + 1j * pairs[:, 1]


def _points_measures(points):
    measures = {f"param_{k}": np.array([p["params"][k] for p in points]) for k in ("f", "kappa0", "beta")}
    for name in sorted({k for p in points for k in p["attrs"] if k != "summary"}):
        measures[name] = np.array([p["attrs"].get(name, np.nan) for p in points])
    return measures


def _per_point(values):
    """An array of the points' values; a list where their shapes differ (the indices of a periodic
    point's trivial multipliers: one or two)."""
    return np.array(values) if len({np.shape(v) for v in values}) == 1 else list(values)


def _special(s):
    return Special(type=s["type"], lam=float(s["lam"]), lam_bracket=np.asarray(s["lam_bracket"]),
                   T=float(s["T"]), n_before=int(s["n_before"]), n_after=int(s["n_after"]), q=s["q"],
                   eigenvalues=s["eigenvalues"], vector=s["vector"])
