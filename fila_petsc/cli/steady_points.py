"""`fila steady` and `fila spectrum`: steady states and their rightmost eigenvalues over parameter points.

Swept model options (-fil_f 30:40:0.5, -fil_kappa0 0,0.785, -fil_beta ...) give a list of points;
under mpiexec ranks take points as they come free (claims, cli/farm.py) on PETSC_COMM_SELF, and rank 0 gathers them into one
HDF5 file and one JSON summary. A single point on P > 1 ranks spreads the dense path's columns instead.
With -array_* options, the steady states and spectra of an array of filaments (docs/arrays.md).
"""
import json
import os
import sys
import time

import numpy as np

from ..drivers.steady import STEADY_INITS, SpectrumSettings, SteadySettings, steady_state
from ..io.claims import ClaimLost
from ..io.hdf5 import read_attrs, read_points, verified, versions, write_points
from ..io.identity import check, fingerprint, solver_options
from ..io.storage import WriteFailure, write_json
from ..model.array import FilamentArray
from ..model.filament import Filament
from ..model.params import FilamentParams
from ..model.tau import relaxation_time
from ..petsc_env import petsc
from ..solvers.newton import SolveFailure
from ..spectra.steady import METHODS, TRANSFORMS, EigenFailure
from .checks import state_file
from .farm import BUSY, Farm, on_rank0, output_claim, raise_held
from .groups import array_layout
from .options import ACCURACY_OPTION, Opt, OptionError
from .signals import STOPPED, stop_request

SWEEPABLE = ("fil_f", "fil_kappa0", "fil_beta")
STEADY_OPTIONS = [
    Opt("steady_init", str, "rest", "-", " | ".join(STEADY_INITS),
        "start: continuation in f from the rest arc, the upright or rest state itself, or a file", STEADY_INITS),
    Opt("steady_init_file", str, "", "path", "fila HDF5 file or .npy (N, 4)", "initial state file"),
    ACCURACY_OPTION,
]
SPECTRUM_OPTIONS = [
    Opt("spectrum_method", str, "slepc", "-", " | ".join(METHODS),
        "SLEPc Krylov-Schur on the shell Jacobian, the dense path (all columns + LAPACK), or both", METHODS),
    Opt("spectrum_transform", str, "plain", "-", " | ".join(TRANSFORMS),
        "SLEPc: largest real part directly, or shift-and-invert about -eps_target (inner GMRES)", TRANSFORMS),
    Opt("spectrum_fd_step", float, 2e-4, "rad", "(0, 0.01]", "step of the 4th-order central differences"),
    Opt("eps_nev", int, 6, "-", ">= 1", "number of eigenvalues (SLEPc's own option)"),
    Opt("eps_target", float, 10.0, "1/tau", "right of the spectrum", "shift for -spectrum_transform sinvert"),
]
SOLVER_PREFIXES = ("steady_snes_", "steady_ksp_", "steady_pc_", "eps_", "st_", "bv_", "ds_", "rg_")
INIT_FILE = "steady_init_file"
APPENDS = ()


def validate(v, plist):
    if len(plist) > 1 and not (v["o"] or v["summary"]):
        raise OptionError(f"-o PATH (or -summary PATH) is required for {len(plist)} points: each is written to "
                          "PATH.points/ as it finishes, and a rerun resumes")
    if v["steady_init"] == "file" and not v["steady_init_file"]:
        raise OptionError("-steady_init file needs -steady_init_file PATH")
    layout = array_layout(v, plist[0])          # a layout the model refuses is refused here, naming the option
    if v["steady_init_file"]:
        state_file("steady_init_file", v["steady_init_file"], plist[0].N, None if layout is None else layout.M)


def point_layout(v):
    """The layout of an array of M >= 2 filaments, or None (one filament: M = 1 is the filament itself)."""
    layout = array_layout(v)
    return layout if layout is not None and layout.M > 1 else None


def pairs(z):
    return [[float(x.real), float(x.imag)] for x in np.asarray(z)]


def steady_settings(v):
    """The SteadySettings of the -steady_* options."""
    return SteadySettings(init=v["steady_init"], accuracy=v["accuracy"])


def spectrum_settings(v):
    """The SpectrumSettings of the -spectrum_* and -eps_* options."""
    return SpectrumSettings(method=v["spectrum_method"], transform=v["spectrum_transform"],
                            fd_step=v["spectrum_fd_step"], nev=v["eps_nev"], target=v["eps_target"])


