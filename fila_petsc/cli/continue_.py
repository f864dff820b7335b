"""`fila continue`: pseudo-arclength continuation of steady or periodic branches, over MPI ranks.

Branches: one per point of the swept model options (e.g. -fil_kappa0 0,0.785,1.571,2.356). Ranks take
branches dynamically (first come, by an exclusive claim file next to the output), so that cheap and
expensive branches balance; each rank owns its branch, its state and its PETSc objects on
PETSC_COMM_SELF, and a failure ends that branch only. One HDF5 file per branch (-o PATH, or PATH_kNNN.h5
for several), written point by point; a rerun resumes from PATH.partial; SIGTERM stops cleanly.
"""
import dataclasses
import json
import os
import sys
import time

import numpy as np
from mpi4py import MPI

from ..continuation.arclength import Start, param_scale
from ..continuation.branch import STOPPED_REASON, stored_bifurcation
from ..continuation.codim2 import CODIM2_KEYS, FOLLOWED, CurveSettings, fold_start, follow_curve, make_curve
from ..continuation.switching import BranchSwitchError
from ..drivers.continuation import (StartError, branch_meta, continue_branch, make_branch, orbit_start,
                                   segments_at_hopf, segments_for_guess, solved_planar, special_start, steady_start,
                                   stepper_settings)
from ..drivers.orbit import array_guess, check_array_guess, guess_from_file, planar_guess
from ..io.branch_file import BranchFollower, BranchWriter, read_branch, stored_fingerprint
from ..io.claims import ClaimLost
from ..io.hdf5 import FileInUse, FileReadError, StateFileError, read_array_layout, read_attrs, versions
from ..io.identity import IdentityMismatch, check, fingerprint, solver_options
from ..io.storage import WriteFailure, write_json
from ..io.xdmf import write_xdmf
from ..model.array import ArrayLayout
from ..model.geometry import onto_plane
from ..petsc_env import petsc
from ..problems.point import CurvePoint
from ..problems.steady import PARAMS, SPACING, param_value
from ..solvers.newton import SolveFailure
from .checks import model_differences, state_file
from .farm import BUSY, Farm, FarmWriteFailure, SharedClaimLost, SharedOutput, raise_held
from .groups import (ARRAY_MIRRORED_OPTION, ARRAY_OPTIONS, ARRAY_PHASE_OPTION, CONT_OPTIONS, array_count,
                     array_layout, array_mirrored, array_phases, branch_spec)
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, XDMF_OPTION, OptionError, symmetry_checks
from .signals import STOPPED, stop_request

CONT_ARRAY_OPTIONS = ARRAY_OPTIONS + [ARRAY_PHASE_OPTION, ARRAY_MIRRORED_OPTION]
OPTIONS = MODEL_OPTIONS + CONT_ARRAY_OPTIONS + CONT_OPTIONS + OUTPUT_OPTIONS + [XDMF_OPTION]
HELP_GROUPS = [("model (swept options give one branch each)", MODEL_OPTIONS),
               ("array of filaments (a periodic branch of its phase-locked orbits)", CONT_ARRAY_OPTIONS),
               ("continuation (corrector SNES under -cont_snes_, -cont_ksp_)", CONT_OPTIONS),
               ("output", OUTPUT_OPTIONS + [XDMF_OPTION])]
SOLVER_PREFIXES = ("cont_snes_", "cont_ksp_", "cont_pc_", "steady_snes_", "steady_ksp_", "steady_pc_", "orbit_snes_",
                   "orbit_ksp_", "orbit_pc_", "eps_", "st_", "bv_", "ds_", "rg_")
SWEEPABLE = ("fil_f", "fil_kappa0", "fil_beta")
INIT_FILE = "cont_init_file"
APPENDS = ()
# changing these continues the same branch exactly (a resumed branch may go on for more points)
RESUMABLE_CHANGES = ("cont_max_points",)


