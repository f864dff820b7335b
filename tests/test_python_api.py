"""The Python API (fila_petsc.open, fila_petsc.run): the example of docs/python.md runs as written, every
kind of result file opens, and bad input raises FilaError with the command line's message."""
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from fila_petsc.io.sweep_file import COLUMNS, write_map


def test_the_documented_example_runs(tmp_path):
    text = open(os.path.join(ROOT, "docs", "python.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "docs/python.md has no python block"
    script = tmp_path / "example.py"
    script.write_text("\n".join(blocks))
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 fila steady: -fil_N 1 is out of range: allowed >= 2" in res.stdout
    assert re.search(r"hopf at f = 35\.\d+: 0 -> \d unstable", res.stdout), res.stdout


def test_open_a_phase_map_and_refuse_a_foreign_file(tmp_path):
    import fila_petsc
    rows = [{**{k: 1.0 for k in COLUMNS}, "f": f, "label": "whirling", "point_file": f"p{k:05d}.h5"}
            for k, f in enumerate((40.0, 45.0))]
    write_map(str(tmp_path / "map.h5"), rows, ["f"], "", {}, True)
    m = fila_petsc.open(tmp_path / "map.h5")
    assert m.kind == "phase_map" and m.command == "sweep" and m.states is None
    assert list(m.measures["label"]) == ["whirling"] * 2 and np.array_equal(m.measures["f"], [40, 45])
    import h5py
    with h5py.File(tmp_path / "other.h5", "w") as fh:
        fh.attrs["format"] = "somebody/else"
    with pytest.raises(ValueError, match="not a fila result file"):
        fila_petsc.open(tmp_path / "other.h5")


def test_bad_command_and_option_list(tmp_path):
    # in a subprocess: MPI initialised in the test process would leak its environment into later mpiexec runs
    script = tmp_path / "bad.py"
    script.write_text("""
import fila_petsc
for command, options in [("plot", {}), ("steady", ["40"]), ("steady", {"fil_ff": 3})]:
    try:
        fila_petsc.run(command, options)
    except fila_petsc.FilaError as err:
        print(err.status, err)
""")
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "2 fila: 'plot' is not a solver command: allowed ivp | steady | orbit | continue | spectrum | sweep | torus "
        "| bisect",
        "2 fila steady: '40' is not an option name (expected -name [value])",
        "2 fila steady: unknown option(s): -fil_ff (did you mean -fil_f?); run with -help for the list; solver "
        "options go under -steady_snes_, -steady_ksp_, -steady_pc_, -eps_, -st_, -bv_, -ds_, -rg_"]
