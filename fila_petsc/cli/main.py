"""The `fila` command: `fila <command> [PETSc options]`, also under mpiexec."""
import sys
from dataclasses import dataclass

from ..integrate.bdf2 import StepFailure
from ..io.hdf5 import StateFileError
from ..model.params import ParameterError
from ..states.dense import SteadyFailure
from .options import (MODEL_OPTIONS, OUTPUT_OPTIONS, OptionError, check_unknown, help_text, model_params_list,
                      read_options)


@dataclass
class Command:
    options: list
    help_groups: list
    sweepable: tuple = ()
    solver_prefixes: tuple = ()


def _commands():
    from . import bisect, continue_, ivp, orbit, states, sweep
    steady_groups = [("model (f, kappa0, beta take a:b:step or v1,v2 lists)", MODEL_OPTIONS),
                     ("steady state (SNES options under -steady_)", states.STEADY_OPTIONS)]
    return {
        "ivp": Command(ivp.OPTIONS, ivp.HELP_GROUPS),
        "orbit": Command(orbit.OPTIONS, orbit.HELP_GROUPS, (), orbit.SOLVER_PREFIXES),
        "continue": Command(continue_.OPTIONS, continue_.HELP_GROUPS, continue_.SWEEPABLE, continue_.SOLVER_PREFIXES),
        "bisect": Command(bisect.OPTIONS, bisect.HELP_GROUPS, (), bisect.SOLVER_PREFIXES),
        "sweep": Command(sweep.OPTIONS, sweep.HELP_GROUPS, sweep.SWEEPABLE),
        "steady": Command(MODEL_OPTIONS + states.STEADY_OPTIONS + OUTPUT_OPTIONS,
                          steady_groups + [("output", OUTPUT_OPTIONS)], states.SWEEPABLE, states.SOLVER_PREFIXES),
        "spectrum": Command(MODEL_OPTIONS + states.STEADY_OPTIONS + states.SPECTRUM_OPTIONS + OUTPUT_OPTIONS,
                            steady_groups + [("spectrum (SLEPc options under -eps_, -st_)", states.SPECTRUM_OPTIONS),
                                             ("output", OUTPUT_OPTIONS)],
                            states.SWEEPABLE, states.SOLVER_PREFIXES),
    }


NAMES = {"ivp": "initial-value problem (BDF2), HDF5 trajectory and JSON summary",
         "steady": "steady states by matrix-free SNES",
         "orbit": "periodic orbit by shooting (SNES) from an IVP file, Floquet multipliers (SLEPc)",
         "continue": "pseudo-arclength continuation of steady/periodic branches, bifurcations located",
         "spectrum": "steady states and their rightmost eigenvalues (SLEPc)",
         "sweep": "IVPs over a grid of (kappa0, beta, f) until settled, each state classified: the phase map",
         "bisect": "edge tracking between two attractors; a periodic edge state converged (orbit, Floquet)",
         "plot": "figures: fila plot trajectory|eigenvector|spectrum|bifurcation|phase|frequency|mu|shapes|"
                 "animation FILE... [-o PNG]"}


def usage():
    lines = ["usage: fila <command> [options]   (-help after a command lists its options)", "commands:"]
    lines += [f"  {name:<9} {text}" for name, text in NAMES.items()]
    return "\n".join(lines)


def _options_text(db):
    return "\n".join(f"-{k} {v}".rstrip() for k, v in sorted(db.getAll().items()))


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "-help", "--help"):
        print(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in NAMES:
        print(f"fila: unknown command {name!r}\n{usage()}", file=sys.stderr)
        return 2
    if name == "plot":
        from .plot import main as plot_main
        return plot_main(rest)
    from ..petsc_env import import_petsc
    helps = ("-h", "-help", "--help")
    PETSc = import_petsc([f"fila {name}"] + [a for a in rest if a not in helps])
    world = PETSc.COMM_WORLD.tompi4py()
    cmd = _commands()[name]          # imports the solver modules: after PETSc has its options
    from ..states.steady import SolveFailure
    if any(a in helps for a in rest):
        if world.Get_rank() == 0:
            print(help_text(name, cmd.help_groups))
        return 0
    db = PETSc.Options()
    try:
        check_unknown(db, cmd.options, cmd.solver_prefixes)
        values = read_options(db, cmd.options, cmd.sweepable)
        plist = model_params_list(values)
        if name == "ivp":
            from .ivp import validate
            validate(values)
        elif name == "orbit":
            from .orbit import validate
            validate(values)
        elif name == "continue":
            from .continue_ import validate
            validate(values, plist)
        elif name == "sweep":
            from .sweep import validate
            validate(values)
        elif name == "bisect":
            from .bisect import validate
            validate(values)
        else:
            from .states import validate
            validate(values, name)
    except (OptionError, ParameterError) as err:
        if world.Get_rank() == 0:
            print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    try:
        if name == "ivp":
            if world.Get_rank() != 0:
                return 0  # an IVP is serial: rank 0 runs it, other ranks have nothing to do
            from .ivp import run
            run(plist[0], values, _options_text(db))
            return 0
        if name == "orbit":
            from .orbit import run
            return run(plist[0], values, _options_text(db), world)
        if name == "continue":
            from .continue_ import run
            return run(plist, values, _options_text(db), world)
        if name == "sweep":
            from .sweep import run
            return run(plist, values, _options_text(db), world)
        if name == "bisect":
            from .bisect import run
            return run(plist[0], values, _options_text(db), world)
        from .states import run
        return run(name, plist, values, _options_text(db), world)
    except OptionError as err:
        if world.Get_rank() == 0:
            print(f"fila {name}: {err}", file=sys.stderr)
        return 2
    except (StateFileError, SteadyFailure, SolveFailure, StepFailure, ArithmeticError, ValueError) as err:
        print(f"fila {name}: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