def parse_specials(v):
    """-cont_special as a list of indices (empty: none); v["cont_special"] becomes the first, or -1."""
    raw = v["cont_special"]
    if isinstance(raw, int):
        return v.get("cont_specials", [raw] if raw >= 0 else [])
    try:
        ks = [int(x) for x in raw.split(",")] if raw.strip() else []
    except ValueError:
        raise OptionError(f"-cont_special {raw!r}: expected an index K >= 0 (or K1,K2,... with -cont_codim2)") from None
    if any(k < 0 for k in ks):
        raise OptionError(f"-cont_special {raw!r} is out of range: allowed K >= 0")
    if len(ks) > 1 and not v["cont_codim2"]:
        raise OptionError(f"-cont_special {raw!r}: a list of special points needs -cont_codim2 (one curve each); "
                          "a branch starts at one")
    if len(set(ks)) < len(ks):
        raise OptionError(f"-cont_special {raw!r} names a special point twice")
    v["cont_special"], v["cont_specials"] = (ks[0] if ks else -1), ks
    return ks


def validate(v, plist):
    parse_specials(v)
    if v["cont_init_file"]:
        refuse_curve_file(v["cont_init_file"])
    if v["cont_codim2"]:
        validate_codim2(v, plist)
    if not np.isfinite(v["cont_end"]):
        raise OptionError("-cont_end is required: the parameter value where the branch ends")
    if v["cont_ds_max"] < v["cont_ds"] or v["cont_ds_min"] > v["cont_ds"]:
        raise OptionError("-cont_ds_min <= -cont_ds <= -cont_ds_max is required")
    if v["cont_switch_side"] not in (1, -1):
        raise OptionError(f"-cont_switch_side {v['cont_switch_side']} is out of range: allowed 1 | -1")
    if v["orbit_segments"] and v["orbit_steps"] % v["orbit_segments"]:
        raise OptionError(f"-orbit_segments {v['orbit_segments']} must divide -orbit_steps {v['orbit_steps']}")
    if v["cont_ranks_per_branch"] > 1 and (v["cont_branch"] != "periodic" or
                                           0 < v["orbit_segments"] < v["cont_ranks_per_branch"]):
        raise OptionError(f"-cont_ranks_per_branch {v['cont_ranks_per_branch']} needs -cont_branch periodic with "
                          "at least as many -orbit_segments (their integrations are what the ranks share)")
    if v["cont_branch"] == "periodic" and not v["cont_init_file"]:
        raise OptionError("-cont_branch periodic needs -cont_init_file (an IVP, orbit or branch file)")
    if v["orbit_symmetry"] != "none" and v["cont_branch"] != "periodic":
        raise OptionError(f"-orbit_symmetry {v['orbit_symmetry']} is a symmetry of orbits: it needs -cont_branch periodic")
    for p in plist:
        symmetry_checks(v, p)
        check_array(v, p)
    if len({start_value(v, p) for p in plist}) > 1:
        raise OptionError(f"-fil_{v['cont_param']} is the continuation parameter: give one start value")
    if not v["o"]:
        raise OptionError("-o PATH is required: branches are written as they are computed")
    if v["cont_init_file"]:
        for p in plist:
            check_start_file(v, p)


def refuse_curve_file(path):
    """A curve of -cont_codim2 starts nothing: its points lie at other values of its second parameter
    than its file's model parameters say (a branch starts, or a curve is followed, from a branch file)."""
    try:
        attrs = read_attrs(path)
    except FileReadError:
        return                  # not a curve; why it is unreadable, the start file's own check says
    if json.loads(attrs.get("meta", "{}")).get("branch") == "codim2":
        raise OptionError(f"-cont_init_file {path} is a curve of -cont_codim2, whose points lie at other "
                          "values of its second parameter: give the branch file it started from")


