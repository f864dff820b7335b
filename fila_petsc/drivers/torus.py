"""A quasi-periodic state as an invariant circle of the time-T map (problems/torus.py), with its normal
multipliers (spectra/torus.py), and its branch followed in one parameter by pseudo-arclength: the torus
of `fila torus`, in one call.

    start = circle_from_trajectory(params, TorusSettings(nodes=7), t, q, tip)
    branch = follow_torus(params, start, TorusSettings(nodes=7, end=139))
    branch.rows[-1]["rho"], branch.ended

The first circle (a CircleStart) comes from iterates of a trajectory near the torus
(`circle_from_trajectory`), from an orbit near its Neimark-Sacker point (`circle_from_orbit`: the torus
grown out of it along the multiplier pair nearest the unit circle), or from a torus branch's point
(`circle_from_torus_point`, the first step along the secant of it and the point before)."""
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..attractors.torus import torus_frequencies
from ..continuation.arclength import Continuation, CorrectorFailure, Start, param_scale
from ..integrate.bdf import ORDERS, StepFailure
from ..io.hdf5 import plain, read_attrs, read_points, versions, write_points
from ..model.filament import Filament
from ..model.params import FilamentParams
from ..model.tau import relaxation_time
from ..problems.steady import PARAMS
from ..problems.torus import TorusProblem
from ..solvers.accuracy import Accuracy
from ..spectra.torus import torus_stability
from ..states.torus import (COLLAPSED, circle_collapse, circle_radius, first_circle, measures, resampled,
                            solve_circle)
from . import check_choices
from .continuation import StartError

FORMAT_COMMAND = "torus"        # the command a torus file names
NEAR_BIFURCATION = 0.05   # ||mu| - 1| of the pair an orbit start grows a torus from (at 126.40: 0.002)
# an unresolved circle's branch is not to be believed: with 15 nodes QP1* at (pi/4, 1) "folded" at
# f = 125.762 as its tail grew from 0.006 to 0.04; with 25 nodes (tail 0.003) it went on
UNRESOLVED = ("the circle at {param} = {lam:.6g} is not resolved (Fourier tail {tail:.2g} above -torus_tail_max): "
              "more -torus_nodes")
UNITS = {"T": "tau", "f1": "1/tau", "f2": "1/tau", "rho": "turns of the second angle over T",
         "radius": "rad (chart distance of the nodes from their mean)", "tip_extent": "a",
         "normal_moduli": "|multiplier| over T, the circle's normal directions (> 1: unstable)",
         "normal_exponents": "1/tau (log|multiplier| / T)", "wall_s": "s"}


@dataclass(frozen=True)
class TorusSettings:
    """The circles and their branch (the -torus_* and -cont_* options of `fila torus -help`): `nodes` (odd,
    >= 5) of `steps` BDF steps of `order` over T, Newton to `accuracy` (rad) in at most `max_it` steps for
    the first circle, a circle resolved while its Fourier tail is below `tail_max`, and its normal
    multipliers (`stability`). With a finite `end`, the branch in `param` to there: arclength steps `ds`
    (first), `ds_min`, `ds_max`, `param_scale` (0: 10 for f, 1 else), at most `max_points`."""
    nodes: int = 15
    steps: int = 100
    order: int = 5
    accuracy: float = 1e-9
    max_it: int = 20
    tail_max: float = 0.02
    stability: bool = True
    param: str = "f"
    end: float = math.nan
    ds: float = 0.05
    ds_min: float = 1e-3
    ds_max: float = 0.3
    param_scale: float = 0.0
    max_points: int = 100

    def __post_init__(self):
        check_choices(self, order=ORDERS, param=PARAMS)
        if self.nodes < 5 or self.nodes % 2 == 0:
            raise ValueError(f"TorusSettings.nodes = {self.nodes}: allowed odd, >= 5")


@dataclass
class CircleStart:
    """Where a branch of circles starts: the first circle (nodes `c` (K, ndof) in the chart about q_ref,
    T, rho at parameter value lam) and where it came from; how the first step leaves it: an orbit's
    birth (direction, the angle's phase vector), or a torus branch's last `step` (the change of the
    unknowns in this chart and of the parameter from the point before, its length and Newton steps)
    for the secant; `kept`, the file's own points when the run appends to it."""
    q_ref: np.ndarray
    c: np.ndarray
    T: float
    rho: float
    lam: float
    origin: str
    birth: tuple = None
    step: tuple = None
    kept: list = field(default_factory=list)


