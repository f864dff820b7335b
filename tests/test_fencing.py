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
from fila_petsc.io.claims import STALE_S, Claim, acquire, new_token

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


def test_an_array_partial_open_in_another_program_is_in_use_on_every_rank(tmp_path):
    """The same for an array's IVP resumed on 2 ranks, whose rank 0 opens the file: every rank exits 75
    with its one line, none aborted."""
    out, partial = tmp_path / "F.h5", tmp_path / "F.h5.partial"
    # long enough that the stop comes before its end on any machine
    args = ["ivp", "-fil_N", 10, "-fil_f", 40, "-array_layout", "line", "-array_count", 2, "-array_spacing", 11,
            "-ivp_t_final", 20, "-ivp_output_dt", 0.01, "-o", out]
    stopped("ivp", args[1:] + ["-quiet"], partial, lambda fh: len(fh["trajectory/t"]) >= 5)    # on one rank
    with h5py.File(partial, "r") as fh:          # the stopped run's, to be resumed
        assert len(fh["trajectory/t"]) >= 5 and not fh.attrs["complete"]
    with h5py.File(partial, "a", locking=True):
        res = run_fila(*args, "-ivp_resume", "-quiet", mpi=2, env={"HDF5_USE_FILE_LOCKING": "TRUE"})
    said = [line for line in res.stderr.splitlines() if line.startswith("fila")]
    assert res.returncode == 75 and said == [f"fila ivp: {partial} is in use by another process (HDF5's file lock "
                                             "is held): close it there, or wait for the job writing it"], res.stderr
    assert stopped_on_their_own(res.stderr), res.stderr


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


ARRAY_IVP = ["ivp", "-fil_N", 10, "-fil_f", 40, "-array_layout", "line", "-array_count", 2, "-array_spacing", 11,
             "-ivp_t_final", 1, "-ivp_output_dt", 0.01, "-quiet"]
SWEEP = ["sweep", "-fil_N", 10, "-fil_f", "36,38,40,42", "-sweep_t_max", 40, "-sweep_t_min", 40, "-sweep_window", 0.5,
         "-quiet"]


def written(partial, ready):
    try:
        with h5py.File(partial, "r", locking=False) as fh:
            return ready(fh)
    except (OSError, KeyError, RuntimeError):       # not there yet, or read while written
        return False


def taken_over_on_two_ranks(args, item, ready, finished=False):
    """`fila args` on 2 ranks, its whole job suspended (SIGSTOP to its process group) once `ready()`, and
    the claim of output or work item `item` taken over meanwhile as a successor job would (`finished`:
    and its .partial renamed into place, as a successor that finished it leaves it): (the finished job,
    its stdout and stderr, the files beside the item as they were before the job ran again, and the
    successor's claim)."""
    cmd = ["mpiexec", "--oversubscribe", "-n", "2", sys.executable, "-m", "fila_petsc", *map(str, args)]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    job = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                           start_new_session=True)
    deadline = time.time() + 120
    while not ready():
        if time.time() > deadline or job.poll() is not None:
            if job.poll() is None:
                os.killpg(job.pid, signal.SIGKILL)
            pytest.fail(f"the job ended or took too long before it could be suspended: {job.communicate()}")
        time.sleep(0.02)
    os.killpg(job.pid, signal.SIGSTOP)
    then = time.time() - STALE_S - 60
    os.utime(f"{item}.claim", (then, then))
    successor = acquire(str(item), new_token())
    assert isinstance(successor, Claim), successor
    if finished:
        os.replace(f"{item}.partial", item)
    folder = os.path.dirname(item)
    before = {name: open(os.path.join(folder, name), "rb").read() for name in os.listdir(folder)
              if not name.endswith(".claim")}
    os.killpg(job.pid, signal.SIGCONT)
    try:
        out, err = job.communicate(timeout=180)
    except subprocess.TimeoutExpired:         # a rank left waiting: the job would never end on its own
        os.killpg(job.pid, signal.SIGKILL)
        successor.release()
        raise
    return job, out, err, before, successor


def stopped_on_their_own(err):
    """Every rank exited on its own (mpiexec's note that the job 'terminated normally', which only a rank 0
    past its finalize's barrier gives), none aborted, no traceback."""
    return "terminated normally" in err and "MPI_ABORT" not in err and "Traceback" not in err