def validate_codim2(v, plist):
    """-cont_codim2: a followable special point of a branch file continued in -cont_param, at the
    command's model parameters."""
    param, param2, path = v["cont_param"], v["cont_codim2"], v["cont_init_file"]
    if param2 == param:
        raise OptionError(f"-cont_codim2 {param2} is -cont_param: the second parameter must be another of "
                          + " | ".join(x for x in PARAMS if x != param))
    if not path or not v["cont_specials"]:
        raise OptionError("-cont_codim2 needs -cont_init_file (a branch file) and -cont_special K (its special point)")
    if len(plist) > 1:
        raise OptionError("-cont_codim2 follows special points of one branch: give each model option one value")
    if v["cont_ranks_per_branch"] > 1:
        raise OptionError("-cont_ranks_per_branch > 1 is not available with -cont_codim2 (a curve runs on one rank)")
    if v["xdmf"]:
        raise OptionError("-xdmf: a curve of -cont_codim2 has no XDMF picture (its points lie at other parameters)")
    try:
        meta, params, _, special = read_branch(path)
    except (OSError, KeyError, ValueError) as err:
        raise OptionError(f"-cont_init_file {path}: not a readable fila branch file ({err}), as -cont_codim2 "
                          "needs") from None
    if np.isfinite(v["cont_end"]) and v["cont_end"] == getattr(plist[0], param2):
        raise OptionError(f"-cont_end {v['cont_end']:g} is the curve's start: with -cont_codim2 it is where "
                          f"{param2} ends, not {getattr(plist[0], param2):g}")
    if meta["branch"] != v["cont_branch"] or meta["param"] != param:
        raise OptionError(f"-cont_init_file {path} is a {meta['branch']} branch in {meta['param']}: follow its "
                          f"special points with -cont_branch {meta['branch']} -cont_param {meta['param']}")
    differ = model_differences(params, plist[0], skip=(param,))
    if differ:
        raise OptionError(f"-cont_init_file {path} was computed at other model parameters: " + "; ".join(differ)
                          + f" (the curve starts at the file's special point, at its {param2})")
    stored_symmetry = meta.get("orbit_symmetry", "none")
    if meta["branch"] == "periodic" and stored_symmetry != v["orbit_symmetry"]:
        raise OptionError(f"-cont_init_file {path} was continued with -orbit_symmetry {stored_symmetry}: follow its "
                          f"special points with the same (its multipliers are of that map), not {v['orbit_symmetry']}")
    for k in v["cont_specials"]:
        if k >= len(special):
            raise OptionError(f"-cont_special {k} is out of range: {path} has {len(special)} special point(s) "
                              f"(allowed 0..{len(special) - 1})")
        if special[k]["type"] not in FOLLOWED:
            raise OptionError(f"-cont_special {k} is a {special[k]['type']}: -cont_codim2 follows "
                              + ", ".join(FOLLOWED))
        if special[k]["type"] == "torus" and stored_symmetry == "mirror":
            raise OptionError(f"-cont_special {k} is a torus of a mirror orbit: its end on the real axis is told by "
                              "arg mu of the full-period map, not yet of S Phi_{T/2}; not followed")


def check_start_file(v, p):
    """The start file is of the kind the branch needs, before any work."""
    path = v["cont_init_file"]
    if v["cont_special"] >= 0:
        try:
            meta, _, _, special = read_branch(path)
        except (OSError, KeyError, ValueError) as err:
            raise OptionError(f"-cont_init_file {path}: not a readable fila branch file ({err}), as "
                              "-cont_special needs") from None
        if v["cont_special"] >= len(special):
            raise OptionError(f"-cont_special {v['cont_special']} is out of range: {path} has {len(special)} special "
                              f"point(s) (allowed 0..{len(special) - 1})")
        if (special[v["cont_special"]]["type"] == "symmetry breaking" and v["orbit_symmetry"] == "mirror"
                and not v["cont_codim2"]):
            raise OptionError(f"-cont_special {v['cont_special']} is a symmetry-breaking branch point: the branch born "
                              "there is not mirror-symmetric; switch to it with -orbit_symmetry none")
        return
    if v["cont_branch"] == "steady":
        state_file("cont_init_file", path, p.N)
        return
    layout = array_layout(v)
    try:
        q0, _ = guess_from_file(path, p, M=array_count(layout))
    except StateFileError as err:
        raise OptionError(f"-cont_init_file {err}") from None
    if layout is not None:
        try:
            check_array_guess(layout, q0, array_phases(v, layout), array_mirrored(v, layout))
        except ValueError as err:
            raise OptionError(f"-cont_init_file {path}: {err} (-array_phase, -array_mirrored)") from None


