"""`fila sweep`: which state an initial-value problem settles into, over a grid of (kappa0, beta, f).

An array's sweep (-array_*) classifies each point by its filaments' state and their locking, from random
lags and senses (-sweep_start, drivers/sweep.py), over a grid that may include the array's spacing
(-array_spacing, or a ring's -array_radius, swept like the model options; the map's `spacing` column is
the closest bases' distance); -sweep_starts K runs K seeds (-ivp_seed, +1, ...) at every grid point,
the statistics of what the starts reach.

Swept model options (-fil_kappa0 0:2.356:0.3927 -fil_f 20:300:20) give the grid. Ranks take points
dynamically, the expensive ones (large f) first, by an exclusive claim file; each point runs until it
is settled (attractors/settle.py) or -sweep_t_max, and its last window is written at once to
PATH.points/pNNNNN.h5 (a trajectory file: `fila orbit -orbit_init_file` takes it as a guess). A rerun
skips every finished point; rank 0 rebuilds the phase map PATH from the point files at the end.
"""
import dataclasses
import json
import os
import time

import numpy as np
from mpi4py import MPI

from ..attractors import refine
from ..attractors.array_state import LOCKING, classify_array
from ..attractors.classify import CRITERIA, classify, model_symmetry
from ..attractors.settle import SettleSettings
from ..drivers.sweep import ARRAY_STARTS, settle_point
from ..io.claims import ClaimLost
from ..io.hdf5 import (FileReadError, StateFileError, TrajectoryWriter, read_array_layout, read_attrs,
                       read_trajectory, verified, versions)
from ..io.identity import check, fingerprint
from ..io.storage import WriteFailure, write_json
from ..io.sweep_file import FORMAT as MAP_FORMAT, write_map
from ..model.array import ArrayLayout
from ..model.params import FilamentParams
from .checks import state_file
from .farm import BUSY, Farm, acquire_waiting, raise_held
from .groups import ARRAY_OPTIONS, IVP_OPTIONS, array_layout
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError, model_params
from .signals import STOPPED, stop_request

SWEEPABLE = ("fil_f", "fil_kappa0", "fil_beta", "array_spacing", "array_radius")
LAYOUT_AXES = {"array_spacing": "line, grid", "array_radius": "ring"}   # an array's swept options: their layouts
_IVP = {o.name: o for o in IVP_OPTIONS}
START_OPTIONS = [dataclasses.replace(_IVP["ivp_dt"], default=2e-3)] + [
    _IVP[n] for n in ("ivp_seed", "ivp_perturb", "ivp_perturb_time", "ivp_init", "ivp_init_file", "ivp_tol",
                      "ivp_maxit")]
SETTLE_OPTIONS = [
    Opt("sweep_t_min", float, 10.0, "tau", ">= sweep_window", "no classification before this time"),
    Opt("sweep_t_max", float, 60.0, "tau", ">= sweep_t_min", "time cap: the point is reported unsettled"),
    Opt("sweep_check", float, 2.5, "tau", "> 0", "interval between classifications"),
    Opt("sweep_window", float, 5.0, "tau", "> 0", "length of the classified window (and of the stored frames)"),
    Opt("sweep_sample_dt", float, 2e-3, "tau", ">= ivp_dt", "interval between tip samples"),
    Opt("sweep_min_confidence", float, 0.5, "-", "[0, 1]", "confidence both windows need to count as settled"),
    Opt("sweep_period_tol", float, 0.01, "-", "> 0", "relative change of the period allowed between windows"),
    Opt("sweep_spread_tol", float, 0.02, "-", "> 0", "relative change of the tip spread allowed between windows"),
    Opt("sweep_trend_tol", float, 0.02, "-", "> 0",
        "relative fall between windows of a return at a fraction of the period that means a slow spiral, not yet settled"),
    Opt("sweep_mirror_tol", float, 0.01, "of the spread", "> 0",
        "change of the mirror error allowed between P1 or P2 windows (a fading asymmetry is not yet P2)"),
    Opt("sweep_dt_halvings", int, 3, "-", "[0, 8]",
        "a settled periodic or quasi-periodic state is continued with the time step halved, up to this many times, "
        "until two successive steps settle into the same state (0: not checked; a state of the fixed step "
        "passes for the model's)"),
    Opt("sweep_dt_tol", float, 0.05, "-", "> 0",
        "relative change of the periods allowed between the steps dt and dt/2 for the same state"),
    Opt("sweep_reclassify", bool, False, "-", "true | false",
        "classify the stored last window of every finished point again (new classifier options) for the map"),
    Opt("sweep_refine", int, 0, "levels", "[0, 10]",
        "after the grid, add points where neighbouring labels differ, halving the spacing at each of K levels "
        "(bisection along the grid's lines and across its cells; docs/attractors.md)"),
]
STARTS_OPTION = Opt("sweep_starts", int, 1, "-", ">= 1",
                    "starts at every grid point, seeded -ivp_seed, -ivp_seed + 1, ...: which states they reach and how often "
                    "(not with -sweep_refine)")
