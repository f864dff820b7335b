"""Every options file in options/ is one its command accepts: known option names and values in their
ranges (the command a file is for is the one its header runs it with). The start files they name are
results of other runs and are not read here."""
import importlib
import re
from pathlib import Path

import pytest

from fila_petsc.cli.main import COMMANDS
from fila_petsc.cli.options import check_unknown, read_options
from fila_petsc.petsc_env import initialize

ROOT = Path(__file__).resolve().parent.parent
FILES = sorted((ROOT / "options").glob("*.opts"))


def command_of(path):
    """The command the file's header runs it with (`fila CMD ... -options_file options/NAME`; the slurm
    script's last argument for the cluster files; ivp for the default case)."""
    text = path.read_text()
    m = re.search(rf"fila (\w+) [^\n]*-options_file options/{re.escape(path.name)}", text)
    if m:
        return m.group(1)
    m = re.search(rf"slurm_continue\.sh options/{re.escape(path.name)} \S+ (\w+)", text)
    return m.group(1) if m else "ivp"


def test_every_file_names_its_command():
    assert len(FILES) > 30
    assert all(command_of(p) in COMMANDS for p in FILES)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_options_file_is_accepted_by_its_command(path):
    PETSc = initialize(["test"])
    cmd = importlib.import_module(f"fila_petsc.cli.{COMMANDS[command_of(path)][0]}")
    db = PETSc.Options()
    for key in list(db.getAll()):
        db.delValue(key)
    try:
        db.insertString(f"-options_file {path}")
        check_unknown(db, cmd.OPTIONS, cmd.SOLVER_PREFIXES)
        read_options(db, cmd.OPTIONS, cmd.SWEEPABLE)
    finally:
        for key in list(db.getAll()):
            db.delValue(key)