def check_array(v, p):
    """An array's branch: its steady states from the rest arc, or its periodic orbits from an orbit or IVP
    file, a Hopf point of its steady branch (along the standing mode: the array's pairs are not degenerate
    as one filament's are) or a branch point of a periodic one (the same layout), in f, kappa0, beta or
    (orbits) the spacing, without a symmetry (an OptionError naming the option, before any work)."""
    layout = array_layout(v, p)
    if layout is None or layout.M < 2:
        if v["cont_param"] == SPACING:
            raise OptionError(f"-cont_param {SPACING} is an array's: give -array_layout with -array_count >= 2")
        if layout is None:       # -array_phase or -array_mirrored without an array is refused
            array_phases(v, None)
            array_mirrored(v, None)
            return
    steady = v["cont_branch"] == "steady"
    for name, allowed in (("cont_init_file", not (steady and v["cont_init_file"])),
                          ("cont_param", not (steady and v["cont_param"] == SPACING)),
                          ("cont_codim2", not v["cont_codim2"]), ("orbit_symmetry", v["orbit_symmetry"] == "none"),
                          ("cont_hopf_mode", v["cont_hopf_mode"] == "standing")):
        if not allowed:
            raise OptionError(f"-{name} {v[name]}: an array's branch (-array_layout) is its steady states from the "
                              "rest arc, or its periodic orbits from an orbit or IVP file or a special point of "
                              "its branches, without a symmetry")
    if v["cont_special"] >= 0:
        path = v["cont_init_file"]
        try:
            stored = read_array_layout(path) if path else None
        except FileReadError as err:
            raise OptionError(f"-cont_init_file {path}: not a readable fila branch file ({err.problem})") from None
        if stored is None or ArrayLayout(*stored) != layout:
            raise OptionError(f"-cont_special {v['cont_special']}: {path} is not a branch of this array "
                              f"(-array_*: {layout.M} filaments as its /array has them)")
        meta, _, _, special = read_branch(path)
        k = v["cont_special"]
        kind = special[k]["type"] if k < len(special) else None
        if kind is not None and (kind, meta["branch"]) not in (("hopf", "steady"), ("branch point", "periodic")):
            raise OptionError(f"-cont_special {k} is a {kind} of a {meta['branch']} branch: an array's branch starts "
                              "at a Hopf point of its steady branch or a branch point of its periodic one")


def start_guess(v, p):
    """(q0, T0 tau) of a periodic branch's start from -cont_init_file: an array's from its file or one
    filament's replicated (-array_phase, -array_mirrored)."""
    layout = array_layout(v)
    q0, T0 = guess_from_file(v["cont_init_file"], p, M=array_count(layout))
    if array_count(layout):
        q0, T0 = array_guess(p, layout, q0, T0, array_phases(v, layout), array_mirrored(v, layout))
    return q0, T0


def output_paths(v, n):
    """-o PATH for one branch or curve; PATH_kNNN.h5 for branch NNN of several, PATH_sKKK.h5 for the
    curve of special point KKK of several (its name does not depend on the others listed)."""
    stem = v["o"][:-3] if v["o"].endswith(".h5") else v["o"]
    if v["cont_codim2"] and len(v["cont_specials"]) > 1:
        return [f"{stem}_s{k:03d}.h5" for k in v["cont_specials"]]
    if n == 1:
        return [v["o"]]
    return [f"{stem}_k{k:03d}.h5" for k in range(n)]


def start_value(v, p):
    """The continuation parameter's value at the start: the model's, or the layout's spacing [a]."""
    return param_value(p, array_layout(v, p), v["cont_param"])


def settings(v, p):
    param = v["cont_param"]
    return stepper_settings(param, start_value(v, p), v["cont_end"], ds=v["cont_ds"], ds_min=v["cont_ds_min"],
                            ds_max=v["cont_ds_max"], scale=v["cont_param_scale"], bound=v["cont_bound"],
                            max_points=v["cont_max_points"], nev=v["cont_nev"], detect=v["cont_detect"],
                            locate_tol=v["cont_locate_tol"])


def first_point(branch, v, say):
    """The branch's start (a Start): its first point at the start parameter value."""
    path = v["cont_init_file"]
    if v["cont_special"] >= 0:
        meta, _, _, special = read_branch(path)
        try:
            return special_start(branch, special[v["cont_special"]], meta["branch"], v["cont_switch_side"],
                                 v["cont_hopf_mode"] == "rotating", say)
        except StartError as err:
            raise OptionError(f"-cont_special {v['cont_special']} is {err}") from None
        except BranchSwitchError as err:
            raise OptionError(f"-cont_special {v['cont_special']}: {err}") from None
        except NotImplementedError as err:
            raise OptionError(str(err)) from None
    if branch.problem.kind == "steady":
        return steady_start(branch, state_file("cont_init_file", path, branch.problem.params.N) if path else None)
    q0, T0 = start_guess(v, branch.problem.params)
    return orbit_start(branch, q0, T0, say)