@dataclass
class TorusBranch:
    """The circles found: `rows`, each point's record (param, T, rho, f1, fm_over_f1, radius, Fourier
    tail, Newton steps, the normal multipliers; units in `summary`), `entries`, each point's states for
    the torus file (with a resumed file's own first), why the branch `ended`, the indices where the
    parameter turns, and the `summary` `fila torus -summary` writes. `collapsed`: the branch ended at a
    circle that collapsed onto a periodic orbit or the steady state, refused (not among the points)."""
    rows: list
    entries: list
    ended: str
    turns: list
    summary: dict
    stopped: bool = False
    collapsed: bool = False

    def save(self, path, tau, settings, options_text=""):
        write_torus_file(path, tau, settings, self.entries, options_text, self.summary["start"])

    @classmethod
    def load(cls, path):
        """The TorusBranch a torus file holds: its points' records and circles (a file does not keep why
        its branch ended: `ended` is None), `summary` the file's record (start, param, nodes, steps,
        order, units)."""
        attrs, points = read_points(path)
        if attrs.get("command") != FORMAT_COMMAND:
            raise ValueError(f"{path}: not a torus file (written by fila {attrs.get('command')})")
        summary = json.loads(read_attrs(path)["summary"])
        entries, rows = [], []
        for point in points:
            params = FilamentParams(**{k: plain(v) for k, v in point["params"].items()})
            record = {k: (json.loads(v) if isinstance(v, str) and v.startswith("[") else plain(v))
                      for k, v in point["attrs"].items()}
            entries.append({"params": params, "attrs": point["attrs"], "data": point["data"]})
            rows.append(record)
        return cls(rows=rows, entries=entries, ended=None,
                   turns=turning_points([r[summary["param"]] for r in rows]), summary=summary)


def circle_from_trajectory(params, settings, t, q, tip, iterates=16, f1=0.0, fm=0.0, at_time=-1.0, label="",
                           log=None):
    """The circle through `iterates` iterates of the time-T map read off a trajectory near the torus
    (t tau, q frames, tip positions), from its frame at `at_time` (-1: its last iterates); the
    frequencies f1, fm (1/tau) from its tip spectrum's second half where not given. Raises StartError
    where the spectrum has no second frequency or the iterates do not fit."""
    say = log or (lambda line: None)
    fil, tau = Filament(params), relaxation_time(params)
    if not (f1 and fm):
        later = t >= 0.5 * (t[0] + t[-1])             # the trajectory's second half: past its transient
        spectrum = torus_frequencies(t[later], tip[later])
        if spectrum is None:
            raise StartError("its tip spectrum has no second independent frequency: no torus to start from "
                             "(give -torus_f1 and -torus_fm)")
        f1, fm = f1 or spectrum["f1"], fm or spectrum["fm"]
    start = at_time if at_time >= 0 else t[-1] - (iterates - 1 + 0.5) / f1 * 1.01
    if start < t[0] or start + (iterates - 1) / f1 * 1.01 > t[-1]:
        raise StartError(f"{iterates} iterates of {1 / f1:.4g} tau from t = {start:g} do not fit in its trajectory "
                         f"[{t[0]:g}, {t[-1]:g}] tau (-torus_iterates, -torus_init_time)")
    q_ref, c, T, rho, err = first_circle(fil, tau, t, q, f1, fm, start, iterates, settings.nodes)
    say(f"fila torus: {iterates} iterates of T = {T:.6g} tau from t = {start:.4g} tau of {label}: rho = {rho:.5f}, "
        f"fit to {err:.3f} of the circle (spectrum: f1 = {f1:.5g}, fm = {fm:.5g} /tau)")
    return CircleStart(q_ref, c, T, rho, float(getattr(params, settings.param)),
                       f"{label}, {iterates} iterates from t = {start:.6g} tau")


