"""The `fila` command: `fila <command> [PETSc options]`, also under mpiexec."""
import sys

from ..io.hdf5 import StateFileError
from ..model.params import ParameterError
from ..states.dense import SteadyFailure
from ..integrate.bdf2 import StepFailure
from .options import OptionError, check_unknown, help_text, model_params, read_options

COMMANDS = {"ivp": "initial-value problem (BDF2), HDF5 trajectory and JSON summary",
            "plot": "figures from a result file: fila plot [trajectory] FILE [-o PNG]"}


def usage():
    lines = ["usage: fila <command> [options]   (-help after a command lists its options)", "commands:"]
    lines += [f"  {name:<8} {text}" for name, text in COMMANDS.items()]
    return "\n".join(lines)


def _options_text(db):
    return "\n".join(f"-{k} {v}".rstrip() for k, v in sorted(db.getAll().items()))


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "-help", "--help"):
        print(usage())
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"fila: unknown command {command!r}\n{usage()}", file=sys.stderr)
        return 2
    if command == "plot":
        from .plot import main as plot_main
        return plot_main(rest)
    from ..petsc_env import import_petsc
    from .ivp import HELP_GROUPS, OPTIONS, run, validate
    wants_help = any(a in ("-h", "-help", "--help") for a in rest)
    PETSc = import_petsc([f"fila {command}"] + [a for a in rest if a not in ("-h", "-help", "--help")])
    if wants_help:
        if PETSc.COMM_WORLD.rank == 0:
            print(help_text(command, HELP_GROUPS))
        return 0
    db = PETSc.Options()
    try:
        check_unknown(db, OPTIONS)
        values = read_options(db, OPTIONS)
        validate(values)
        params = model_params(values)
    except (OptionError, ParameterError) as err:
        if PETSc.COMM_WORLD.rank == 0:
            print(f"fila {command}: {err}", file=sys.stderr)
        return 2
    if PETSc.COMM_WORLD.rank != 0:
        return 0  # an IVP is serial: rank 0 runs it, other ranks have nothing to do
    try:
        run(params, values, _options_text(db))
    except (StateFileError, SteadyFailure, StepFailure, ArithmeticError, ValueError) as err:
        print(f"fila {command}: error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