def options_branch(p, v, group=None, planar=None):
    """The branch of the options at model parameters p (planar: solved in the planar model with the
    off-plane multipliers from their block; default as planar_split says)."""
    return make_branch(p, branch_spec(v), group, planar_split(p, v) if planar is None else planar)


def chosen_segments(p, v):
    """-orbit_segments 0 of a periodic branch: the fewest segments (at least -cont_ranks_per_branch) for
    the start's growth over one period: at a Hopf point the trivial orbit's, from the stored steady
    eigenvalues; from a file the guess's estimated growth; at a branch point of orbits 1, which switching
    needs."""
    least = v["cont_ranks_per_branch"]
    if v["cont_special"] >= 0:
        meta, _, _, special = read_branch(v["cont_init_file"])
        sp = special[v["cont_special"]]
        if sp["type"] != "hopf" or meta["branch"] != "steady":
            return 1
        return segments_at_hopf(sp, v["orbit_steps"], v["orbit_symmetry"], least)
    q0, T0 = start_guess(v, p)
    return segments_for_guess(p, branch_spec(v), q0, T0, least)


def planar_split(p, v):
    """Whether a periodic branch of the 3D model starts from a guess in the (x, z) plane (-orbit_planar
    auto), so that it is solved in the planar model with the off-plane multipliers from their block. A
    branch switched at a special point (-cont_special) may leave the plane, and is solved in 3D."""
    if v["cont_branch"] != "periodic" or v["cont_special"] >= 0 or array_count(array_layout(v)):
        return False
    return solved_planar(p, branch_spec(v), guess_from_file(v["cont_init_file"], p)[0])