def circle_from_orbit(params, settings, q, T, summary, multipliers, vectors, label="", log=None):
    """The start of the torus born at a Neimark-Sacker point of an orbit near that point (q, T tau, its
    `fila orbit` summary, Floquet multipliers and vectors): the orbit's circle collapsed onto its state
    (radius 0), left along the circle of its complex multiplier pair nearest the unit circle,
    e(theta) = Re(v e^{i theta}) with rho = arg(mu) / 2 pi (D Phi_T e(theta) = e(theta + arg mu) where
    |mu| = 1), e's angular derivative as the angle's phase vector. The first step grows the amplitude with
    the parameter free. Raises StartError for an orbit that cannot start one."""
    say = log or (lambda line: None)
    if (vectors is None or summary.get("symmetry") != "none" or summary.get("solved_in") != "3D model"
            or params.planar or vectors.shape[1] != params.ndof):
        raise StartError("an orbit of the 3D model with its Floquet vectors, shot over its whole period (fila orbit "
                         "-orbit_symmetry none -orbit_planar false) is needed for a torus's start")
    pair = [j for j in range(len(multipliers)) if multipliers[j].imag > 1e-6]
    if not pair:
        raise StartError(f"no complex Floquet multiplier among the {len(multipliers)} stored: no Neimark-Sacker pair "
                         "to start a torus from (more -eps_nev, an orbit nearer the torus bifurcation)")
    if (summary.get("steps"), summary.get("map_order")) != (settings.steps, settings.order):
        say(f"fila torus: note: the orbit was shot with {summary.get('steps')} steps of order "
            f"{summary.get('map_order')}, the circles' map has {settings.steps} of order {settings.order}: the "
            "torus bifurcation moves by the maps' difference (fila orbit -orbit_steps/-orbit_order to match)")
    j = min(pair, key=lambda j: abs(abs(multipliers[j]) - 1))
    mu = multipliers[j]
    if abs(abs(mu) - 1) > NEAR_BIFURCATION:
        raise StartError(f"its complex multiplier pair nearest the unit circle has |mu| = {abs(mu):.4f}: the orbit is "
                         f"not near a torus bifurcation (allowed within {NEAR_BIFURCATION:g} of 1)")
    fil, K = Filament(params), settings.nodes
    theta = 2 * np.pi * np.arange(K) / K
    e = np.real(vectors[j][None, :] * np.exp(1j * theta)[:, None])
    de = np.real(1j * vectors[j][None, :] * np.exp(1j * theta)[:, None])
    scale = np.max(np.linalg.norm(e, axis=1))
    rho = float(np.angle(mu) / (2 * np.pi))
    say(f"fila torus: from the orbit of {label} (T = {T:.6g} tau) along its multiplier pair {mu.real:+.5f}"
        f"{mu.imag:+.5f}i (|mu| = {abs(mu):.5f}, rho = {rho:.5f})")
    origin = f"{label}, its orbit's Neimark-Sacker pair |mu| = {abs(mu):.6f}, arg {np.degrees(np.angle(mu)):.3f} deg"
    return CircleStart(fil.canonical(q), np.zeros((K, fil.p.ndof)), float(T), rho,
                       float(getattr(params, settings.param)), origin, birth=(e / scale, de / scale))


def previous_unknowns(fil, q_ref, K, point):
    """A torus branch's point as unknowns: its nodes resampled to K, in the chart about q_ref (taken as
    they are in their own chart when it is q_ref's: a chart coordinate beyond pi would not survive the
    round trip through the states); T, rho."""
    c = resampled(point["data"]["nodes"], K)
    if not np.array_equal(point["data"]["q_ref"], q_ref):
        c = fil.difference(np.array([fil.perturb(point["data"]["q_ref"], ck) for ck in c]), q_ref)
    return np.concatenate([c.ravel(), [float(point["attrs"]["T"]), float(point["attrs"]["rho"])]])


def circle_from_torus_point(params, settings, points, label="", back=False):
    """The last of a torus branch's `points` (as a torus file stores them) as the first circle, and, with
    a point before it in the same parameter and a finite settings.end, their secant as the first step
    (reversed with back=True: going back along the branch). A branch started from a trajectory moves the
    parameter alone at first, which fails where the branch runs nearly across it (the whirl's torus at
    (pi/4, 1, 126.52), its radius rising 13 rad per unit f: every step down to ds_min)."""
    fil, K, param = Filament(params), settings.nodes, settings.param
    last = points[-1]
    q_ref, c = last["data"]["q_ref"], resampled(last["data"]["nodes"], K)   # the branch's own chart
    start = CircleStart(q_ref, c, float(last["attrs"]["T"]), float(last["attrs"]["rho"]),
                        float(last["params"][param]), f"{label}, its point {len(points) - 1}")
    lam_prev = float(points[-2]["params"][param]) if len(points) > 1 else start.lam
    if lam_prev != start.lam and not math.isnan(settings.end):       # not a branch in another parameter
        X_prev = previous_unknowns(fil, q_ref, K, points[-2])
        X_last = np.concatenate([c.ravel(), [start.T, start.rho]])
        X_prev[-1] = start.rho - ((start.rho - X_prev[-1] + 0.5) % 1.0 - 0.5)    # rho is stored mod 1
        sign = -1.0 if back else 1.0
        # the step's length in this run's norm: the nodes' part grows as sqrt(K) on a smooth circle
        ds = float(last["attrs"].get("ds", settings.ds)) * math.sqrt(K / len(last["data"]["nodes"]))
        start.step = (sign * (X_last - X_prev), sign * (start.lam - lam_prev), ds, int(last["attrs"].get("newton", 3)))
    return start