ARRAY_SWEEP_OPTIONS = [
    Opt("sweep_start", str, "random", "-", " | ".join(ARRAY_STARTS),
        "an array's start: one filament's settled state at random lags and senses (seeded), or every filament "
        "from -ivp_init perturbed by its own forces", ARRAY_STARTS),
    Opt("sweep_lag_tol", float, LOCKING["lag_tol"], "periods", "(0, 0.5)",
        "lags within this of a named locking (in phase, anti-phase, wave k) are named so, and two windows' lags "
        "within it agree"),
    Opt("sweep_lag_drift", float, LOCKING["lag_drift"], "periods", "> 0",
        "a lag moving by more than this over the window is drifting (not locked yet)"),
]
CLASSIFY_OPTIONS = [Opt(f"classify_{k}", int if isinstance(d, int) else float, d, "see docs/attractors.md", "> 0",
                        f"classifier threshold {k}") for k, d in CRITERIA.items()]
OPTIONS = (MODEL_OPTIONS + ARRAY_OPTIONS + ARRAY_SWEEP_OPTIONS + START_OPTIONS + [STARTS_OPTION] + SETTLE_OPTIONS
           + CLASSIFY_OPTIONS + OUTPUT_OPTIONS)
HELP_GROUPS = [("model (f, kappa0, beta take a:b:step or v1,v2 lists: the grid)", MODEL_OPTIONS),
               ("array of filaments (docs/arrays.md)", ARRAY_OPTIONS + ARRAY_SWEEP_OPTIONS),
               ("start and integrator", START_OPTIONS + [STARTS_OPTION]), ("settling (docs/attractors.md)", SETTLE_OPTIONS),
               ("classifier", CLASSIFY_OPTIONS), ("output", OUTPUT_OPTIONS)]


RESOLVED = {True: 1.0, False: 0.0, None: np.nan}     # the map's dt_resolved column
SOLVER_PREFIXES = ()
INIT_FILE = None
APPENDS = ()


def validate(v, plist):
    if not v["o"]:
        raise OptionError("-o PATH is required: the phase map (point files go to PATH.points/)")
    if os.path.exists(v["o"]):          # rebuilt from the point files at the end: only a map is replaced
        try:
            kind = read_attrs(v["o"]).get("format")
            what = f"format {kind}"
        except FileReadError as err:
            kind, what = None, err.problem
        if kind != MAP_FORMAT:
            raise OptionError(f"-o {v['o']} exists and is not a phase map of fila sweep ({what}): remove it or "
                              "write to another -o")
    if v["ivp_init"] == "file" and not v["ivp_init_file"]:
        raise OptionError("-ivp_init file needs -ivp_init_file PATH")
    if v["ivp_init_file"]:
        state_file("ivp_init_file", v["ivp_init_file"], plist[0].N)
    for name, layouts in LAYOUT_AXES.items():
        if isinstance(v[name], list):
            if v["array_layout"] not in layouts.split(", "):
                raise OptionError(f"-{name} is used by -array_layout {layouts.replace(', ', ' or ')}")
            if not all(x > 0 for x in v[name]):
                raise OptionError(f"-{name} {','.join(f'{x:g}' for x in v[name])}: allowed values > 0 [a]")
    layout = [array_layout(at, plist[0]) for at in layout_points(v)][0]      # each checked
    if layout is None or layout.M < 2:
        for o in ARRAY_SWEEP_OPTIONS:
            if v[o.name] != o.default:
                raise OptionError(f"-{o.name} {v[o.name]} needs an array of two or more filaments (-array_layout)")
    if v["sweep_refine"] and v["sweep_starts"] > 1:
        raise OptionError(f"-sweep_refine {v['sweep_refine']} with -sweep_starts {v['sweep_starts']}: allowed one "
                          "start (the refinement follows one map's labels)")
    if v["sweep_refine"]:
        swept = [k for k in SWEEPABLE if isinstance(v[k], list) and len(v[k]) > 1]
        if not swept:
            raise OptionError(f"-sweep_refine {v['sweep_refine']} needs a grid: sweep at least one of "
                              + ", ".join("-" + k for k in SWEEPABLE) + " over two or more values")
        for k in swept:
            steps = np.diff(v[k])
            if not (np.all(steps > 0) or np.all(steps < 0)):
                raise OptionError(f"-{k} {','.join(f'{x:g}' for x in v[k])}: -sweep_refine needs its values "
                                  "strictly increasing or decreasing (the cells lie between neighbours)")


