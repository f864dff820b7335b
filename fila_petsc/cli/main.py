"""The `fila` command: `fila <command> [PETSc options]`, also under mpiexec.

Every command module exports OPTIONS, HELP_GROUPS, SWEEPABLE, SOLVER_PREFIXES, INIT_FILE (the option
naming a start file whose stored model parameters fill the unset -fil_* options, or None), APPENDS
(the (input, output) option pairs that may name one file: a run that extends its input),
validate(values, plist) and run(plist, values, options_text, world) -> exit status; a command whose -o
is one file written at the end exports output_identity(plist, values), the fingerprint it stores there
(None: not checked), and the -overwrite option. Everything that can be checked is checked here before
the first solve; errors reach the user as one line."""
import errno
import importlib
import os
import sys

from mpi4py import MPI

from ..integrate.bdf import StepFailure
from ..io.claims import ClaimLost
from ..io.hdf5 import FileInUse, StateFileError
from ..io import storage
from ..io.storage import WriteFailure
from ..io.identity import IdentityMismatch
from ..model.params import ParameterError
from ..petsc_env import finalize, initialize, petsc_message
from ..solvers.newton import SolveFailure
from ..states.dense import SteadyFailure
from .checks import distinct_files, inherit_model, outputs, replaceable_output
from .farm import BUSY, FarmWriteFailure, OutputBusy, SharedClaimLost
from .options import OptionError, check_options_files, check_size, check_unknown, help_text, model_params_list, \
    read_options
from .signals import install
from .solver_options import check_solver_options

# command -> (its module in cli/, what it does); `plot` and `export` are no solver commands (no PETSc)
COMMANDS = {
    "ivp": ("ivp", "initial-value problem (BDF2), HDF5 trajectory and JSON summary"),
    "steady": ("steady", "steady states by matrix-free SNES"),
    "orbit": ("orbit", "periodic orbit by single or multiple shooting (SNES), Floquet multipliers (SLEPc)"),
    "continue": ("continue_", "pseudo-arclength continuation of steady/periodic branches, bifurcations located"),
    "spectrum": ("spectrum", "steady states and their rightmost eigenvalues (SLEPc)"),
    "sweep": ("sweep", "IVPs over a grid of (kappa0, beta, f) until settled, each state classified: the phase map"),
    "torus": ("torus", "quasi-periodic state as an invariant circle of the time-T map (SNES), followed in a parameter"),
    "bisect": ("bisect", "edge tracking between two attractors; a periodic edge state converged (orbit, Floquet)"),
    "plot": ("plot", "figures: fila plot trajectory|eigenvector|spectrum|bifurcation|phase|frequency|mu|shapes|"
                     "animation FILE... [-o PNG]"),
    "export": ("export", "files for other tools: fila export xdmf FILE.h5 [-o OUT.xdmf] (ParaView/VisIt: the "
                         "filament per frame or branch point)"),
}
NO_PETSC = ("plot", "export")
HELPS = ("-h", "-help", "--help")