def point_record(problem, point, extra, stability):
    """A circle's record: its measures (states/torus.py), radius, `extra` (Newton steps, step length) and,
    with `stability`, its normal multipliers (a failed stability is recorded, the point kept)."""
    m = measures(problem, point)
    m.update(radius=circle_radius(point.c), **extra)
    if stability:
        try:
            st = torus_stability(problem, point)
        except (ArithmeticError, StepFailure, np.linalg.LinAlgError) as err:
            m.update(stability_resolved=False, stability_failed=str(err))
            return m
        normal = ~st["own"]
        if st["resolved"]:
            m.update(unstable=st["unstable"], undecided=st["undecided"])
        m.update(stability_resolved=st["resolved"], leading_normal_modulus=st["leading_normal"],
                 own_modulus_error=st["own_error"], normal_moduli=st["moduli"][normal].tolist(),
                 normal_exponents=st["exponents"][normal].tolist(),
                 leading_normal_multiplier=[float(st["multipliers"][normal][0].real),
                                            float(st["multipliers"][normal][0].imag)])
    return m


def stability_text(r):
    """A point record's stability as its progress line says it."""
    if "stability_resolved" not in r:
        return ""
    if "stability_failed" in r:
        return f", stability not computed ({r['stability_failed']})"
    if not r["stability_resolved"]:
        return (f", stability not resolved (an own |mu| {r['own_modulus_error']:.1g} off the unit circle: more "
                "-torus_nodes)")
    kind = "stable" if r["unstable"] == 0 else f"{r['unstable']} unstable direction(s)"
    return (f", {kind} (leading normal |mu| {r['leading_normal_modulus']:.5f}, own |mu| within "
            f"{r['own_modulus_error']:.0e} of 1" + (f", {r['undecided']} undecided" if r["undecided"] else "") + ")")


def turning_points(lams):
    """Indices k where the parameter turns between points k-1, k, k+1 (a fold of the branch, if its
    circles are resolved there)."""
    d = np.diff(lams)
    return [k + 1 for k in range(len(d) - 1) if d[k] * d[k + 1] < 0]


