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
    "cli": {"root", "model", "integrate", "solvers", "problems", "states", "spectra", "continuation",
            "attractors", "io", "petsc_env"},
    # fila_petsc.open/run: results read by io, commands run through the command line's own option
    # reading and checks (cli), so that Python and the command line cannot drift apart
    "api": {"root", "cli", "io"},
}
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
            if target != own and target not in ALLOWED[own]:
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