def usage():
    lines = ["usage: fila <command> [options]   (-help after a command lists its options)", "commands:"]
    lines += [f"  {name:<9} {text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def _options_text(db):
    return "\n".join(f"-{k} {v}".rstrip() for k, v in sorted(db.getAll().items()))


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in HELPS:
        print(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"fila: unknown command {name!r}\n{usage()}", file=sys.stderr)
        return 2
    if name in NO_PETSC:
        return importlib.import_module(f".{COMMANDS[name][0]}", __package__).main(rest)
    try:
        check_options_files(rest)
    except OptionError as err:
        print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    PETSc = initialize([f"fila {name}"] + [a for a in rest if a not in HELPS])
    install()                            # before any work, on every rank, for the whole run
    world = PETSc.COMM_WORLD.tompi4py()
    try:
        status = _command(PETSc, world, name, rest)
    finally:
        finalize(world, collect=not storage.abandoned)
    if storage.abandoned:            # after a failed write HDF5 would crash freeing its objects at exit
        sys.stdout.flush()
        sys.stderr.flush()
        MPI.Finalize()               # what the interpreter's exit would do: mpiexec sees a proper end
        os._exit(status)
    return status


def run_in_process(name, argv):
    """`fila NAME ARGV...` inside this process, for library use (fila_petsc.run); returns the exit status.

    PETSc is initialised once per process and not finalised here (the process may run more commands), so
    the options database is emptied and filled with ARGV for each run, in ARGV's order (an -options_file
    inserted where it stands, as PETSc does on the command line); no signal handler is installed, so that
    Ctrl-C stays a KeyboardInterrupt of the caller. The checks and messages are the command line's."""
    if name not in COMMANDS or name in NO_PETSC:
        allowed = " | ".join(n for n in COMMANDS if n not in NO_PETSC)
        print(f"fila: {name!r} is not a solver command: allowed {allowed}", file=sys.stderr)
        return 2
    try:
        check_options_files(argv)
        pairs = _option_pairs(argv)
    except OptionError as err:
        print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    PETSc = initialize([f"fila {name}"])
    db = PETSc.Options()
    try:
        for key in list(db.getAll()):
            db.delValue(key)
        for key, value in pairs:
            if key == "options_file":
                db.insertString(f"-options_file {value}")
            else:
                db.setValue(key, value)
        return _command(PETSc, PETSc.COMM_WORLD.tompi4py(), name, argv)
    finally:
        for key in list(db.getAll()):        # nothing of this run reaches the caller's own PETSc objects
            db.delValue(key)


def _option_pairs(argv):
    """[(name, value or None)] of a PETSc-style argument list: a name is '-word' (not a negative number),
    its value the next argument unless that is a name."""
    def is_name(arg):
        if not arg.startswith("-") or len(arg) < 2:
            return False
        try:
            float(arg)
        except ValueError:
            return True
        return False

    pairs, k = [], 0
    while k < len(argv):
        if not is_name(argv[k]):
            raise OptionError(f"{argv[k]!r} is not an option name (expected -name [value])")
        value = argv[k + 1] if k + 1 < len(argv) and not is_name(argv[k + 1]) else None
        pairs.append((argv[k][1:], value))
        k += 1 if value is None else 2
    return pairs


def _command(PETSc, world, name, rest):
    cmd = importlib.import_module(f".{COMMANDS[name][0]}", __package__)
    rank0 = world.Get_rank() == 0
    if any(a in HELPS for a in rest):
        if rank0:
            print(help_text(name, cmd.HELP_GROUPS))
        return 0
    db = PETSc.Options()
    try:
        check_unknown(db, cmd.OPTIONS, cmd.SOLVER_PREFIXES)
        values = read_options(db, cmd.OPTIONS, cmd.SWEEPABLE)
        taken = inherit_model(values, db, cmd.INIT_FILE) if cmd.INIT_FILE else []
        size_note = check_size(values)
        plist = model_params_list(values)
        distinct_files(values, cmd.OPTIONS, cmd.APPENDS)
        cmd.validate(values, plist)
        outputs(values)
        if hasattr(cmd, "output_identity"):
            replaceable_output(values["o"], cmd.output_identity(plist, values), values["overwrite"])
        check_solver_options(db, cmd.SOLVER_PREFIXES)
    except OptionError as err:
        if rank0:
            print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    except ParameterError as err:       # the model names its parameter; the option is -fil_ and that name
        if rank0:
            print(f"fila {name}: -fil_{err}", file=sys.stderr)
        return 2
    if size_note and rank0:
        print(f"fila {name}: {size_note}", file=sys.stderr, flush=True)
    if taken and rank0 and not values["quiet"]:
        print(f"fila {name}: from {values[cmd.INIT_FILE]}: " +
              ", ".join(f"-{k} {v}" for k, v in taken) + " (not given here)", flush=True)
    try:
        return cmd.run(plist, values, _options_text(db), world)
    except OptionError as err:
        if rank0:
            print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    except SharedClaimLost as err:      # raised by every rank together, the output another job's now
        if rank0:
            print(f"fila {name}: {err}", file=sys.stderr)
        return BUSY
    except (OutputBusy, ClaimLost, FileInUse) as err:     # the work is another job's
        print(f"fila {name}: {err}", file=sys.stderr)
        return BUSY
    except FarmWriteFailure as err:     # raised by every rank together: none is left to abort
        if rank0:
            print(f"fila {name}: error: {err}", file=sys.stderr)
        return 1
    except StepFailure as err:
        print(f"fila {name}: error: {err} (the time step: -ivp_dt for IVPs, -orbit_steps per period for orbits)",
              file=sys.stderr)
        return _fail(world)
    except (StateFileError, IdentityMismatch, WriteFailure, SteadyFailure, SolveFailure, ArithmeticError,
            ValueError) as err:
        print(f"fila {name}: error: {err}", file=sys.stderr)
        return _fail(world)
    except PETSc.Error as err:
        print(f"fila {name}: PETSc error: {petsc_message(err)}", file=sys.stderr)
        return _fail(world)
    except OSError as err:
        code = errno.errorcode.get(err.errno, "")
        where = f"{err.filename}: " if err.filename else ""
        print(f"fila {name}: error: {where}{code + ' ' if code else ''}({err.strerror or err})", file=sys.stderr)
        return _fail(world)


def _fail(world):
    """A run-time failure on one rank of several cannot wait for the others' collectives: abort them."""
    if world.Get_size() > 1:
        world.Abort(1)
    return 1


if __name__ == "__main__":
    sys.exit(main())
