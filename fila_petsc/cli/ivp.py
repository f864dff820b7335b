"""`fila ivp`: an initial-value problem, written as it runs (HDF5) with a JSON summary."""
import json
import os
import sys
from types import SimpleNamespace

import numpy as np

from ..drivers.ivp import ACCURACY_ORDER, accuracy_first_step, integrate, integrate_to_accuracy
from ..io.hdf5 import FileInUse, StateFileError, TrajectoryWriter
from ..io.identity import fingerprint
from ..io.storage import WriteFailure, write_json
from ..io.xdmf import write_xdmf
from ..model.tau import relaxation_time
from .checks import OVERWRITE_OPTION, finished_output, state_file
from .farm import FarmWriteFailure, OutputBusy, SharedClaimLost, SharedOutput, acquire_output, on_rank0
from .groups import ARRAY_OPTIONS, IVP_OPTIONS, array_layout, ivp_settings
from ..solvers import accuracy as accuracy_module
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, XDMF_OPTION, Opt, OptionError
from .signals import STOPPED, stop_request

IVP_ACCURACY_OPTION = Opt(
    "accuracy", float, 0.0, "rad", f"0 (fixed steps) or {accuracy_module.RANGE_TEXT}",
    f"the error of the stored states (the largest orientation error of any frame) that the steps are chosen for: "
    f"BDF{ACCURACY_ORDER} at steps halved from the largest on every frame and the forces' end until the estimate "
    "(from the levels' frames) is within it, reported in the summary; 0: -ivp_dt and -ivp_order, fixed")
OPTIONS = (MODEL_OPTIONS + ARRAY_OPTIONS + IVP_OPTIONS + [IVP_ACCURACY_OPTION] + OUTPUT_OPTIONS
           + [XDMF_OPTION, OVERWRITE_OPTION])
HELP_GROUPS = [("model", MODEL_OPTIONS), ("array of filaments", ARRAY_OPTIONS),
               ("integrator", IVP_OPTIONS + [IVP_ACCURACY_OPTION]),
               ("output", OUTPUT_OPTIONS + [XDMF_OPTION, OVERWRITE_OPTION])]
FIXED_STEP_OPTIONS = ("ivp_dt", "ivp_order")
SWEEPABLE, SOLVER_PREFIXES = (), ()
INIT_FILE = "ivp_init_file"
APPENDS = ()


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
    layout = array_layout(v, plist[0])          # a layout the model refuses is refused here, naming the option
    if v["accuracy"]:
        accuracy_checks(v, layout)


def accuracy_checks(v, layout):
    """-accuracy: in range, for one filament, without a resume or the fixed step's options, and on a
    step grid that the frames and the forces' end share."""
    A = v["accuracy"]
    if not accuracy_module.RANGE[0] < A <= accuracy_module.RANGE[1]:
        raise OptionError(f"-accuracy {A:g} is out of range: allowed 0 (fixed steps) or {accuracy_module.RANGE_TEXT}")
    if layout is not None and layout.M > 1:
        raise OptionError("-accuracy is for one filament: an array's IVP keeps its fixed steps (-ivp_dt)")
    if v["ivp_resume"]:
        raise OptionError("-ivp_resume continues a fixed-step run: not with -accuracy, which runs its levels afresh")
    defaults = {o.name: o.default for o in IVP_OPTIONS}
    for name in FIXED_STEP_OPTIONS:
        if v[name] != defaults[name]:
            raise OptionError(f"-{name} {v[name]:g} fixes the steps: not with -accuracy, which chooses them "
                              f"(BDF{ACCURACY_ORDER}, the step halved until the estimate is within it)")
    try:
        accuracy_first_step(ivp_settings(v))
    except ValueError as err:
        raise OptionError(str(err)) from None


def run(plist, v, options_text, world):
    """The command: one filament's IVP is serial (rank 0 runs it, the other ranks wait for its outcome:
    a write that fails there stops every rank together); an array's is run by every rank, sharing the
    pairs of its mobility products, rank 0 writing."""
    layout = array_layout(v)
    if layout is not None and layout.M > 1 and world.Get_size() > 1:
        shared_ivp(plist[0], v, options_text, world)
    else:
        on_rank0(world, lambda: run_ivp(plist[0], v, options_text))
    return 0