def solve_point(command, k, p, v, column_comm=None):
    """The steady state (and spectrum) of point k; a failed solve is recorded, not raised."""
    t0 = time.perf_counter()
    layout = point_layout(v)
    rec = {"index": k, "params": p, "tau": relaxation_time(p), "layout": layout}
    guess = None
    if v["steady_init_file"]:
        guess = state_file("steady_init_file", v["steady_init_file"], p.N, None if layout is None else layout.M)
        if layout is not None and guess.ndim == 2:              # every filament from one filament's state
            guess = np.stack([guess] * layout.M)
    spectrum = spectrum_settings(v) if command == "spectrum" else None
    try:
        result = steady_state(p, steady_settings(v), guess, spectrum, column_comm, layout=layout)
        rec.update(q=result.q, converged=True, residual=result.residual, steady=result.info, **(result.spectrum or {}))
    except EigenFailure as err:
        rec.update(converged=False, error=f"{err} (raise -eps_max_it or use -spectrum_method dense)")
    except SolveFailure as err:
        rec.update(converged=False, error=str(err))
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def report(say, rank, rec, n):
    p = rec["params"]
    lead = ""
    if "eigenvalues" in rec:
        lam = rec["eigenvalues"][0]
        lead = f"  rightmost {lam.real:+.5f}{lam.imag:+.5f}i /tau"
        if "mirror_parity" in rec:
            lead += f" (mirror parity {rec['mirror_parity'][0]:+.3f} between the filaments)"
    state = f"|F| = {rec['residual']:.2e} rad/tau" if rec["converged"] else f"FAILED: {rec['error']}"
    say(f"[rank {rank}] point {rec['index'] + 1}/{n}: f = {p.f:g}, kappa0 = {p.kappa0:g}, "
        f"beta = {p.beta:g}: {state}{lead}  ({rec['wall_s']:.2f} s)")


def point_paths(path, n):
    folder = path + ".points"
    return folder, [os.path.join(folder, f"p{k:05d}.h5") for k in range(n)]


def run_points(command, plist, v, options_text, world, say):
    """Solve the points; returns (the summary on rank 0 or None, the exit status).

    One point: on every rank, the dense path's columns spread over them. Several: ranks take points
    through claims (a farm), each written at once to PATH.points/pNNNNN.h5 with its fingerprint (PATH:
    -o, else -summary); a rerun skips the finished ones; rank 0 gathers them into PATH at the end. A
    write that fails on rank 0 stops every rank together (FarmWriteFailure)."""
    rank, size = world.Get_rank(), world.Get_size()
    if len(plist) == 1:
        with output_claim(world, v["o"]) as claim:
            rec = solve_point(command, 0, plist[0], v, world if size > 1 else None)

            def write():
                report(say, rank, rec, 1)
                point, s = point_record(rec)
                if claim is not None:
                    claim.verify()
                return write_outputs(command, plist, [point], [s], rec["tau"], v, options_text)
            return on_rank0(world, write), 0
    folder, paths = point_paths(v["o"] or v["summary"], len(plist))
    solvers = solver_options(petsc().Options(), SOLVER_PREFIXES)
    identities = [fingerprint(p, v, solvers, layout=point_layout(v)) for p in plist]
    farm = Farm(world, paths)
    def check_one(k):
        verified(paths[k])          # first: reading its points would fail on changed bytes without a name
        check(read_attrs(paths[k]).get("fingerprint"), identities[k], paths[k])
    farm.check_finished(check_one, folder)
    stop = stop_request()
    failure = None
    for k, claim in farm.take(stop):
        rec = solve_point(command, k, plist[k], v)
        report(say, rank, rec, len(plist))
        point, s = point_record(rec)
        try:
            claim.verify()
            write_points(paths[k], command, rec["tau"], options_text, [point], s, identities[k],
                         layout=rec["layout"])
        except ClaimLost as err:
            farm.lose(err, command)
        except WriteFailure as err:             # the disk: this rank takes no more points
            failure = err
            break
    raise_held(world, failure or farm.failure)
    elsewhere = farm.unfinished_elsewhere(lambda k: f"fila {command}: point {k} ({paths[k]})")
    lost = farm.lost_anywhere()
    summary, status = on_rank0(world, lambda: gather_points(command, plist, paths, folder, v, options_text, say, stop,
                                                            elsewhere), (None, STOPPED if stop.requested else 0))
    return summary, BUSY if lost and status == 0 else status


