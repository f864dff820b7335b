"""`fila ivp`: an initial-value problem, written as it runs (HDF5) with a JSON summary."""
import json
import os
import sys
import time

from ..drivers.ivp import initial_state, ivp_integrator
from ..io.hdf5 import StateFileError, TrajectoryWriter, versions
from ..io.identity import fingerprint
from ..io.xdmf import write_xdmf
from ..model.filament import Filament
from ..integrate.forcing import perturbation_forces
from ..model.tau import relaxation_time
from .checks import state_file
from .farm import acquire_output
from .groups import IVP_OPTIONS
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, XDMF_OPTION, OptionError
from .signals import STOPPED, stop_request

OPTIONS = MODEL_OPTIONS + IVP_OPTIONS + OUTPUT_OPTIONS + [XDMF_OPTION]
HELP_GROUPS = [("model", MODEL_OPTIONS), ("integrator", IVP_OPTIONS), ("output", OUTPUT_OPTIONS + [XDMF_OPTION])]
SWEEPABLE, SOLVER_PREFIXES = (), ()
INIT_FILE = "ivp_init_file"


def validate(v, plist):
    if v["ivp_dt"] > v["ivp_t_final"]:
        raise OptionError(f"-ivp_dt {v['ivp_dt']} exceeds -ivp_t_final {v['ivp_t_final']}")
    if v["xdmf"] and not v["o"]:
        raise OptionError("-xdmf needs -o PATH: the sidecar describes that file")
    if v["ivp_init"] == "file" and not v["ivp_init_file"]:
        raise OptionError("-ivp_init file needs -ivp_init_file PATH")
    if v["ivp_init_file"] and v["ivp_init"] not in ("file", "upright"):
        raise OptionError(f"-ivp_init_file given with -ivp_init {v['ivp_init']}: use -ivp_init file")
    if v["ivp_init_file"]:
        state_file("ivp_init_file", v["ivp_init_file"], plist[0].N)


def run(plist, v, options_text, world):
    """The command: an IVP is serial, rank 0 runs it and the other ranks have nothing to do."""
    if world.Get_rank() == 0:
        run_ivp(plist[0], v, options_text)
    return 0


def run_ivp(p, v, options_text, out=sys.stdout):
    """Run the IVP of parameters p and ivp options v; returns the summary dict."""
    path = v["o"]
    claim = acquire_output(path) if path else None
    try:
        return _run(p, v, options_text, out, claim)
    finally:
        if claim is not None:
            claim.release()


def _run(p, v, options_text, out, claim):
    fil = Filament(p)
    tau = relaxation_time(p)
    say = (lambda *a: None) if v["quiet"] else (lambda msg: print(msg, file=out, flush=True))
    say(f"fila ivp: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g} frame={p.frame} "
        f"mobility={p.mobility}{' planar' if p.planar else ''}; tau = {tau:.6g} code time units")
    dt = v["ivp_dt"] * tau
    nsteps = int(round(v["ivp_t_final"] / v["ivp_dt"]))
    every = max(1, int(round(v["ivp_output_dt"] / v["ivp_dt"])))
    forces = perturbation_forces(p, v["ivp_seed"], v["ivp_perturb"])
    t_pert = v["ivp_perturb_time"] * tau
    integ = ivp_integrator(fil, dt, v["ivp_order"], tol=v["ivp_tol"], maxit=v["ivp_maxit"])
    path = v["o"]
    meta = {k[4:]: val for k, val in v.items() if k.startswith("ivp_")}
    writer = None
    resumed = False
    if path:
        partial = path + ".partial"
        if os.path.exists(partial) and not v["ivp_resume"]:
            raise StateFileError(f"{partial} holds a stopped run: continue it with -ivp_resume, or remove it to "
                                 "start afresh")
        if v["ivp_resume"] and not os.path.exists(partial):
            print(f"fila ivp: -ivp_resume: no {partial} to resume, starting afresh", file=sys.stderr)
        resumable = v["ivp_resume"] and os.path.exists(partial)
        # a longer (or shorter) -ivp_t_final continues the same trajectory exactly: the only change allowed
        writer = TrajectoryWriter(path, p, meta, options_text, tau, fingerprint(p, v), resume=resumable,
                                  exempt=("ivp_t_final",))
        ck = writer.checkpoint() if resumable else None
        if ck is not None:
            if int(ck["n"]) > nsteps:
                writer.close()
                raise StateFileError(f"{partial} is already at t = {float(ck['t']) / tau:.6g} tau, beyond "
                                     f"-ivp_t_final {v['ivp_t_final']:g}")
            integ.restore(ck)
            resumed = True
            say(f"resuming {partial} at step {integ.n} (t = {integ.t / tau:.4g} tau)")
    if not resumed:
        integ.start(initial_state(fil, v["ivp_init"], v["ivp_init_file"]))

    def record():
        if writer is None:
            return
        writer.append(integ.t / tau, integ.n, integ.q, integ.Y, fil.tip(integ.q),
                      fil.curvature_energy(integ.q), integ.state())

    wall0 = time.perf_counter()
    stop = stop_request()
    try:
        if not resumed:
            record()
        progress = max(1, nsteps // 20)
        while integ.n < nsteps:
            integ.step(forces if integ.t < t_pert else None)
            if integ.n % every == 0 or integ.n == nsteps:
                record()
            if integ.n % progress == 0 or integ.n == nsteps:
                tp = fil.tip(integ.q)
                say(f"  step {integ.n:>7d}/{nsteps}  t = {integ.t / tau:8.3f} tau  tip = ({tp[0]:7.3f}, "
                    f"{tp[1]:7.3f}, {tp[2]:7.3f}) a  Broyden its = {integ.iters:2d}  "
                    f"LTE = {integ.lte:.1e} rad")
            if stop.requested:
                if writer is not None and integ.n % every:
                    writer.save_checkpoint(integ.state())     # no off-grid frame: only the state
                say(f"fila ivp: stopped by signal at step {integ.n}; rerun with -ivp_resume to continue")
                raise SystemExit(STOPPED)
    except BaseException:
        if writer is not None:
            writer.close()
        raise
    wall = time.perf_counter() - wall0
    summary = {
        "command": "ivp", "tau": tau, "t_final": integ.t / tau, "tip_final": fil.tip(integ.q).tolist(),
        "steps": integ.n, "wall_s": wall, "dt": v["ivp_dt"], "order": v["ivp_order"],
        "broyden_iterations": integ.total_iters, "jacobians": integ.jacobians,
        "lte_max_rad": integ.lte_max, "lte_sum_rad": integ.lte_sum,
        "curvature_energy_final": fil.curvature_energy(integ.q),
        "params": p.as_dict(), "versions": versions(),
        "units": {"tau": "code time", "t_final": "tau", "tip_final": "a", "dt": "tau", "wall_s": "s",
                  "lte": "rad (order 2: per-step local error estimate of the orientations; order 4: the "
                         "extrapolation's correction to the finest level, an estimate of that level's error)",
                  "curvature_energy_final": "K_B/L"},
    }
    if writer is not None:
        claim.verify()
        writer.finish(summary)
        if v["xdmf"]:
            say(f"fila ivp: wrote {write_xdmf(path)[0]} (ParaView/VisIt)")
    if v["summary"]:
        with open(v["summary"], "w") as fh:
            json.dump(summary, fh, indent=1)
    say(f"fila ivp: done, {integ.n} steps in {wall:.2f} s; tip = {summary['tip_final']} a; "
        f"max LTE {integ.lte_max:.2e} rad" + (f"; wrote {path}" if path else ""))
    return summary