def layout_points(v):
    """The options of each value of a swept layout option (-array_spacing, -array_radius), in its order;
    [v] where none is swept."""
    name = next((k for k in LAYOUT_AXES if isinstance(v[k], list)), None)
    return [v] if name is None else [{**v, name: x} for x in v[name]]


def settings(v):
    return SettleSettings(dt=v["ivp_dt"], t_min=v["sweep_t_min"], t_max=v["sweep_t_max"], check=v["sweep_check"],
                          window=v["sweep_window"], sample_dt=v["sweep_sample_dt"],
                          min_confidence=v["sweep_min_confidence"], period_tol=v["sweep_period_tol"],
                          spread_tol=v["sweep_spread_tol"], mirror_tol=v["sweep_mirror_tol"],
                          trend_tol=v["sweep_trend_tol"], tol=v["ivp_tol"], maxit=v["ivp_maxit"],
                          criteria={k: v[f"classify_{k}"] for k in CRITERIA},
                          locking={"lag_tol": v["sweep_lag_tol"], "lag_drift": v["sweep_lag_drift"]})


def point_paths(path, n):
    folder = path + ".points"
    return folder, [os.path.join(folder, f"p{k:05d}.h5") for k in range(n)]


def point_row(path, identity, criteria=None):
    """The map row of a finished point file, checking that it was made with this run's settings
    (`identity`); with criteria, its stored window is classified again with them (the classifier
    thresholds then need not match)."""
    exempt = [k for k in identity if k.startswith("classify_")] if criteria is not None else ()
    try:
        attrs = read_attrs(path)
    except FileReadError as err:
        raise StateFileError(f"{path} is unreadable ({err.problem}): remove it and rerun to compute the point again") \
            from None
    check(attrs.get("fingerprint"), identity, path, exempt)
    verified(path)                 # a point kept is the point computed: its bytes through their checksums
    summary = json.loads(attrs["summary"])
    reclassify = criteria is not None and summary["classification"]["label"] != "failed"
    params, trajectory = read_trajectory(path, ("t", "tip") if reclassify else ())
    p = FilamentParams(**params)
    stored = read_array_layout(path)
    layout = None if stored is None else ArrayLayout(*stored)
    if reclassify:
        tips = trajectory["tip"]
        if layout is not None and layout.M > 1:
            c = classify_array(layout, trajectory["t"], tips, p.N * p.dL, criteria, model_symmetry(p),
                               summary["settings"].get("locking"))
        else:
            c = classify(trajectory["t"], tips, p.N * p.dL, criteria, model_symmetry(p))
        summary["classification"] = c.as_dict()
    c = summary["classification"]
    periods = c["periods"] + [np.nan, np.nan]
    return {"kappa0": p.kappa0, "beta": p.beta, "f": p.f, "label": c["label"], "confidence": c["confidence"],
            "period": periods[0], "period2": periods[1], "t_end": summary["t_end"], "settled": summary["settled"],
            "spread": c["features"]["spread"], "wall_s": summary["wall_s"], "steps": summary["steps"],
            "tau": summary["tau"], "dt": summary["dt"], "dt_resolved": RESOLVED[summary.get("time_step_resolved")],
            "seed": summary.get("seed", np.nan), "spacing": np.nan if layout is None else layout.closest_bases(),
            "point_file": path}


def run_point(pt, v, options_text, stop, claim):
    """One point `pt` into its file (drivers/sweep.py: settled, retried at half the step where a step
    fails, its time step checked); returns its summary, or None if stopped."""
    p, layout = pt.params, pt.layout
    point = settle_point(p, settings(v), v["ivp_init"], v["ivp_init_file"], pt.seed, v["ivp_perturb"],
                         v["ivp_perturb_time"], v["sweep_dt_halvings"], v["sweep_dt_tol"],
                         stop=lambda: stop.requested, layout=layout, start=v["sweep_start"])
    if point is None:
        return None
    summary = {**point.summary, "seed": pt.seed}
    meta = {k[4:]: x for k, x in v.items() if k.startswith("ivp_")}
    writer = TrajectoryWriter(pt.path, p, meta, options_text, summary["tau"], pt.identity, fence=claim.verify,
                              layout=layout)
    t, q, tip, centres, energy = (np.array(x) for x in zip(*point.frames))
    writer.extend(t, np.rint(t / summary["dt"]).astype(int), q, centres, tip, energy)
    writer.finish(summary)
    return summary