def gather_points(command, plist, paths, folder, v, options_text, say, stop, elsewhere):
    """Rank 0, after the farm: (the summary or None, the exit status) of the points on disk, gathered into
    -o and -summary once every point is there."""
    points, summaries = [], []
    for path in paths:
        if os.path.exists(path):
            _, (pt,) = read_points(path)
            pt["params"] = FilamentParams(**pt["params"])
            points.append(pt)
            summaries.append(json.loads(pt["attrs"]["summary"]))
    if len(points) < len(plist):
        say(f"fila {command}: {len(points)}/{len(plist)} points finished in {folder}; rerun the same command "
            "to complete them")
        status = STOPPED if stop.requested else BUSY if elsewhere else 1
        return None, status
    return write_outputs(command, plist, points, summaries, relaxation_time(plist[0]), v, options_text), 0


def point_summary(fil, rec):
    s = {"params": rec["params"].as_dict(), "converged": rec["converged"], "wall_s": rec["wall_s"]}
    if not rec["converged"]:
        s["error"] = rec["error"]
        return s
    q = rec["q"]
    s.update(residual=rec["residual"], tip=fil.tip(q).tolist(),
             mean_bending_energy=np.asarray(fil.curvature_energy(q)).tolist(),
             snes_iterations=rec["steady"]["iterations"])
    if "eigenvalues" in rec:
        s["eigenvalues"] = pairs(rec["eigenvalues"])
        s["in_plane_fraction"] = rec["in_plane_fraction"]
        if "mirror_parity" in rec:
            s["mirror_parity"] = rec["mirror_parity"]
        if "dense_eigenvalues" in rec:
            s["dense_eigenvalues"] = pairs(rec["dense_eigenvalues"][:len(rec["eigenvalues"])])
        if "eps" in rec:
            s["slepc_iterations"] = rec["eps"]["iterations"]
    return s


def point_record(rec):
    """The stored form of a solved point ({"params", "attrs", "data"}) and its summary."""
    fil = Filament(rec["params"]) if rec["layout"] is None else FilamentArray(rec["params"], rec["layout"])
    s = point_summary(fil, rec)
    data = {}
    if rec["converged"]:
        data["q"] = rec["q"]
        data["centres"] = fil.positions(rec["q"])
        for key in ("eigenvalues", "dense_eigenvalues"):
            if key in rec:
                data[key] = np.array(pairs(rec[key]))
        if "eigenvectors" in rec:
            data["eigenvectors"] = rec["eigenvectors"].T
    attrs = {k: s[k] for k in ("converged", "residual", "mean_bending_energy", "wall_s") if k in s}
    attrs["summary"] = json.dumps(s)
    return {"params": rec["params"], "attrs": attrs, "data": data}, s


def output_identity(plist, v):
    """The fingerprint the -o file of all points stores: every point's parameters, the options, the
    solvers'."""
    values = dict(v, points=[p.as_dict() for p in plist]) if len(plist) > 1 else v
    return fingerprint(plist[0], values, solver_options(petsc().Options(), SOLVER_PREFIXES), layout=point_layout(v))


def write_outputs(command, plist, points, summaries, tau, v, options_text):
    summary = {"command": command, "tau": tau, "units": {
        "eigenvalues": "1/tau, [re, im], sorted by decreasing real part", "residual": "rad/tau (|tau Omega|_inf)",
        "mean_bending_energy": "K_B/L (an array's: per filament)", "tip": "a (an array's: per filament, lab)",
        "mirror_parity": "- (+1 mirror-symmetric, -1 antisymmetric between an array's filaments)", "wall_s": "s"},
        "versions": versions()}
    if len(summaries) == 1:
        summary.update(summaries[0])
    else:
        summary["converged"] = all(s["converged"] for s in summaries)
        summary["points"] = summaries
    if v["o"]:
        write_points(v["o"], command, tau, options_text, points, summary, output_identity(plist, v),
                     layout=point_layout(v))
    if v["summary"]:
        write_json(v["summary"], summary, indent=1)
    return summary


def run(plist, v, options_text, world):
    command = "spectrum" if "spectrum_method" in v else "steady"
    say = (lambda *a: None) if v["quiet"] else (lambda msg: print(msg, flush=True))
    if world.Get_rank() == 0:
        say(f"fila {command}: {len(plist)} point(s) on {world.Get_size()} rank(s)")
    summary, status = run_points(command, plist, v, options_text, world, say)
    if summary is not None and not summary["converged"]:
        print(f"fila {command}: some points did not converge (see the summary)", file=sys.stderr)
        return 1
    return status
