"""The fila command end to end: outputs, errors before work, resume after a kill, MPI."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from conftest import run_fila

SHORT = ["-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 0.3, "-ivp_dt", 0.005, "-ivp_output_dt", 0.05]


def test_ivp_writes_trajectory_summary_and_plot(tmp_path):
    h5, js, png = tmp_path / "r.h5", tmp_path / "r.json", tmp_path / "r.png"
    opts = tmp_path / "case.opts"
    opts.write_text("-fil_N 10\n-fil_f 40\n-ivp_t_final 0.3\n-ivp_dt 0.01\n")
    run_fila("ivp", "-options_file", opts, "-ivp_dt", 0.005, "-o", h5, "-summary", js, check=0)
    s = json.loads(js.read_text())
    for key in ("tau", "t_final", "tip_final", "steps", "wall_s"):
        assert key in s
    assert s["steps"] == 60                                   # the command line overrode the file
    assert s["t_final"] == pytest.approx(0.3)
    with h5py.File(h5) as fh:
        assert fh.attrs["complete"] and fh.attrs["tau"] == s["tau"]
        assert "-ivp_dt 0.005" in fh.attrs["options"]
        assert fh["params"].attrs["N"] == 10 and fh["params"].attrs["f"] == 40
        tr = fh["trajectory"]
        assert tr["q"].shape == (7, 10, 4) and tr["tip"].shape == (7, 3)
        assert np.allclose(tr["tip"][-1], s["tip_final"])
        assert {"petsc", "lapack"} <= set(json.loads(fh.attrs["versions"]))
    assert not os.path.exists(str(h5) + ".partial")
    res = run_fila("plot", "trajectory", h5, "-o", png, check=0)
    assert png.stat().st_size > 10000, res.stdout


def test_help_lists_options_with_defaults_units_ranges():
    res = run_fila("ivp", "-help", check=0)
    for text in ("-fil_kappa0", "-ivp_t_final", "default 30.0; unit tau", "allowed > 0", "rpy-wall | rpy | local"):
        assert text in res.stdout


@pytest.mark.parametrize("args, text", [
    (["-fil_N", 1], "-fil_N 1 is out of range"),
    (["-fil_a", 0], "-fil_a 0.0 is out of range"),
    (["-fil_beta", -2], "-fil_beta -2.0 is out of range"),
    (["-ivp_dt", -0.1], "-ivp_dt -0.1 is out of range"),
    (["-fil_mobility", "oseen"], "-fil_mobility 'oseen' unknown: allowed rpy-wall | rpy | local"),
    (["-fil_kapa0", 1], "did you mean -fil_kappa0"),
    (["-fil_f", "forty"], "-fil_f 'forty': expected float"),
    (["-fil_dL", 1.5], "-fil_dL 1.5 must be >= 2 a"),                  # checked by the model, named by the CLI
])
def test_bad_input_is_reported_before_work(args, text):
    res = run_fila("ivp", *args, "-ivp_t_final", 1000)
    assert res.returncode == 2 and text in res.stderr, res.stderr
    assert "tau =" not in res.stdout                          # no work started


@pytest.mark.parametrize("command, args, text", [
    # ranges are declared once, with the option: constants, and bounds set by another option
    ("orbit", ["-orbit_init_file", "x.h5", "-accuracy", 0.01], "-accuracy 0.01 is out of range: allowed (0, 1e-3]"),
    ("orbit", ["-orbit_init_file", "x.h5", "-orbit_steps", 5], "-orbit_steps 5 is out of range: allowed >= 10, or 0"),
    ("spectrum", ["-spectrum_fd_step", 0.5], "-spectrum_fd_step 0.5 is out of range: allowed (0, 0.01]"),
    ("sweep", ["-o", "m.h5", "-sweep_t_min", 1], "-sweep_t_min 1.0 is out of range: allowed >= -sweep_window (5.0)"),
    ("continue", ["-cont_end", 40, "-o", "c.h5", "-cont_nev", 1], "-cont_nev 1 is out of range: allowed >= 2"),
    # the doubling that keeps the unstable count exact is not to be overridden
    ("continue", ["-cont_end", 40, "-o", "c.h5", "-eps_nev", 3], "-eps_nev: fila continue sets the eigenvalues"),
])
def test_ranges_and_shadowed_options_are_reported_before_work(tmp_path, command, args, text):
    res = run_fila(command, *[tmp_path / a if str(a).endswith(".h5") else a for a in args])
    assert res.returncode == 2 and text in res.stderr, res.stderr
    assert not list(tmp_path.iterdir())                      # nothing written


def test_help_states_the_accuracy_rule():
    res = run_fila("orbit", "-help", check=0)
    assert "the accuracy rule" in res.stdout and "Broyden to A/100" in res.stdout
    # fila ivp's -accuracy is its stored states' error, which the rule is not about
    res = run_fila("ivp", "-help", check=0)
    assert "-accuracy" in res.stdout and "the accuracy rule" not in res.stdout


def test_corrupt_initial_state_file(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file")
    res = run_fila("ivp", "-ivp_init", "file", "-ivp_init_file", bad)
    assert res.returncode == 2 and "cannot read a state" in res.stderr      # before any work
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.ones((5, 4)))
    res = run_fila("ivp", "-ivp_init", "file", "-ivp_init_file", wrong)
    assert res.returncode == 2 and "expected a (20, 4) quaternion array" in res.stderr


def test_state_file_round_trip(tmp_path):
    a = tmp_path / "a.h5"
    run_fila("ivp", *SHORT, "-o", a, "-quiet", check=0)
    b = tmp_path / "b.json"
    run_fila("ivp", *SHORT, "-ivp_init", "file", "-ivp_init_file", a, "-ivp_perturb", 0, "-summary", b, check=0)
    with h5py.File(a) as fh:
        assert np.linalg.norm(json.loads(b.read_text())["tip_final"] - fh["trajectory/tip"][-1]) > 0
        last = fh["trajectory/q"][-1]
    c = tmp_path / "c.h5"
    run_fila("ivp", *SHORT, "-ivp_init", "file", "-ivp_init_file", a, "-ivp_perturb", 0, "-o", c, "-quiet", check=0)
    with h5py.File(c) as fh:
        assert np.allclose(fh["trajectory/q"][0], last, atol=1e-15)      # it started from the file's state


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_result(tmp_path):
    args = ["-fil_N", 20, "-fil_f", 40, "-ivp_t_final", 6.0, "-ivp_dt", 0.002, "-ivp_output_dt", 0.01, "-quiet"]
    full = tmp_path / "full.json"
    run_fila("ivp", *args, "-summary", full, check=0)
    h5 = tmp_path / "cut.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "ivp", *map(str, args), "-o", str(h5)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    partial = str(h5) + ".partial"
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.05)
        try:
            with h5py.File(partial, "r", locking=False) as fh:
                if fh["trajectory/t"].shape[0] > 20:
                    break
        except (OSError, KeyError):
            pass
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert os.path.exists(partial) and not os.path.exists(h5)
    cut = tmp_path / "cut.json"
    res = run_fila("ivp", *args, "-o", h5, "-ivp_resume", "-summary", cut, check=0)
    a, b = json.loads(full.read_text()), json.loads(cut.read_text())
    assert a["steps"] == b["steps"]
    assert a["tip_final"] == b["tip_final"], res.stdout         # bit for bit
    with h5py.File(h5) as fh:
        t = fh["trajectory/t"][()]
        assert np.allclose(np.diff(t), 0.01)                  # no frame lost or repeated


def test_runs_under_mpiexec_two_ranks(tmp_path):
    h5 = tmp_path / "m.h5"
    res = run_fila("ivp", *SHORT, "-o", h5, mpi=2, check=0)
    assert res.stdout.count("fila ivp: done") == 1
    with h5py.File(h5) as fh:
        assert fh.attrs["complete"]


def test_help_is_ours_not_petscs():
    res = run_fila("-help", check=0)
    assert res.stdout.startswith("usage: fila") and "PETSc Release Version" not in res.stdout
    res = run_fila("steady", "-help", check=0)
    assert "PETSc Release Version" not in res.stdout and "-steady_init" in res.stdout


def test_solver_options_reach_petsc(tmp_path):
    res = run_fila("steady", "-fil_kappa0", 1.0, "-fil_f", 5, "-steady_snes_monitor", "-quiet", check=0)
    assert "SNES Function norm" in res.stdout


def test_model_differences_name_each_parameter_a_start_file_has_otherwise(tmp_path):
    """The check behind fila continue -cont_codim2 and fila torus's appending: only the stored, not
    skipped, differing parameters, each with both values; same_file follows links."""
    from fila_petsc.cli.checks import model_differences, same_file
    from fila_petsc.model.params import FilamentParams
    p = FilamentParams(kappa0=0.5, f=10.0)
    assert model_differences({"kappa0": 0.5, "f": 3.0, "beta": 1.2}, p, skip=("f",)) == \
        ["-fil_beta: the file has 1.2, the command 1.0"]
    assert model_differences({"kappa0": 0.5, "f": 3.0}, p, skip=("f",)) == []
    a = tmp_path / "a.h5"
    a.write_bytes(b"x")
    os.symlink(a, tmp_path / "b.h5")
    assert same_file(str(a), str(tmp_path / "b.h5")) and not same_file(str(a), str(tmp_path / "c.h5"))
    assert not same_file("", str(a))


@pytest.mark.slow
def test_an_output_that_names_an_input_or_the_other_output_is_refused(tmp_path):
    """-summary equal to -o would replace the HDF5 result by the JSON; -o equal to the start file would
    write over what the run reads: both refused before any work (exit 2, naming the two options), the
    files left as they were."""
    start = tmp_path / "start.h5"
    run_fila("ivp", "-fil_N", 6, "-ivp_t_final", 0.05, "-o", start, "-quiet", check=0)
    before = start.read_bytes()
    res = run_fila("ivp", "-fil_N", 6, "-ivp_t_final", 0.05, "-o", tmp_path / "r.h5", "-summary", tmp_path / "r.h5",
                   check=2)
    assert "-summary" in res.stderr and "is the -o file" in res.stderr and not (tmp_path / "r.h5").exists()
    res = run_fila("ivp", "-fil_N", 6, "-ivp_t_final", 0.05, "-ivp_init_file", start, "-o", start, check=2)
    assert f"-o {start} is the -ivp_init_file file, which this run reads" in res.stderr
    res = run_fila("orbit", "-fil_N", 6, "-orbit_init_file", start, "-orbit_T", 0.5, "-summary", start, check=2)
    assert "is the -orbit_init_file file" in res.stderr
    assert start.read_bytes() == before
