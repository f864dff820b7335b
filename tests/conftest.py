import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "tests", "data")


def run_fila(*args, mpi=0, timeout=600, check=None, env=None):
    """Run the fila command in a subprocess, with the variables `env` added to its environment (every
    rank's under mpiexec); returns CompletedProcess (text)."""
    cmd = [sys.executable, "-m", "fila_petsc", *map(str, args)]
    if mpi:
        cmd = ["mpiexec", "--oversubscribe", "-n", str(mpi)] + cmd
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               **{k: str(x) for k, x in (env or {}).items()})
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if check is not None:
        assert res.returncode == check, res.stdout + res.stderr
    return res


def lu_product(LU, piv):
    """The matrix whose LU factorisation (row swaps piv, in order) the core returned."""
    A = (np.tril(LU, -1) + np.eye(len(piv))) @ np.triu(LU)
    for k in reversed(range(len(piv))):
        A[[k, piv[k]]] = A[[piv[k], k]]
    return A


def perturbed(fil, q, amp, seed=0):
    rng = np.random.default_rng(seed)
    return fil.perturb(q, amp * rng.standard_normal(fil.ndof))


@pytest.fixture
def fil40():
    return Filament(FilamentParams(f=40.0))


def stopped(command, args, partial, enough, mpi=0):
    """Start a fila command, SIGTERM it once `enough(h5file)` holds for its partial file; returns the exit code."""
    cmd = [sys.executable, "-m", "fila_petsc", command, *map(str, args)]
    if mpi:
        cmd = ["mpiexec", "--oversubscribe", "-n", str(mpi)] + cmd
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.05)
        try:
            with h5py.File(partial, "r", locking=False) as fh:
                if enough(fh):
                    break
        except (OSError, KeyError, RuntimeError):   # read while the writer appends: try again
            pass
    proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout=60)