def test_ranks_sharing_an_output_whose_claim_was_taken_over_all_stop_at_once(tmp_path):
    """An array's IVP on 2 ranks (rank 0 writes, both step): once the job's claim of -o is taken over, rank
    0 finds it at its next write, and every rank stops at the step's shared check with exit 75 and one
    line, none aborted or left waiting, the .partial untouched."""
    out = tmp_path / "F.h5"
    partial = f"{out}.partial"
    job, stdout, err, before, successor = taken_over_on_two_ranks(
        [*ARRAY_IVP, "-o", out], out, lambda: written(partial, lambda fh: len(fh["trajectory/t"]) >= 10))
    try:
        said = [line for line in err.splitlines() if line.startswith("fila")]
        assert job.returncode == 75 and len(said) == 1, err
        assert said[0].startswith(f"fila ivp: {out}.claim is no longer this job's"), err
        assert stopped_on_their_own(err), err
        assert open(partial, "rb").read() == before["F.h5.partial"]
        assert not (tmp_path / "F.h5").exists()
    finally:
        successor.release()


def test_a_farm_rank_whose_item_was_taken_over_leaves_it_and_the_job_exits_75(tmp_path):
    """A sweep's point taken over while its rank computed it (a point is written once settled): that rank
    says so, leaves the point without writing it and takes no more; the other rank computes every point
    left, and the job ends with exit 75, the point named as another job's, the map not complete."""
    out = tmp_path / "map.h5"
    folder = tmp_path / "map.h5.points"
    job, stdout, err, before, successor = taken_over_on_two_ranks(
        [*SWEEP, "-o", out], folder / "p00000.h5", (folder / "p00000.h5.claim").exists)
    try:
        said = [line for line in err.splitlines() if line.startswith("fila")]
        assert job.returncode == 75 and len(said) == 2, err
        assert said[0].startswith(f"fila sweep: {folder}/p00000.h5.claim is no longer this job's"), err
        # the other rank found the point held (the job that took it over is still at it)
        assert said[1].startswith(f"fila sweep: point 0 ({folder}/p00000.h5) is being computed by another job"), err
        assert stopped_on_their_own(err), err
        assert not [name for name in os.listdir(folder) if name.startswith("p00000.h5") and name != "p00000.h5.claim"]
        assert all((folder / f"p{k:05d}.h5").exists() for k in (1, 2, 3))
        with h5py.File(out, "r") as fh:
            assert not fh.attrs["complete"]
    finally:
        successor.release()


def test_a_branch_group_whose_claim_was_taken_over_stops_together_and_the_farm_exits_75(tmp_path):
    """-cont_ranks_per_branch 2: the group's rank 0 writes each point while both integrate its segments;
    the branch taken over and finished by another job, rank 0 finds its claim lost at its next point and
    both ranks stop at the group's stop check with exit 75 and the leader's one line, the other job's
    file untouched."""
    steady, out = tmp_path / "steady.h5", tmp_path / "F.h5"
    partial = f"{out}.partial"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 40, "-o", steady, "-quiet", check=0)
    args = ["continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
            "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-orbit_steps", 60,
            "-orbit_segments", 2, "-cont_ranks_per_branch", 2, "-cont_max_points", 12, "-quiet", "-o", out]
    job, stdout, err, before, successor = taken_over_on_two_ranks(
        args, out, lambda: written(partial, lambda fh: int(fh.attrs["points_done"]) >= 2), finished=True)
    try:
        said = [line for line in err.splitlines() if line.startswith("fila")]
        assert job.returncode == 75 and len(said) == 1, err
        assert said[0].startswith(f"fila continue: {out}.claim is no longer this job's"), err
        assert stopped_on_their_own(err), err
        assert open(out, "rb").read() == before["F.h5"] and not os.path.exists(partial)
    finally:
        successor.release()


def test_a_job_taken_over_in_the_middle_of_a_batch_stops_as_one_that_lost_its_claim(tmp_path):
    """The race a suspension can fall into: the job's fence passed before a batch, then it was suspended
    while another job took the item over, finished it and renamed the .partial away; woken, its last
    good copy finds no file to copy. That is a lost claim (exit 75), not a failed write, and the other
    job's file is left as it is."""
    from fila_petsc.io.claims import ClaimLost
    from fila_petsc.io.hdf5 import TrajectoryWriter
    from fila_petsc.model.params import FilamentParams
    path, lost = tmp_path / "F.h5", []

    def fence():
        if lost:
            raise ClaimLost(f"{path}.claim is no longer this job's")
    p = FilamentParams(N=3)
    writer = TrajectoryWriter(str(path), p, {}, "", 1.0, {"code": '"test"'}, fence=fence)
    with pytest.raises(ClaimLost):
        with writer.writing(keep=True):
            os.replace(f"{path}.partial", path)          # the successor's finished file
            lost.append(True)
            successor = path.read_bytes()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["F.h5"] and path.read_bytes() == successor