def follow_torus(params, first, settings, comm=None, log=None, on_point=None, stop=None):
    """The circle of the CircleStart `first` solved (left along its birth direction for an orbit's
    start), and with a finite settings.end its branch to there, as a TorusBranch. The nodes' flows are
    spread over the ranks of `comm` (each rank runs the same solve and holds the result).
    on_point(branch_so_far) is called after each new point (to write the file as it goes); stop() is
    asked between points (every rank alike): a stopped branch returns with stopped=True. A step whose
    circle collapsed onto a periodic orbit or the steady state (states.torus.circle_collapse) ends the
    branch without it, collapsed=True; a first circle that did raises SolveFailure (solve_circle)."""
    say = log or (lambda line: None)
    s = settings
    wall0 = time.perf_counter()
    lam0, param = first.lam, s.param
    p = params.with_(**{param: lam0})
    problem = TorusProblem(p, first.q_ref, s.nodes, param, s.steps, s.order, Accuracy(s.accuracy),
                           comm if comm is not None and comm.Get_size() > 1 else None)
    point = problem.point(np.concatenate([first.c.ravel(), [first.T, first.rho]]), lam0)
    if first.birth is None:
        point, info = solve_circle(problem, point, max_it=s.max_it)
        start = Start(point)
    else:               # the orbit's collapsed circle is no torus: not kept, only left along the pair's circle
        start = Start(point, tangent=np.concatenate([first.birth[0].ravel(), [0.0, 0.0, 0.0]]),
                      phase_vector=first.birth[1])
    branch = TorusBranch(rows=[], entries=list(first.kept), ended="one torus", turns=[], summary={})

    def keep(point, extra, new=True):
        branch.rows.append({param: point.lam, **point_record(problem, point, extra, s.stability)})
        r = branch.rows[-1]
        say(f"fila torus: {param} = {point.lam:.6f}: T = {r['T']:.8f} tau, rho = {r['rho']:.6f} "
            f"(f1 = {r['f1']:.5f}, fm/f1 = {r['fm_over_f1']:.5f}), radius {r['radius']:.3f} rad, "
            f"Fourier tail {r['fourier_tail']:.1e}{stability_text(r)}, {extra.get('newton')} Newton steps, "
            f"{time.perf_counter() - wall0:.0f} s")
        if new:
            branch.entries.append(file_entry(p.with_(**{param: point.lam}), problem, point, r))
            if on_point is not None:
                on_point(branch)

    def unresolved():
        """Why the last point ends the branch for its resolution, or None."""
        r = branch.rows[-1]
        return (UNRESOLVED.format(param=param, lam=r[param], tail=r["fourier_tail"])
                if r["fourier_tail"] > s.tail_max else None)

    if first.birth is None:     # a point appended to its own file is there already
        keep(point, {"newton": info["iterations"]}, new=not first.kept)
    branch.ended = (unresolved() if branch.rows else None) or "one torus"
    if not (branch.rows and unresolved()) and not math.isnan(s.end):
        cont = Continuation(problem, start, s.end - lam0, s.ds, s.ds_min, s.ds_max, param_scale(param, s.param_scale))
        if first.step is not None:      # the file's last step, taken back from the re-solved start
            dX, dlam, ds, newton = first.step
            cont.points = [problem.point(problem.unknowns(point) - dX, point.lam - dlam), point]
            cont.ds = cont.next_ds(ds, newton)
        branch.ended = f"{s.max_points} points"
        while len(branch.rows) < s.max_points:
            if stop is not None and stop():
                branch.stopped, branch.ended = True, "stopped by a signal"
                break
            try:
                point = cont.step()
            except CorrectorFailure as err:
                branch.ended = f"stopped: {err}"
                break
            collapse = circle_collapse(problem, point)
            if collapse:
                remedy = ("an orbit nearer its torus bifurcation, or a larger -cont_ds" if not branch.rows else
                          "the torus ends between the last point and here: a smaller -cont_ds_max approaches its end")
                branch.ended = f"{collapse} at {param} = {point.lam:.6g}: no torus, not stored ({remedy})"
                branch.collapsed = True
                break
            keep(point, {"newton": point.newton, "ds": point.ds})
            if (point.lam - s.end) * (lam0 - s.end) <= 0:
                branch.ended = f"reached -cont_end {s.end:g}"
                break
            if unresolved():
                branch.ended = unresolved()
                break
            rows = branch.rows
            if rows[-1]["radius"] < COLLAPSED * 1e3 and len(rows) > 1 and rows[-1]["radius"] < rows[-2]["radius"]:
                branch.ended = (f"the circle shrinks onto a periodic orbit near {param} = {point.lam:.6g} (its "
                                "torus bifurcation)")
                break
    branch.turns = turning_points([r[param] for r in branch.rows])
    branch.summary = {"command": "torus", "start": first.origin, "points": branch.rows, "param": param,
                      "ended": branch.ended, "turns_between_points": branch.turns, "node_flows": problem.maps,
                      "wall_s": time.perf_counter() - wall0, "params": p.as_dict(), "versions": versions(),
                      "units": UNITS}
    return branch


def file_entry(params, problem, point, record):
    """The torus file's group of one point (write_points)."""
    states = problem.states(point)
    return {"params": params, "attrs": {k: (json.dumps(x) if isinstance(x, list) else x) for k, x in record.items()},
            "data": {"q": states[0], "circle": states, "nodes": point.c, "q_ref": point.q_ref}}


def write_torus_file(path, tau, settings, entries, options_text, origin, identity=None):
    """The torus file (docs/hdf5_layout.md), written atomically: every point's circle, nodes and record;
    identity: the run's fingerprint, which a rerun that would replace the file compares."""
    write_points(path, FORMAT_COMMAND, tau, options_text, entries,
                 {"start": origin, "param": settings.param, "nodes": settings.nodes, "steps": settings.steps,
                  "order": settings.order,
                  "units": {"circle": "unit quaternions (K, N, 4) at the nodes", "nodes": "rad (chart about q_ref)",
                            "T": "tau"}}, identity)