def branch_groups(world, k):
    """(group, leaders): the k ranks that run one branch together (its rank 0 leads: claims the branch
    and writes its file) and the communicator of the leaders, who take branches as they come free
    (None on the other ranks)."""
    if k == 1:
        return MPI.COMM_SELF, world
    rank = world.Get_rank()
    group = world.Split(rank // k, rank)
    leaders = world.Split(0 if group.Get_rank() == 0 else MPI.UNDEFINED, rank)
    return group, (None if leaders == MPI.COMM_NULL else leaders)


def run(plist, v, options_text, world):
    db = petsc().Options()
    if db.hasName("eps_nev"):            # it would override the doubling that keeps the unstable count exact
        raise OptionError("-eps_nev: fila continue sets the eigenvalues per point with -cont_nev (doubled while "
                          "all are unstable)")
    per_branch = v["cont_ranks_per_branch"]
    if world.Get_size() % per_branch:
        raise OptionError(f"-cont_ranks_per_branch {per_branch} must divide the number of ranks ({world.Get_size()})")
    rank = world.Get_rank()
    # the work items: a branch per model point, or with -cont_codim2 a curve per special point
    items = [(plist[0], k) for k in v["cont_specials"]] if v["cont_codim2"] else [(p, None) for p in plist]
    paths = output_paths(v, len(items))
    solvers = solver_options(db, SOLVER_PREFIXES)
    # a curve's identity is its own special point's, whatever else -cont_special lists
    numeric = {key: x for key, x in v.items() if key != "cont_specials"}
    identities = [fingerprint(p, numeric if k is None else dict(numeric, cont_special=k), solvers,
                              layout=array_layout(v)) for p, k in items]
    group, leaders = branch_groups(world, per_branch)
    error = None
    if leaders is not None:
        farm = Farm(leaders, paths)
        try:
            farm.check_finished(lambda k: check(stored_fingerprint(paths[k]), identities[k], paths[k],
                                                RESUMABLE_CHANGES))
        except OptionError as err:
            error = str(err)
    error = group.bcast(error, root=0)
    if error:
        raise OptionError(error)
    stop = stop_request()
    statuses, failure = [], None

    def one(k, claim):
        p, special = items[k]
        what = "branch" if special is None else "curve"
        say = (lambda *a: None) if v["quiet"] or claim is None else (
            lambda msg: print(f"[rank {rank}, {what} {k}] {msg}", flush=True))
        if special is not None:
            return run_curve(p, v, special, paths[k], options_text, say, stop, identities[k], claim)
        return run_one(p, v, paths[k], options_text, say, stop, identities[k], claim, group)
    if leaders is not None:
        for k, claim in farm.take(stop):
            group.bcast(k, root=0)
            try:
                statuses.append(one(k, claim))
            except ClaimLost as err:          # stopped without writing; its group with it (SharedClaimLost)
                farm.lose(err, "continue")
            except (WriteFailure, FarmWriteFailure) as err:
                failure = err               # the disk: this rank (its group) takes no more branches
                break
        failure = failure or farm.failure
        group.bcast(None, root=0)
    else:                                 # the leader's branches, run alongside it
        while (k := group.bcast(None, root=0)) is not None:
            try:
                statuses.append(one(k, None))
            except FarmWriteFailure as err:     # with the leader, which takes no more branches
                failure = err
            except SharedClaimLost:             # the leader says it and takes no more branches
                pass
    raise_held(world, failure)
    failures = world.allreduce(statuses.count(1))            # also waits for every rank's branches
    in_use = world.allreduce(statuses.count(BUSY))
    what = "curve" if v["cont_codim2"] else "branch"
    elsewhere = (farm.unfinished_elsewhere(lambda k: f"fila continue: {what} {k} ({paths[k]})")
                 if leaders is not None else 0)
    elsewhere = group.bcast(elsewhere, root=0)
    lost = world.allreduce(int(leaders is not None and farm.lost))
    if v["summary"] and rank == 0:
        write_summary(v["summary"], v, [p for p, _ in items], paths)
    if stop.requested:
        return STOPPED
    return 1 if failures else BUSY if elsewhere or in_use or lost else 0


def write_summary(path, v, plist, paths):
    """The run's JSON summary: each branch's file, state (finished, partial or not started), end reason,
    points and special points (type, parameter value and bracket, counts), with units and versions."""
    branches = []
    for p, out in zip(plist, paths):
        row = {"path": out, "params": p.as_dict()}
        found = next((f for f in (out, out + ".partial") if os.path.exists(f)), None)
        if found is None:
            row["state"] = "not started"
        else:
            _, _, pts, special = read_branch(found)
            row.update(state="finished" if found == out else "partial", end_reason=read_attrs(found).get("end_reason"))
            lams = [q.lam for q in pts]
            if v["cont_codim2"]:
                lam2 = [q.lam2 for q in pts]
                row["lam2_range"] = [min(lam2), max(lam2)] if lam2 else None
                row["special_followed"] = v["cont_specials"][len(branches)]
            row.update(points=len(pts), lam_range=[min(lams), max(lams)] if lams else None,
                       special=[{"type": sp["type"], "lam": float(sp["lam"]),
                                 "lam_bracket": [float(x) for x in sp["lam_bracket"]],
                                 "n_before": int(sp["n_before"]), "n_after": int(sp["n_after"]),
                                 **({k: sp[k] for k in CODIM2_KEYS if k in sp} if "lam2" in sp else {})}
                                for sp in special])
        branches.append(row)
    summary = {"command": "continue", "branch": v["cont_branch"], "param": v["cont_param"], "branches": branches,
               "versions": versions(),
               "units": {"lam": f"the parameter {v['cont_param']}'s (f: K_B/L^2, kappa0: rad, spacing: a)"}}
    if v["cont_codim2"]:
        summary.update(param2=v["cont_codim2"], units=dict(summary["units"], lam2=f"the parameter "
                                                           f"{v['cont_codim2']}'s"))
    write_json(path, summary, indent=1, default=str)


def run_one(p, v, path, options_text, say, stop, identity, claim, group=MPI.COMM_SELF):
    """One branch into `path`, run by the ranks of `group` together (its rank 0, which holds the claim,
    writes); returns 1 if it could not start: its partial file made with other settings or damaged (left
    as it is), or no first point (nothing of it is left on disk then); BUSY if its partial file is in use
    by another process."""
    kind = v["cont_branch"]
    resegment = kind == "periodic" and v["orbit_segments"] == 0      # chosen at the start, and along the branch
    if resegment:
        v = dict(v, orbit_segments=chosen_segments(p, v))
        say(f"  {v['orbit_segments']} shooting segment(s), from the start's estimated growth over a period")
    branch = options_branch(p, v, group)
    lead = group.Get_rank() == 0
    s = dataclasses.replace(settings(v, p), resegment=resegment)
    meta = branch_meta(branch_spec(v), s, v["cont_init_file"], v["cont_special"], v["cont_hopf_mode"])
    writer, status = None, 0
    if lead:
        try:
            writer = BranchWriter(path, meta, p, options_text, branch.problem.tau, identity, RESUMABLE_CHANGES,
                                  fence=claim.verify, layout=branch_spec(v).array)
        except FileInUse as err:                                    # left to the process that holds it
            status = BUSY
            print(f"fila continue: {err}", file=sys.stderr)
        except (IdentityMismatch, StateFileError) as err:          # this branch ends alone, the others go on
            status = 1
            print(f"fila continue: error: {err}", file=sys.stderr)
        except WriteFailure as err:                                 # every rank of the group stops with it
            status = str(err)
    status = group.bcast(status, root=0)
    if isinstance(status, str):
        raise FarmWriteFailure(status)
    if status:
        return status
    # the group's ranks share the branch: a write that fails on its rank 0 stops them all at the next check
    shared = SharedOutput(group) if group.Get_size() > 1 else None
    if shared is not None:
        stored = group.bcast((writer.resumed_points, writer.special_count) if lead else None, root=0)
        writer = GroupWriter(writer, shared) if lead else BranchFollower(*stored)
    try:
        resumed = writer.resumed_points
        t0 = time.perf_counter()
        if len(resumed) > 1:
            start = Start(resumed[0])         # past its first step: no tangent needed
        else:
            try:
                start = first_point(branch, v, say)
            except SolveFailure as err:
                say(f"no first point: {err}")
                print(f"fila continue: {path}: no first point: {err}", file=sys.stderr)
                writer.discard()
                return 1
        if resumed:
            start.point.n_unstable = resumed[0].n_unstable
        else:
            s = dataclasses.replace(s, start=start.point.lam)
        # every rank of the group stops at the same point, when any was asked to
        stopping = (lambda: stop.requested) if shared is None else (lambda: shared.stop_asked(stop.requested))
        result = continue_branch(branch, start, s, writer, resumed, say, stopping, meta)
        reason = result.end_reason
        say(f"branch ended: {reason} ({time.perf_counter() - t0:.1f} s)")
        # the numerics, not the branch, ended it after its first point: no branch to keep, and a rerun
        # with the remedy starts afresh
        stillborn = reason.startswith("corrector failed") and len(result.points) == 1

        def keep():
            if reason == STOPPED_REASON or stillborn:
                writer.close()
            else:
                writer.finish(reason)
                if v["xdmf"] and lead:
                    say(f"wrote {write_xdmf(path)[0]} (ParaView/VisIt)")
        if shared is None:
            keep()
        else:
            shared.settle(keep)             # the group's other ranks wait for its outcome
    except BaseException:
        writer.close()
        raise
    if stillborn:
        if lead:
            os.remove(path + ".partial")
            # switched at a branch point of orbits (the only special point of a periodic branch that starts
            # one), where multiple shooting does not switch yet
            at_orbit_branch_point = (kind == "periodic" and v["cont_special"] >= 0
                                     and read_branch(v["cont_init_file"])[0]["branch"] == "periodic")
            if "steady state" in reason:
                remedy = "start farther from the steady state (a larger -cont_ds, or a guess of larger amplitude)"
            elif kind == "periodic" and not at_orbit_branch_point:
                remedy = (f"shoot over more segments than its {branch.problem.segments} (-orbit_segments M), or "
                          "start with a smaller -cont_ds")
            else:
                remedy = "start with a smaller -cont_ds"
            print(f"fila continue: {path}: the branch ended after its first point ({reason}): {remedy}",
                  file=sys.stderr)
        return 1
    return 0


class GroupWriter:
    """The branch writer of a group's rank 0, its writes' failures held by `shared` (SharedOutput) until
    the group's next stop check; until then the branch goes on as on the group's other ranks, whose
    BranchFollower keeps the same counts."""

    def __init__(self, writer, shared):
        self.writer, self.shared = writer, shared
        self.counts = BranchFollower(writer.resumed_points, writer.special_count)
        self.resumed_points = self.counts.resumed_points

    @property
    def special_count(self):
        return self.counts.special_count

    def add_point(self, point):
        self.shared.held(self.writer.add_point)(point)

    def add_special(self, *args, **kwargs):
        self.counts.add_special(*args, **kwargs)
        self.shared.held(self.writer.add_special)(*args, **kwargs)

    def retype_special(self, *args, **kwargs):
        self.shared.held(self.writer.retype_special)(*args, **kwargs)

    def finish(self, reason):
        self.writer.finish(reason)

    def close(self):
        self.writer.close()

    def discard(self):
        self.writer.discard()


def run_curve(p, v, k, path, options_text, say, stop, identity, claim):
    """The curve of special point k of the branch file -cont_init_file in (-cont_param, -cont_codim2)
    into `path` (continuation/codim2.py); returns 1 if it could not start."""
    meta, file_params, pts, special = read_branch(v["cont_init_file"])
    sp = special[k]
    param, param2 = v["cont_param"], v["cont_codim2"]
    lam2 = float(getattr(p, param2))
    critical = complex(sp["eigenvalues"][stored_bifurcation(meta, pts, sp, sp["type"] == "fold")[1]])
    if sp["type"] == "fold":
        start = fold_start(pts, int(sp["after_point"]), lam2, critical)
    else:
        T = None if np.isnan(sp["T"]) else float(sp["T"])
        start = CurvePoint(sp["q"], T, float(sp["lam"]), stations=sp.get("stations"), lam2=lam2, critical=critical,
                           vector=np.asarray(sp["vector"]))
    planar = (v["cont_branch"] == "periodic" and v["orbit_planar"] == "auto" and not p.planar
              and planar_guess(p, sp["q"]))
    if planar:
        neighbours = None if start.neighbours is None else tuple(
            dataclasses.replace(n, q=onto_plane(n.q), stations=None) for n in start.neighbours)
        start = dataclasses.replace(start, q=onto_plane(sp["q"]), neighbours=neighbours)
        say("  the special point's orbit lies in the (x, z) plane: solved in the planar model, its off-plane "
            "multipliers from the 3D linearisation's off-plane block")
    if v["cont_branch"] == "periodic" and v["orbit_segments"] == 0:
        v = dict(v, orbit_segments=1)
    s = CurveSettings(start=start.lam2, end=v["cont_end"], ds=v["cont_ds"], ds_min=v["cont_ds_min"],
                      ds_max=v["cont_ds_max"], scale=param_scale(param, v["cont_param_scale"]),
                      scale2=param_scale(param2), max_points=v["cont_max_points"], tol=v["cont_locate_tol"],
                      bound=v["cont_bound"])
    curve = make_curve(lambda params, name: options_branch(params, dict(v, cont_param=name), planar=planar), p, param,
                       param2, sp["type"], v["cont_nev"], scales=(s.scale, s.scale2))
    meta_out = {"branch": "codim2", "family": v["cont_branch"], "kind": sp["type"], "param": param, "param2": param2,
                "start": s.start, "end": s.end, "init_file": v["cont_init_file"], "special": k,
                "orbit_steps": v["orbit_steps"]}
    try:
        writer = BranchWriter(path, meta_out, p, options_text, curve.branch(0, s.start).problem.tau, identity,
                              RESUMABLE_CHANGES, fence=claim.verify)
    except (IdentityMismatch, StateFileError) as err:
        print(f"fila continue: error: {err}", file=sys.stderr)
        return 1
    try:
        t0 = time.perf_counter()
        say(f"  {sp['type']} at {param} = {start.lam:.6f}, {param2} = {start.lam2:.6g}: its curve toward "
            f"{param2} = {s.end:g}")
        reason = follow_curve(curve, start, s, writer, say, stop=lambda: stop.requested,
                              resumed=writer.resumed_points)
        say(f"curve ended: {reason} ({time.perf_counter() - t0:.1f} s)")
        if reason == STOPPED_REASON:
            writer.close()
        elif not writer.resumed_points:
            print(f"fila continue: {path}: {reason}", file=sys.stderr)
            writer.discard()
            return 1
        else:
            writer.finish(reason)
    except BaseException:
        writer.close()
        raise
    return 0
