"""Bad input to fila plot and to the diagram script: one line on stderr naming the file, status 2 (plot),
no traceback; the diagram script never truncates or replaces its outputs with a failed or skipped run."""
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_fila

SCRIPT = os.path.join(ROOT, "scripts", "bifurcation_diagrams.sh")
FILA = os.path.join(os.path.dirname(sys.executable), "fila")


@pytest.fixture
def bad(tmp_path):
    """Files that no plot can draw: a foreign HDF5 file, a truncated one, text, a missing path."""
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["x"] = np.arange(5.0)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(b"\x89HDF\r\n")
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5\n")
    return {"foreign": foreign, "truncated": truncated, "text": text, "missing": tmp_path / "missing.h5"}


def assert_one_line(res, path, status=2):
    err = res.stderr.strip()
    assert res.returncode == status, res.stdout + res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    assert err and len(err.splitlines()) == 1, res.stderr
    assert str(path) in err, res.stderr
    return err


CASES = [(what, case) for what in (None, "bifurcation") for case in ("foreign", "truncated", "text", "missing")]
CASES += [(what, case) for what in ("trajectory", "eigenvector", "spectrum", "shapes", "phase", "frequency", "mu",
                                    "animation") for case in ("foreign", "truncated")]


@pytest.mark.parametrize("what, case", CASES)
def test_unreadable_or_foreign_file(tmp_path, bad, what, case):
    res = run_fila("plot", *([what] if what else []), bad[case], "-o", tmp_path / "x.png")
    err = assert_one_line(res, bad[case])
    assert err.startswith(f"fila plot {what}:" if what else "fila plot:")
    assert "(expected " in err
    assert not (tmp_path / "x.png").exists()


def test_bifurcation_names_the_bad_file_among_several(tmp_path, bad):
    res = run_fila("plot", "bifurcation", f"{bad['missing']}=steady", bad["foreign"], "-o", tmp_path / "x.png")
    err = assert_one_line(res, bad["missing"])
    assert "no such file" in err and "branch file" in err


@pytest.fixture(scope="module")
def spectrum(tmp_path_factory):
    out = tmp_path_factory.mktemp("spectrum") / "s.h5"
    run_fila("spectrum", "-fil_N", 6, "-fil_f", 1, "-eps_nev", 2, "-o", out, "-quiet", check=0)
    with h5py.File(out, "r") as fh:
        nev = fh["points/000000/eigenvectors"].shape[0]
    return out, nev


def test_eigenvector_index_out_of_range(tmp_path, spectrum):
    path, nev = spectrum
    res = run_fila("plot", "eigenvector", path, "-k", 99, "-o", tmp_path / "e.png")
    err = assert_one_line(res, path)
    assert "-k 99 is out of range" in err and f"{nev} eigenvectors (allowed 0..{nev - 1})" in err
    res = run_fila("plot", "eigenvector", path, "-k", -1, "-o", tmp_path / "e.png")
    assert "-k -1 is out of range" in assert_one_line(res, path)
    res = run_fila("plot", "eigenvector", path, "-point", 3, "-o", tmp_path / "e.png")
    assert "-point 3 is out of range" in assert_one_line(res, path)
    assert not (tmp_path / "e.png").exists()
    run_fila("plot", "eigenvector", path, "-k", nev - 1, "-o", tmp_path / "e.png", check=0)   # the last one draws
    assert (tmp_path / "e.png").stat().st_size > 10000


def test_a_file_of_another_kind(tmp_path, spectrum):
    path, _ = spectrum
    for what in ("bifurcation", "frequency", "trajectory", "phase"):
        res = run_fila("plot", what, path, "-o", tmp_path / "x.png")
        err = assert_one_line(res, path)
        assert "is a points file" in err and "(expected a " in err
    res = run_fila("plot", "spectrum", path, "-o", tmp_path / "x.png")    # one point: not a sweep
    assert "at least two" in assert_one_line(res, path)
    res = run_fila("plot", "eigenvector", path, "-o", tmp_path / "x.xyz")
    assert "cannot write .xyz" in assert_one_line(res, tmp_path / "x.xyz")


def test_damaged_file_of_the_right_kind(tmp_path, spectrum):
    path, _ = spectrum
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(path.read_bytes())
    with h5py.File(damaged, "a") as fh:
        del fh["points/000000/q"]
    res = run_fila("plot", "shapes", damaged, "-o", tmp_path / "x.png")
    assert "no converged steady states" in assert_one_line(res, damaged)
    with h5py.File(damaged, "a") as fh:
        fh.attrs["format"] = "fila_petsc/branch/1"           # claims to be a branch file: is none
    res = run_fila("plot", "bifurcation", damaged, "-o", tmp_path / "x.png")
    assert "expected a complete branch file" in assert_one_line(res, damaged)


def run_script(cwd, out):
    env = dict(os.environ, FILA=FILA, PYTHON=sys.executable)
    return subprocess.run(["bash", SCRIPT, str(out)], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_diagram_script_with_no_branch_files_keeps_the_table(tmp_path):
    (tmp_path / "results").mkdir()
    out = tmp_path / "diagrams"
    out.mkdir()
    table = out / "bifurcations.md"
    table.write_text("| the table of an earlier run |\n")
    res = run_script(tmp_path, out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert table.read_text() == "| the table of an earlier run |\n"
    assert "skipped study3_kappa0_0: missing results/study3_steady_k000.h5 results/study3_periodic_k0.h5 " \
           "results/study3_whirling_k0.h5" in res.stdout
    assert "bifurcations.md: missing results/study3_steady_k000.h5" in res.stdout
    assert "skipped bifurcations.md" in res.stdout
    assert sorted(os.listdir(out)) == ["bifurcations.md"]          # no temporary files, no figures


def test_diagram_script_failures_keep_the_old_files(tmp_path, bad):
    results = tmp_path / "results"
    results.mkdir()
    for name in ("study3_steady_k000", "study3_periodic_k0", "study3_whirling_k0"):
        (results / f"{name}.h5").write_bytes(bad["foreign"].read_bytes())      # there, but not branch files
    out = tmp_path / "diagrams"
    out.mkdir()
    (out / "bifurcations.md").write_text("old table\n")
    (out / "study3_kappa0_0.png").write_bytes(b"old figure")
    res = run_script(tmp_path, out)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    assert (out / "bifurcations.md").read_text() == "old table\n"
    assert (out / "study3_kappa0_0.png").read_bytes() == b"old figure"
    assert "FAILED study3_kappa0_0" in res.stderr and "FAILED bifurcations.md" in res.stderr
    assert "results/study3_steady_k000.h5: has no format attribute" in res.stderr
    assert "skipped study3_kappa0_pi2: missing" in res.stdout                 # the others still tried
    assert sorted(os.listdir(out)) == ["bifurcations.md", "study3_kappa0_0.png"]