def shared_ivp(p, v, options_text, world):
    """An array's IVP on every rank of `world`: rank 0 claims and writes the output (and resumes it),
    the others follow with its checkpoint; a stop, or a write that failed on rank 0, reaches every rank
    at the same step."""
    if world.Get_rank() == 0:
        try:
            return run_ivp(p, v, options_text, comm=world)
        except (SystemExit, OptionError, OutputBusy, FileInUse, FarmWriteFailure, SharedClaimLost):
            raise                               # a stop, a refusal, a failed write or a lost claim the others were told of
        except BaseException as err:            # during the steps: the others wait in a collective
            print(f"fila ivp: error: {err}", file=sys.stderr, flush=True)
            world.Abort(1)
    kind, what = world.bcast(None, root=0)     # rank 0's start: its refusal's status, kept, or the checkpoint
    if kind == "error":
        raise SystemExit(what)                  # rank 0 says why
    shared = SharedOutput(world)
    if kind == "kept":
        shared.settle()                         # rank 0 writes the summary
        return None
    stop = stop_request()
    try:
        run = integrate(p, ivp_settings(v), checkpoint=what, layout=array_layout(v), comm=world,
                        stop=lambda: shared.stop_asked(stop.requested))
    except (FarmWriteFailure, SharedClaimLost):
        raise
    except BaseException as err:                # rank 0 fails the same way, and says so
        print(f"fila ivp: error on rank {world.Get_rank()}: {err}", file=sys.stderr, flush=True)
        world.Abort(1)
    shared.settle()                             # rank 0's writes after the last step
    if run.stopped:
        raise SystemExit(STOPPED)
    return None


def held_writes(writer, shared):
    """The writer as integrate uses it (its frames and checkpoints), each write's failure held by the
    SharedOutput `shared` until the ranks' next stop check; None without a writer."""
    if writer is None:
        return None
    return SimpleNamespace(append=shared.held(writer.append), save_checkpoint=shared.held(writer.save_checkpoint))


def exit_status(err):
    """The exit status of a refusal before the run (main.py's): 2 bad input, 75 held elsewhere (its claim, or
    its .partial open in another process), 1 else."""
    return 2 if isinstance(err, OptionError) else 75 if isinstance(err, (OutputBusy, FileInUse)) else 1


def refusal_told(comm, err):
    """Rank 0's refusal `err` before the run, told to the other ranks of `comm` (which exit with its status);
    returns what rank 0 raises: a write that failed as FarmWriteFailure, said without aborting them."""
    comm.bcast(("error", exit_status(err)), root=0)
    return FarmWriteFailure(str(err)) if isinstance(err, WriteFailure) else err


def run_ivp(p, v, options_text, out=sys.stdout, comm=None):
    """Run the IVP of parameters p and ivp options v; returns the summary dict. With `comm` (an array's
    IVP shared by its ranks, this the first), the start is sent to the others (shared_ivp)."""
    path = v["o"]
    try:
        claim = acquire_output(path) if path else None
    except BaseException as err:
        raise err if comm is None else refusal_told(comm, err)
    try:
        return _run(p, v, options_text, out, claim, comm)
    finally:
        if claim is not None:
            claim.release()


def _prepare(p, v, options_text, tau, settings, say, fence):
    """Before the run: (the layout of an array, or None; the attributes of a finished -o kept, or None;
    the writer; the checkpoint a resume continues from)."""
    layout = array_layout(v)
    nsteps = int(round(settings.t_final / settings.dt))
    path = v["o"]
    meta = {k[4:]: val for k, val in v.items() if k.startswith("ivp_")}
    writer, checkpoint = None, None
    # a finished -o: kept if made with these settings, refused (exit 2, before the run) if with others
    identity = fingerprint(p, v, layout=layout)
    kept = finished_output(path, identity) if path and not v["overwrite"] else None
    if kept is not None:
        return layout, kept, None, None
    if path:
        partial = path + ".partial"
        if os.path.exists(partial) and not v["ivp_resume"]:
            raise StateFileError(f"{partial} holds a stopped run: continue it with -ivp_resume, or remove it to "
                                 "start afresh")
        if v["ivp_resume"] and not os.path.exists(partial):
            print(f"fila ivp: -ivp_resume: no {partial} to resume, starting afresh", file=sys.stderr)
        resumable = v["ivp_resume"] and os.path.exists(partial)
        # a longer (or shorter) -ivp_t_final continues the same trajectory exactly: the only change allowed
        writer = TrajectoryWriter(path, p, meta, options_text, tau, identity, resume=resumable,
                                  exempt=("ivp_t_final",), layout=layout if layout is not None and layout.M > 1
                                  else None, fence=fence)
        checkpoint = writer.checkpoint() if resumable else None
        if checkpoint is not None:
            if int(checkpoint["n"]) > nsteps:
                writer.close()
                raise StateFileError(f"{partial} is already at t = {float(checkpoint['t']) / tau:.6g} tau, beyond "
                                     f"-ivp_t_final {v['ivp_t_final']:g}")
            say(f"resuming {partial} at step {int(checkpoint['n'])} (t = {float(checkpoint['t']) / tau:.4g} tau)")
    return layout, None, writer, checkpoint


