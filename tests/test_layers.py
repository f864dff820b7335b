"""The import-layer contract (docs/architecture.md): every import in the package, function-level ones
included, goes to a layer allowed for the importing one; the NumPy references are test oracles only."""
import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "fila_petsc"
EXTERNAL_PETSC = ("petsc4py", "slepc4py", "mpi4py")

# layer -> the package layers it may import (itself always); "root" is fila_petsc/__init__ (__version__)
ALLOWED = {
    "model": {"root", "_core"},
    "integrate": {"model", "_core"},
    "solvers": {"petsc_env"},
    "problems": {"model", "integrate", "solvers"},
    "states": {"model", "integrate", "solvers", "problems", "io"},
    "spectra": {"model", "solvers", "problems", "states", "petsc_env"},
    "continuation": {"model", "solvers", "problems", "states", "spectra"},
    "attractors": {"model", "integrate", "states"},
    "io": {"root", "model", "linalg"},
    "petsc_env": set(),
    # the core's LAPACK, found through petsc4py's compiled module as a library (no PETSc initialised)
    "linalg": {"_core", "petsc_env"},
    # the workflows as calls that return results: everything below, nothing of the command line
    "drivers": {"root", "model", "integrate", "solvers", "problems", "states", "spectra", "continuation",
                "attractors", "io", "petsc_env"},
    "cli": {"root", "model", "integrate", "solvers", "problems", "states", "spectra", "continuation",
            "attractors", "drivers", "io", "petsc_env"},
    # fila_petsc.open/run: results read by io, commands run through the command line's own option
    # reading and checks (cli), so that Python and the command line cannot drift apart
    # the drivers' calls (and solvers' SolveFailure, what they raise)
    "api": {"root", "cli", "drivers", "io", "model", "solvers"},
}
# single modules a layer may import besides its layers': io stores the points of problems in branch files
# (problems/point.py: dataclasses, nothing of the numerics)
ALLOWED_MODULES = {"io": ("fila_petsc.problems.point",)}
NO_PETSC = ("model", "integrate", "io", "attractors", "problems", "api")


def layer_of(module):
    """'fila_petsc.spectra.floquet' -> 'spectra'; 'fila_petsc' -> 'root'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and not parts[1].startswith("__") else "root"


def imports(path):
    """(absolute module, line) of every import in the file, relative ones resolved."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for alias in node.names:                # a name may be a module: from ..model import filament_ref
                yield f"{target}.{alias.name}", node.lineno


SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__main__.py")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_respects_the_layers(path):
    own = layer_of(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
    if own == "root":
        return
    bad = []
    for module, line in imports(path):
        top = module.split(".")[0]
        if top == "fila_petsc":
            target = layer_of(module)
            one_allowed = any(module == m or module.startswith(m + ".") for m in ALLOWED_MODULES.get(own, ()))
            if target != own and target not in ALLOWED[own] and not one_allowed:
                bad.append(f"line {line}: {module} ({own} may import {sorted(ALLOWED[own])})")
            if any(part.endswith("_ref") for part in module.split(".")) and not path.name.endswith("_ref.py"):
                bad.append(f"line {line}: {module} is a test oracle, not for production code")
        elif own in NO_PETSC and top in EXTERNAL_PETSC:
            bad.append(f"line {line}: {module} ({own} does not use PETSc or MPI)")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_only_io_opens_hdf5_files(path):
    # io/ owns the file layouts: an HDF5 reader anywhere else would be a second, drifting copy of one
    if layer_of(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)) == "io":
        return
    bad = [f"line {line}: {module} (only fila_petsc/io/ opens HDF5 files: use its readers)"
           for module, line in imports(path) if module.split(".")[0] == "h5py"]
    assert not bad, "\n".join(bad)


def test_the_contract_sees_function_level_and_relative_imports(tmp_path):
    # the walker itself: a function-level relative import of cli from spectra is found and resolved
    source = PACKAGE / "spectra" / "_probe_for_test.py"
    source.write_text("def f():\n    from ..cli.states import x\n")
    try:
        assert ("fila_petsc.cli.states.x", 2) in list(imports(source))
    finally:
        source.unlink()


def test_no_command_imports_another():
    """Each command asks the layers below (drivers for its workflow, cli/groups.py for shared options);
    what two commands share lives below them, not in one of them."""
    from fila_petsc.cli.main import COMMANDS
    commands = {module for module, _ in COMMANDS.values()}
    bad = []
    for name in sorted(commands):
        path = PACKAGE / "cli" / f"{name}.py"
        for module, line in imports(path):
            parts = module.split(".")
            if parts[:2] == ["fila_petsc", "cli"] and len(parts) > 2 and parts[2] in commands - {name}:
                bad.append(f"cli/{name}.py line {line}: {module}")
    assert not bad, "\n".join(bad)


def test_the_layer_sizes_in_the_architecture_page_are_current():
    """docs/architecture.md's table of layer sizes is what scripts/layer_sizes.py measures (within 15 %)."""
    import subprocess
    import sys
    root = PACKAGE.parent
    res = subprocess.run([sys.executable, str(root / "scripts" / "layer_sizes.py"), "--check",
                          str(root / "docs" / "architecture.md")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_every_problem_offers_the_declared_interface():
    """SteadyProblem, PeriodicProblem and TorusProblem are Problems (problems/interface.py), the first
    two NewtonProblems too, each method with the declared parameter names, in order (what continuation
    and the state solvers call them with)."""
    import inspect

    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.interface import NewtonProblem, Problem
    from fila_petsc.problems.periodic import PeriodicProblem
    from fila_petsc.problems.steady import SteadyProblem
    from fila_petsc.problems.torus import TorusProblem

    params = FilamentParams(N=4, f=10.0)
    torus = TorusProblem(params, Filament(params).upright(), 5)
    problems = {SteadyProblem(params): NewtonProblem, PeriodicProblem(params, steps=20): NewtonProblem,
                torus: Problem}
    for problem, protocol in problems.items():
        assert isinstance(problem, protocol), type(problem).__name__
        for name, declared in vars(protocol).items():
            if callable(declared) and not name.startswith("_"):
                offered = list(inspect.signature(getattr(problem, name)).parameters)
                assert offered == list(inspect.signature(declared).parameters)[1:], (type(problem).__name__, name)
    assert not isinstance(torus, NewtonProblem)          # a torus is solved by its own assembled Newton