def time_step_note(summary):
    """What the time-step check of a point found, for its progress line."""
    checks, resolved = summary["time_step_checks"], summary["time_step_resolved"]
    if resolved is None:
        return ""
    if resolved and len(checks) == 2:
        return f" (the same at dt/2 = {checks[-1]['dt']:g} tau)"
    runs = "; ".join(f"{x['label']} at dt = {x['dt']:g}" for x in checks)
    return f" ({runs}: {'resolved' if resolved else 'NOT RESOLVED in the time step'})"


class Point:
    """A point of the map: its parameters, array layout (None: one filament), file, identity, lattice
    coordinates, refinement level and seed."""

    def __init__(self, params, layout, path, identity, coords, level, name, seed):
        self.params, self.layout, self.path, self.identity = params, layout, path, identity
        self.coords, self.level, self.name, self.seed = coords, level, name, seed


def point_layout(values):
    """The array layout of a point's options (one value of each), None for one filament."""
    layout = array_layout(values)
    return layout if layout is not None and layout.M > 1 else None


class Lattice:
    """The swept axes of the grid and the points of its refinement (attractors/refine.py)."""

    def __init__(self, v, folder):
        self.v, self.folder, self.depth = v, folder, v["sweep_refine"]
        # model_params_list's product, in its order, then a swept layout option's values
        lists = ([k for k, x in v.items() if k.startswith("fil_") and isinstance(x, list)]
                 + [k for k in LAYOUT_AXES if isinstance(v[k], list)])
        self.shape_all = [len(v[k]) for k in lists]
        self.axes = [i for i, k in enumerate(lists) if len(v[k]) > 1]
        self.keys = [lists[i] for i in self.axes]
        self.shape = [self.shape_all[i] for i in self.axes]
        # the model options of one point: the one-value lists as their value
        self.fixed = {**v, **{k: v[k][0] for k in lists if len(v[k]) == 1}}

    def coarse(self, plist, paths):
        """The grid's points, -sweep_starts of each: grid point k (its model parameters plist[k // S], its
        layout the S-th of a swept layout option's S values) and start j have the path k * starts + j,
        seeded -ivp_seed + j."""
        out, starts, at = [], self.v["sweep_starts"], layout_points(self.v)
        for n, path in enumerate(paths):
            k, j = divmod(n, starts)
            p, values = plist[k // len(at)], at[k % len(at)]
            index = np.unravel_index(k, self.shape_all) if self.shape_all else ()
            coords = tuple(int(index[i]) * 2 ** self.depth for i in self.axes)
            name = f"point {k}" + (f" start {j}" if starts > 1 else "")
            layout = point_layout(values)
            out.append(Point(p, layout, path, fingerprint(p, values, layout=layout), coords, 0, name,
                             self.v["ivp_seed"] + j))
        return out

    def point(self, coords):
        level = refine.point_level(coords, self.depth)
        own = [c >> (self.depth - level) for c in coords]
        stem = f"r{level}_" + "_".join(map(str, own))
        values = {**self.fixed, **{k: refine.axis_value(self.v[k], c, self.depth) for k, c in zip(self.keys, coords)}}
        p, layout = model_params(values), point_layout(values)
        return Point(p, layout, os.path.join(self.folder, stem + ".h5"), fingerprint(p, values, layout=layout),
                     coords, level, stem, self.v["ivp_seed"])


def compute(world, points, v, options_text, stop, criteria, tally):
    """Compute the points of `points` not yet on disk, shared among the ranks (largest f first), counting
    them and their simulated time in `tally`; returns how many of them another job holds (one more where
    a rank's claim was taken over). Finished files made with other settings are refused first."""
    rank = world.Get_rank()
    order = sorted(range(len(points)), key=lambda k: -points[k].params.f)     # the expensive points first
    farm = Farm(world, [pt.path for pt in points], order)
    try:
        farm.check_finished(lambda k: point_row(points[k].path, points[k].identity, criteria),
                            os.path.dirname(points[0].path) if points else None)
    except OptionError as err:
        raise OptionError(f"{err} (a different grid needs a different -o)") from None
    # -sweep_reclassify classifies the stored points again and computes nothing
    failure = None
    for k, claim in (() if v["sweep_reclassify"] else farm.take(stop)):
        pt = points[k]
        p = pt.params
        try:
            summary = run_point(pt, v, options_text, stop, claim)
        except ClaimLost as err:
            farm.lose(err, "sweep")
            continue
        except WriteFailure as err:             # the disk: this rank takes no more points
            failure = err
            break
        if summary is None:
            break
        tally["computed"] += 1
        tally["simulated_tau"] += summary["t_end"]
        if not v["quiet"]:
            c = summary["classification"]
            per = ", ".join(f"{x:.4f}" for x in c["periods"])
            print(f"[rank {rank}] {pt.name}: kappa0 = {p.kappa0:.4f}, beta = {p.beta:g}, f = {p.f:g}: "
                  f"{c['label']} (confidence {c['confidence']:.2f}{'; T = ' + per + ' tau' if per else ''}), "
                  f"{'settled' if summary['settled'] else 'UNSETTLED'} at t = {summary['t_end']:.1f} tau"
                  f"{time_step_note(summary)}, "
                  f"{summary['wall_s']:.1f} s" + (f"; {len(summary['retries'])} step failure(s): "
                                                   f"{summary['retries'][-1]}" if summary["retries"] else ""),
                  flush=True)
    raise_held(world, failure or farm.failure)
    elsewhere = farm.unfinished_elsewhere(lambda k: f"fila sweep: {points[k].name} ({points[k].path})")
    return elsewhere + farm.lost_anywhere()


def labels_on_disk(world, points, criteria):
    """{coords: label} of the points whose files exist (read on rank 0, the same on every rank)."""
    labels = None
    if world.Get_rank() == 0:
        labels = {pt.coords: point_row(pt.path, pt.identity, criteria)["label"] for pt in points
                  if os.path.exists(pt.path)}
    return world.bcast(labels, root=0)


def refine_map(world, lattice, points, v, options_text, stop, criteria, tally):
    """-sweep_refine: level by level, the points of the mixed cells (attractors/refine.py), each level
    repeated until no cell of its side is mixed. Stops at the first pass not wholly on disk (stopped,
    or points another job holds: that job goes on); under -sweep_reclassify, which computes nothing,
    goes on with the points on disk and says how many are missing. Returns (points added, per-level
    counts, held elsewhere, complete)."""
    labels = labels_on_disk(world, points, criteria)
    reclassify = v["sweep_reclassify"]
    if len(labels) < len(points) and not reclassify:
        return [], [], 0, False
    added, per_level, missing = [], [], len(points) - len(labels)
    for level in range(1, lattice.depth + 1):
        count = 0
        while True:
            todo = [lattice.point(c) for c in refine.new_points(labels, level, lattice.depth)]
            if not todo:
                break
            if not v["quiet"] and world.Get_rank() == 0:
                print(f"fila sweep: refinement level {level}/{lattice.depth}: {len(todo)} point(s)", flush=True)
            elsewhere = compute(world, todo, v, options_text, stop, criteria, tally)
            added += todo
            count += len(todo)
            found = labels_on_disk(world, todo, criteria)
            labels.update(found)
            if len(found) < len(todo) and not reclassify:
                per_level.append(count)
                return added, per_level, elsewhere, False
            missing += len(todo) - len(found)
            # a point not on disk stays unknown: its cells are not tested again at this level
            labels.update({pt.coords: None for pt in todo if pt.coords not in found})
        per_level.append(count)
    if missing and not v["quiet"] and world.Get_rank() == 0:
        print(f"fila sweep: -sweep_reclassify: {missing} point(s) the new labels ask for are not on disk "
              "(rerun without -sweep_reclassify to compute them)", flush=True)
    return added, per_level, 0, not missing


def labels_by_point(rows):
    """What the starts of each grid point reached: [{kappa0, beta, f, spacing, labels: {label: count}}]
    (spacing None for one filament), in the rows' order of their points."""
    found = {}
    for r in rows:
        spacing = None if np.isnan(r["spacing"]) else r["spacing"]
        counts = found.setdefault((r["kappa0"], r["beta"], r["f"], spacing), {})
        counts[r["label"]] = counts.get(r["label"], 0) + 1
    return [{"kappa0": k, "beta": b, "f": f, "spacing": d, "labels": counts} for (k, b, f, d), counts in found.items()]


def run(plist, v, options_text, world):
    rank, size = world.Get_rank(), world.Get_size()
    folder, paths = point_paths(v["o"], len(plist) * len(layout_points(v)) * v["sweep_starts"])
    lattice = Lattice(v, folder)
    swept = ["spacing" if k in LAYOUT_AXES else k[4:] for k in lattice.keys]
    criteria = settings(v).criteria if v["sweep_reclassify"] else None
    points = lattice.coarse(plist, paths)
    stop = stop_request()
    tally, wall0 = {"computed": 0, "simulated_tau": 0.0}, time.perf_counter()
    elsewhere = compute(world, points, v, options_text, stop, criteria, tally)
    per_level, refined_complete = [], not lattice.depth
    # every rank takes the same way: a stop seen by one rank stops them all before the next collective
    stopping = world.allreduce(stop.requested, op=MPI.LOR)
    if lattice.depth and not elsewhere and not stopping:
        added, per_level, elsewhere, refined_complete = refine_map(world, lattice, points, v, options_text, stop,
                                                                   criteria, tally)
        points = points + added
    wall = time.perf_counter() - wall0
    counts = world.gather((tally["computed"], tally["simulated_tau"]), root=0)       # also waits for every rank
    if rank != 0:
        raise_held(world, None)       # rank 0 writes the map: a failed write stops every rank
        return STOPPED if stop.requested else (BUSY if elsewhere else 0)
    failure, error = None, None
    try:
        # the map is read from the point files and written under its claim, so that of two jobs of one sweep
        # (an array) finishing together the later one sees every point: a partial map never replaces the whole
        claim = acquire_waiting(v["o"])
        try:
            rows = []
            for pt in points:
                if os.path.exists(pt.path):
                    r = point_row(pt.path, pt.identity, criteria)
                    r["level"] = pt.level
                    r["point_file"] = os.path.relpath(r["point_file"], os.path.dirname(os.path.abspath(v["o"])))
                    rows.append(r)
            complete = len(rows) == len(points) and refined_complete
            write_map(v["o"], rows, swept, options_text, dataclasses.asdict(settings(v)), complete)
        finally:
            claim.release()
        computed = sum(c[0] for c in counts)
        total_sim = sum(c[1] for c in counts)
        labels = {}
        for r in rows:
            labels[r["label"]] = labels.get(r["label"], 0) + 1
        summary = {"command": "sweep", "points": len(plist), "finished": len(rows), "computed_this_run": computed,
                   "unsettled": int(sum(not r["settled"] for r in rows)),
                   "time_step_unresolved": int(sum(r["dt_resolved"] == 0 for r in rows)), "labels": labels,
                   "ranks": size,
                   "wall_s": wall, "simulated_tau_this_run": total_sim,
                   "throughput_tau_per_core_s": total_sim / (wall * size) if wall > 0 else None,
                   "complete": complete, "versions": versions(),
                   "units": {"wall_s": "s", "simulated_tau_this_run": "tau",
                             "throughput_tau_per_core_s": "tau/(core s)"}}
        if v["sweep_starts"] > 1:
            summary.update(starts=v["sweep_starts"], labels_by_point=labels_by_point(rows))
        if lattice.depth:
            summary.update({"points_with_refinement": len(points), "refine_levels": lattice.depth,
                            "refined_points_per_level": per_level,
                            "uniform_points_at_finest_spacing": refine.uniform_count(lattice.shape, lattice.depth)})
        if v["summary"]:
            write_json(v["summary"], summary, indent=1)
        if not v["quiet"]:
            extra = (f"; refined {'+'.join(map(str, per_level)) or 0} points over {lattice.depth} level(s) (the "
                     f"uniform grid at the finest spacing has {summary['uniform_points_at_finest_spacing']})"
                     if lattice.depth else "")
            print(f"fila sweep: {len(rows)}/{len(points)} points ({computed} computed in this run, "
                  f"{summary['unsettled']} unsettled, {summary['time_step_unresolved']} not resolved in the time step) "
                  f"in {wall:.1f} s on {size} rank(s); {labels}{extra}; wrote {v['o']}")
    except WriteFailure as err:
        failure = err
    except BaseException as err:            # raised once the other ranks are released
        error = err
    raise_held(world, failure)
    if error is not None:
        raise error
    if stop.requested:
        return STOPPED
    return BUSY if elsewhere else 0