def _run(p, v, options_text, out, claim, comm=None):
    tau = relaxation_time(p)
    say = (lambda *a: None) if v["quiet"] else (lambda msg: print(msg, file=out, flush=True))
    say(f"fila ivp: N={p.N} f={p.f:g} kappa0={p.kappa0:g} beta={p.beta:g} frame={p.frame} "
        f"mobility={p.mobility}{' planar' if p.planar else ''}; tau = {tau:.6g} code time units")
    settings = ivp_settings(v)
    path = v["o"]
    try:
        layout, kept, writer, checkpoint = _prepare(p, v, options_text, tau, settings, say,
                                                    claim.verify if claim is not None else None)
    except BaseException as err:
        raise err if comm is None else refusal_told(comm, err)
    # on several ranks a write that fails here is held to the ranks' next check, where all stop together
    shared = SharedOutput(comm) if comm is not None else None

    def settled(last):
        """last(), this rank's writes at the end, with the other ranks waiting for its outcome."""
        return last() if shared is None else shared.settle(last)

    def save_summary(summary):
        if v["summary"]:
            write_json(v["summary"], summary, indent=1)
    if kept is not None:
        if comm is not None:
            comm.bcast(("kept", None), root=0)
        summary = json.loads(kept["summary"])
        say(f"fila ivp: {path} is finished with these settings: kept (-overwrite computes it again)")
        settled(lambda: save_summary(summary))
        return summary
    if layout is not None:
        say(f"fila ivp: an array of {layout.M} filaments ({v['array_layout']}), coupled through the fluid"
            + (f", its mobility products shared by {comm.Get_size()} ranks" if comm is not None else ""))
    if comm is not None:
        comm.bcast(("start", checkpoint), root=0)
    stop = stop_request()
    asked = (lambda: stop.requested) if shared is None else (lambda: shared.stop_asked(stop.requested))
    try:
        if v["accuracy"]:
            trajectory = integrate_to_accuracy(p, settings, v["accuracy"], log=say, stop=asked)
            if trajectory.stopped:              # nothing to resume: its levels run afresh
                if writer is not None:
                    writer.close()
                    os.remove(path + ".partial")
                say("fila ivp: stopped by signal; -accuracy runs its levels afresh, so nothing is kept")
                raise SystemExit(STOPPED)
            if writer is not None:
                steps = np.rint(trajectory.t / trajectory.summary["dt"]).astype(int)
                writer.extend(trajectory.t, steps, trajectory.q, trajectory.centres, trajectory.tip,
                              trajectory.curvature_energy)
        else:
            trajectory = integrate(p, settings, writer=writer if shared is None else held_writes(writer, shared),
                                   checkpoint=checkpoint, stop=asked, log=say, layout=layout, comm=comm)
        if trajectory.stopped:
            settled(lambda: None)               # the stop's checkpoint, written after the last check
            say(f"fila ivp: stopped by signal at step {trajectory.summary['steps']}; rerun with -ivp_resume to "
                "continue")
            raise SystemExit(STOPPED)
    except BaseException:
        if writer is not None:
            writer.close()
        raise
    summary = trajectory.summary

    def save():
        if writer is not None:
            writer.finish(summary)
            if v["xdmf"]:
                say(f"fila ivp: wrote {write_xdmf(path)[0]} (ParaView/VisIt)")
        save_summary(summary)
    settled(save)
    say(f"fila ivp: done, {summary['steps']} steps in {summary['wall_s']:.2f} s; tip = {summary['tip_final']} a; "
        f"max LTE {summary['lte_max_rad']:.2e} rad"
        + (f"; the stored states' error estimate {summary['state_error_estimate']:.1e} rad (dt = {summary['dt']:g} "
           f"tau, BDF{summary['order']})" if "state_error_estimate" in summary else "")
        + (f"; wrote {path}" if path else ""))
    return summary
