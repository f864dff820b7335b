"""A job suspended past its claim's staleness limit (SIGSTOP, as a batch system suspends or swaps out a
job) and its successor: the successor writes a file of its own, the suspended job, once it runs again,
stops at once (exit 75) without touching it; with HDF5's file locking, a .partial held open elsewhere
is reported as in use, never as damaged."""
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from conftest import run_fila, stopped
from fila_petsc.io.claims import STALE_S

IVP = ["ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 3, "-ivp_dt", 0.002, "-ivp_output_dt", 0.02, "-quiet"]


def suspended(args, partial, frames, env):
    """A fila job started on `args`, stopped by SIGSTOP once its .partial holds `frames` frames, its
    claim's heartbeat made older than the staleness limit (what a long suspension leaves)."""
    cmd = [sys.executable, "-m", "fila_petsc", *map(str, args)]
    job = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            with h5py.File(partial, "r", locking=False) as fh:
                if len(fh["trajectory/t"]) >= frames:
                    break
        except (OSError, KeyError, RuntimeError):   # not there yet, or read while written
            pass
        time.sleep(0.02)
    job.send_signal(signal.SIGSTOP)
    then = time.time() - STALE_S - 60
    os.utime(partial[:-len(".partial")] + ".claim", (then, then))
    return job


def fila(args, env):
    return subprocess.run([sys.executable, "-m", "fila_petsc", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=120)


def trajectory(path):
    with h5py.File(path, "r") as fh:
        return {k: fh["trajectory"][k][()] for k in fh["trajectory"]}, bool(fh.attrs["complete"])


def same_trajectory(a, b):
    (ta, ca), (tb, cb) = trajectory(a), trajectory(b)
    return ca and cb and sorted(ta) == sorted(tb) and all(np.array_equal(ta[k], tb[k]) for k in ta)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    run_fila(*IVP, "-o", path, check=0)
    return path


def test_without_file_locks_the_successor_finishes_and_the_woken_job_writes_nothing(tmp_path, reference):
    out = tmp_path / "F.h5"
    env = dict(os.environ, HDF5_USE_FILE_LOCKING="FALSE")
    first = suspended([*IVP, "-o", out], f"{out}.partial", 20, env)
    try:
        second = fila([*IVP, "-ivp_resume", "-o", out], env)
        assert second.returncode == 0, second.stderr
        assert same_trajectory(out, reference)
        written = out.read_bytes()
    finally:
        first.send_signal(signal.SIGCONT)
    _, err = first.communicate(timeout=60)
    assert first.returncode == 75, err
    assert err.strip().startswith("fila ivp: ") and "is no longer this job's" in err and len(err.splitlines()) == 1
    assert out.read_bytes() == written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F.h5"]


def test_with_file_locks_a_held_partial_is_in_use_and_a_rerun_resumes_it_exactly(tmp_path, reference):
    out = tmp_path / "F.h5"
    env = dict(os.environ, HDF5_USE_FILE_LOCKING="TRUE")
    first = suspended([*IVP, "-o", out], f"{out}.partial", 20, env)
    try:
        second = fila([*IVP, "-ivp_resume", "-o", out], env)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 75, second.stderr
    assert "F.h5.partial is in use by another process" in second.stderr and "damaged" not in second.stderr
    _, err = first.communicate(timeout=60)
    assert first.returncode == 75 and "is no longer this job's" in err, err
    assert fila([*IVP, "-ivp_resume", "-o", out], env).returncode == 0
    assert same_trajectory(out, reference)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F.h5"]


def test_a_partial_open_in_another_program_is_in_use_not_damaged(tmp_path):
    out, partial = tmp_path / "F.h5", tmp_path / "F.h5.partial"
    assert stopped("ivp", [*IVP, "-o", out], partial, lambda fh: len(fh["trajectory/t"]) >= 5) == 143
    with h5py.File(partial, "a", locking=True):
        res = fila([*IVP, "-ivp_resume", "-o", out], dict(os.environ, HDF5_USE_FILE_LOCKING="TRUE"))
    assert res.returncode == 75 and res.stderr.strip() == (
        f"fila ivp: {partial} is in use by another process (HDF5's file lock is held): close it there, or wait "
        "for the job writing it"), res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F.h5.partial"]


def test_a_branch_partial_open_in_another_program_leaves_the_branch_to_it(tmp_path):
    """The same for `fila continue`: the branch is left to the process that holds its .partial (exit
    75), which is not called damaged."""
    out, partial = tmp_path / "b.h5", tmp_path / "b.h5.partial"
    args = ["continue", "-fil_N", 10, "-fil_kappa0", 2.356194490192345, "-fil_f", 0, "-cont_end", 10,
            "-cont_ds_max", 0.5, "-quiet", "-o", out]
    assert stopped("continue", args[1:], partial, lambda fh: int(fh.attrs["points_done"]) >= 2) == 143
    with h5py.File(partial, "a", locking=True):
        res = fila(args, dict(os.environ, HDF5_USE_FILE_LOCKING="TRUE"))
    assert res.returncode == 75 and res.stderr.strip() == (
        f"fila continue: {partial} is in use by another process (HDF5's file lock is held): close it there, or "
        "wait for the job writing it"), res.stderr
