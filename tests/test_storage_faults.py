"""A disk that fills up or fails under every writer: one line naming the file and the errno, exit 1,
nothing renamed into place, nothing complete with wrong data, no temporary or claim file left, and the
rerun (once there is room) ends bit for bit as a run never stopped. The disk is tests/full_disk.c,
preloaded; a real full tmpfs where this machine lets the tests mount one."""
import os
import shutil
import signal
import subprocess
import sys
import time
from fnmatch import fnmatchcase

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_fila
from fila_petsc.io.hdf5 import read_points
from fila_petsc.io.storage import RESERVE_MIN
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams

K3 = 2.356194490192345

# command -> (its arguments, the option that resumes it, if it takes one); small problems that write
# many times: frames with checkpoints, branch points, sweep and spectrum point files, edge segments
COMMANDS = {
    "ivp": (["ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 1, "-ivp_dt", 0.002, "-ivp_output_dt", 0.02],
            "-ivp_resume"),
    "continue": (["continue", "-fil_N", 10, "-fil_kappa0", K3, "-fil_f", 0, "-cont_end", 10, "-cont_ds_max", 0.5],
                 None),
    "sweep": (["sweep", "-fil_N", 10, "-fil_f", "10,20,30", "-sweep_t_max", 3, "-sweep_t_min", 1, "-sweep_window", 0.5,
               "-sweep_check", 0.25], None),
    "spectrum": (["spectrum", "-fil_N", 10, "-fil_f", "0:30:10"], None),
    "bisect": (["bisect", "-fil_N", 10, "-fil_f", 60, "-bisect_a", "upright", "-bisect_b", "BEATING",
                "-bisect_horizon", 3, "-bisect_window", 1, "-bisect_delta", 1e-2, "-bisect_segment", 0.2,
                "-bisect_time", 0.4, "-bisect_orbit", "false"], "-bisect_resume"),
}
# a phase map's columns of wall times and of its point files' paths: no two runs have the same
VARYING = ("wall_s", "point_file")


def beating_start(folder):
    """bisect's second end (tests/test_edge.py's): the upright state bent in the (x, z) plane, which
    beats in-plane at f = 60, N = 10."""
    fil = Filament(FilamentParams(N=10, f=60.0))
    w = np.zeros(fil.ndof)
    w[1::3] = 0.05
    path = folder / "beating.npy"
    np.save(path, fil.perturb(fil.upright(), w))
    return path


@pytest.fixture(scope="module")
def full_disk(tmp_path_factory):
    """The preloadable full disk, built for this test run."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler for tests/full_disk.c")
    lib = tmp_path_factory.mktemp("full_disk") / "full_disk.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-o", str(lib), os.path.join(ROOT, "tests", "full_disk.c"), "-ldl"],
                   check=True)
    return lib


def on_full_disk(lib, args, folder, budget, code=28, report=None, files=None, log=None):
    """`fila ARGS -o folder/F.h5 -quiet` with `budget` bytes of writes left in `folder` (then errno `code`);
    files: only the files whose name matches this pattern count and fail; log: where every write that
    counts is logged (offset, size)."""
    env = dict(os.environ, LD_PRELOAD=str(lib), FULL_DISK_DIR=str(folder), FULL_DISK_BYTES=str(budget),
               FULL_DISK_ERRNO=str(code))
    for name, value in (("REPORT", report), ("FILES", files), ("LOG", log)):
        if value:
            env[f"FULL_DISK_{name}"] = str(value)
    cmd = [sys.executable, "-m", "fila_petsc", *map(str, args), "-o", str(folder / "F.h5"), "-quiet"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=folder)


def leftovers(folder):
    """Claims, temporary files and last good copies in `folder` (nothing a stopped run keeps)."""
    return sorted(p.name for p in folder.rglob("*") if ".claim" in p.name or ".tmp." in p.name
                  or p.name.endswith(".good"))


def datasets(path):
    out = {}
    with h5py.File(path, "r") as fh:
        fh.visititems(lambda name, node: out.__setitem__(name, node[()]) if isinstance(node, h5py.Dataset)
                      and name not in VARYING else None)
    return out


def same_data(a, b):
    """Files a and b hold the same datasets, bit for bit (NaN where NaN)."""
    da, db = datasets(a), datasets(b)
    return sorted(da) == sorted(db) and all(
        np.array_equal(da[k], db[k], equal_nan=np.asarray(da[k]).dtype.kind in "fc") for k in da)


def results(folder):
    """{name relative to folder: path} of the finished HDF5 files in `folder`."""
    return {str(p.relative_to(folder)): p for p in folder.rglob("*.h5")}


def complete_files_are_right(folder, reference):
    """Every file of `folder` that says it is complete (or a finished point file) equals the reference's."""
    for name, path in results(folder).items():
        with h5py.File(path, "r") as fh:
            done = fh.attrs.get("complete", True)
        if done:
            assert same_data(path, reference / name), name


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("code, name", [(28, "ENOSPC"), (5, "EIO")])
def test_a_disk_that_fills_or_fails_mid_run_stops_cleanly_and_the_rerun_is_exact(tmp_path, full_disk, command,
                                                                                  code, name):
    """Half way through the bytes the command writes, the disk is full (ENOSPC: the space reserved ahead
    runs out first, and the .partial is as its last flush left it) or fails (EIO: in the middle of one of
    HDF5's own writes, which may leave a .partial that HDF5 cannot open: the rerun refuses it by name, and
    computes it afresh once it is removed)."""
    args, resume = COMMANDS[command]
    args = [beating_start(tmp_path) if a == "BEATING" else a for a in args]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    need = tmp_path / "need"
    res = on_full_disk(full_disk, args, reference, 10 ** 12, report=need)
    assert res.returncode == 0, res.stderr
    res = on_full_disk(full_disk, args, folder, int(need.read_text()) // 2, code)
    assert res.returncode == 1, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert "Traceback" not in res.stderr and f": {name} (" in lines[-1] and "F.h5" in lines[-1], res.stderr
    assert not (folder / "F.h5").exists()
    assert leftovers(folder) == []
    complete_files_are_right(folder, reference)
    damaged = []
    for partial in folder.rglob("*.partial"):            # readable and not complete; for EIO, or damaged
        try:
            with h5py.File(partial, "r") as fh:
                assert not fh.attrs["complete"]
        except OSError:
            assert code == 5, partial
            damaged.append(partial)
    rerun = [*args] + ([resume] if resume else [])
    res = run_fila(*rerun, "-o", folder / "F.h5", "-quiet")
    if damaged:
        assert res.returncode == 1 and f"{damaged[0]} is unreadable" in res.stderr, res.stderr
        damaged[0].unlink()
        res = run_fila(*args, "-o", folder / "F.h5", "-quiet")
    assert res.returncode == 0, res.stderr
    assert sorted(results(folder)) == sorted(results(reference))
    for rel, path in results(reference).items():
        assert same_data(folder / rel, path), rel
    assert leftovers(folder) == []


@pytest.mark.parametrize("code, name", [(28, "ENOSPC"), (122, "EDQUOT")])
def test_a_full_disk_at_the_start_names_the_file_and_leaves_nothing(tmp_path, full_disk, code, name):
    """No room even for the claim: one line naming it and the errno, exit 1, nothing on disk."""
    args, _ = COMMANDS["ivp"]
    res = on_full_disk(full_disk, args, tmp_path, 0, code)
    assert res.returncode == 1
    claim = tmp_path / "F.h5.claim"
    assert res.stderr.strip() == f"fila ivp: error: cannot write {claim}: {name} ({os.strerror(code)})"
    assert list(tmp_path.iterdir()) == []


def test_an_ivp_on_a_full_disk_stops_at_its_last_checkpoint_and_resumes_exactly(tmp_path, full_disk):
    """The quota runs out mid-run (EDQUOT): the .partial keeps the frames to its last checkpoint, none of
    them zeros or wrong, and -ivp_resume ends bit for bit as an uninterrupted run."""
    args, _ = COMMANDS["ivp"]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    need = tmp_path / "need"
    assert on_full_disk(full_disk, args, reference, 10 ** 12, report=need).returncode == 0
    res = on_full_disk(full_disk, args, folder, int(need.read_text()) // 3, 122)
    assert res.returncode == 1 and res.stderr.strip().endswith(": EDQUOT (Disk quota exceeded)"), res.stderr
    whole = datasets(reference / "F.h5")
    kept = datasets(folder / "F.h5.partial")
    n = len(kept["trajectory/t"])
    assert 1 < n < len(whole["trajectory/t"])
    for key in ("trajectory/t", "trajectory/q", "trajectory/tip"):
        assert np.array_equal(kept[key], whole[key][:n])
    res = run_fila(*args, "-ivp_resume", "-o", folder / "F.h5", "-quiet", check=0)
    assert same_data(folder / "F.h5", reference / "F.h5")


def test_a_summary_that_cannot_be_written_leaves_no_half_file(tmp_path, full_disk):
    """The JSON summary is written whole or not at all: a full disk names it, and the -o result written
    before it stays finished."""
    folder = tmp_path / "s"
    folder.mkdir()
    out = tmp_path / "i.h5"
    env = dict(os.environ, LD_PRELOAD=str(full_disk), FULL_DISK_DIR=str(folder), FULL_DISK_BYTES="0")
    cmd = [sys.executable, "-m", "fila_petsc", "ivp", "-fil_N", 10, "-ivp_t_final", 0.05, "-o", out,
           "-summary", folder / "i.json", "-quiet"]
    res = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 1 and res.stderr.strip() == (f"fila ivp: error: cannot write {folder / 'i.json'}: "
                                                          "ENOSPC (No space left on device)"), res.stderr
    assert list(folder.iterdir()) == []
    with h5py.File(out, "r") as fh:
        assert fh.attrs["complete"]


@pytest.fixture
def small_tmpfs(tmp_path):
    """A tmpfs of 512 KiB mounted on tmp_path/disk (skipped where this process may not mount one)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(disk)],
                                           capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (the preloaded full disk covers the same)")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def test_an_ivp_on_a_real_full_tmpfs_resumes_exactly_once_there_is_room(tmp_path, small_tmpfs):
    """A 512 KiB tmpfs fills mid-run: one line naming the .partial and ENOSPC, exit 1, no claim or
    temporary file; the tmpfs grown, -ivp_resume ends bit for bit as a run on a roomy disk."""
    args = ["ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 3, "-ivp_dt", 0.002, "-ivp_output_dt", 0.02]
    reference = tmp_path / "ref.h5"
    run_fila(*args, "-o", reference, "-quiet", check=0)
    out = small_tmpfs / "F.h5"
    res = run_fila(*args, "-o", out, "-quiet")
    assert res.returncode == 1, res.stderr
    assert res.stderr.strip() == f"fila ivp: error: cannot write {out}.partial: ENOSPC (No space left on device)"
    assert sorted(p.name for p in small_tmpfs.iterdir()) == ["F.h5.partial"]
    subprocess.run(["mount", "-o", "remount,size=8m", str(small_tmpfs)], check=True)
    run_fila(*args, "-ivp_resume", "-o", out, "-quiet", check=0)
    assert same_data(out, reference)


def test_a_full_disk_under_a_sweep_on_two_ranks_stops_every_rank_with_one_line(tmp_path, full_disk):
    """Ranks that meet a full disk take no more points; every rank stops together after its own (exit 1,
    rank 0's one line), none aborted; the rerun with room ends as the run never stopped."""
    args, _ = COMMANDS["sweep"]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    run_fila(*args, "-o", reference / "F.h5", "-quiet", check=0)
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = ["mpiexec", "--oversubscribe", "-n", "2", "-x", f"LD_PRELOAD={full_disk}", "-x", f"FULL_DISK_DIR={folder}",
           "-x", "FULL_DISK_BYTES=300000", sys.executable, "-m", "fila_petsc", *map(str, args), "-o",
           str(folder / "F.h5"), "-quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    fila_lines = [ln for ln in res.stderr.splitlines() if ln.startswith("fila")]
    assert res.returncode == 1 and "MPI_ABORT" not in res.stderr, res.stderr
    assert len(fila_lines) == 1 and ": ENOSPC (" in fila_lines[0], res.stderr
    assert leftovers(folder) == []
    run_fila(*args, "-o", folder / "F.h5", "-quiet", check=0)
    for rel, path in results(reference).items():
        assert same_data(folder / rel, path), rel


# under mpiexec, commands whose ranks share one output that rank 0 writes: an IVP (an array's, its
# mobility products shared; one filament's, the other ranks idle), a branch shared by a group of ranks,
# an orbit, a torus branch
ARRAY_IVP = ["ivp", "-fil_N", 10, "-fil_f", 40, "-array_layout", "line", "-array_count", 2, "-array_spacing", 11,
             "-ivp_t_final", 0.3, "-ivp_output_dt", 0.01]
NO_ROOM = "ENOSPC (No space left on device)"


def disk(lib, folder, budget, report=None):
    """The environment of a run with `budget` bytes of writes left in `folder`, then ENOSPC (report: the
    file that the bytes written there go to at exit)."""
    env = {"LD_PRELOAD": lib, "FULL_DISK_DIR": folder, "FULL_DISK_BYTES": budget}
    if report:
        env["FULL_DISK_REPORT"] = report
    return env


def needs(lib, args, folder, out, tmp_path):
    """The bytes that `fila ARGS -o out` writes into `folder` on 2 ranks (the reference run)."""
    report = tmp_path / "need"
    res = run_fila(*args, "-o", out, "-quiet", mpi=2, env=disk(lib, folder, 10 ** 12, report))
    assert res.returncode == 0, res.stderr
    return int(report.read_text())


def stopped_together(res, command, path):
    """Every rank stopped with exit 1 after a write failed on rank 0: its one line naming `path` (a
    pattern: fnmatch) and ENOSPC, none aborted. mpiexec notes that the job 'terminated normally' (with a non-zero status) only where
    rank 0 exited on its own, past the barrier of its finalize (petsc_env.finalize), which every rank
    reaches; the MPI_ABORT banner of a rank 0 that aborts the others can be lost as they are killed, so
    the note is asked for, not only the banner's absence."""
    said = [line for line in res.stderr.splitlines() if line.startswith("fila")]
    assert res.returncode == 1 and "terminated normally" in res.stderr, res.stderr
    assert "MPI_ABORT" not in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert len(said) == 1 and fnmatchcase(said[0], f"fila {command}: error: cannot write {path}: {NO_ROOM}"), \
        res.stderr


@pytest.fixture(scope="module")
def whirl_start(tmp_path_factory):
    """N = 10: the steady branch through its Hopf point (f = 35.297), the start of the whirling orbits'
    branch on 2 ranks that share its 2 segments; and 3 points of that branch (one rank): an orbit's guess."""
    folder = tmp_path_factory.mktemp("whirl")
    steady, whirl = folder / "steady.h5", folder / "whirl.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 40, "-o", steady, "-quiet", check=0)
    branch = ["continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
              "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-orbit_steps", 60,
              "-orbit_segments", 2]
    run_fila(*branch, "-cont_max_points", 3, "-o", whirl, "-quiet", check=0)
    return branch, whirl


@pytest.mark.parametrize("args", [ARRAY_IVP, COMMANDS["ivp"][0]], ids=["array", "one filament"])
def test_a_full_disk_under_an_ivp_on_two_ranks_stops_every_rank_at_one_step(tmp_path, full_disk, args):
    """Rank 0's frame write meets a full disk mid-run: every rank stops (an array's at that step, through
    the stop check its ranks share; one filament's ranks wait for rank 0's outcome), exit 1 with rank 0's
    one line, none aborted; the .partial keeps the frames to its last checkpoint and is not complete;
    -ivp_resume on 2 ranks ends bit for bit as the run never stopped."""
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    need = needs(full_disk, args, reference, reference / "F.h5", tmp_path)
    out = folder / "F.h5"
    res = run_fila(*args, "-o", out, "-quiet", mpi=2, env=disk(full_disk, folder, need // 2))
    stopped_together(res, "ivp", f"{out}.partial")
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5.partial"]
    whole, kept = datasets(reference / "F.h5"), datasets(f"{out}.partial")
    n = len(kept["trajectory/t"])
    assert 1 < n < len(whole["trajectory/t"])
    assert np.array_equal(kept["trajectory/q"], whole["trajectory/q"][:n])
    with h5py.File(f"{out}.partial", "r") as fh:
        assert not fh.attrs["complete"]
    res = run_fila(*args, "-ivp_resume", "-o", out, "-quiet", mpi=2)
    assert res.returncode == 0, res.stderr
    assert same_data(out, reference / "F.h5") and leftovers(folder) == []


def test_a_full_disk_under_an_orbit_on_two_ranks_stops_every_rank_with_one_line(tmp_path, full_disk, whirl_start):
    """The orbit file that rank 0 writes once every rank has solved (2 segments, one a rank) meets a full
    disk half way (and, on another disk, its claim finds none): exit 1, one line, none aborted, nothing
    left; the rerun with room writes the orbit of the run never stopped."""
    args = ["orbit", "-fil_N", 10, "-fil_f", 35.4, "-orbit_init_file", whirl_start[1], "-orbit_steps", 60,
            "-orbit_segments", 2]
    reference, folder, empty = tmp_path / "ref", tmp_path / "run", tmp_path / "empty"
    for d in (reference, folder, empty):
        d.mkdir()
    need = needs(full_disk, args, reference, reference / "F.h5", tmp_path)
    out = folder / "F.h5"
    res = run_fila(*args, "-o", out, "-quiet", mpi=2, env=disk(full_disk, folder, need // 2))
    stopped_together(res, "orbit", out)
    assert list(folder.iterdir()) == []
    res = run_fila(*args, "-o", empty / "F.h5", "-quiet", mpi=2, env=disk(full_disk, empty, 0))
    stopped_together(res, "orbit", empty / "F.h5.claim")
    assert list(empty.iterdir()) == []
    run_fila(*args, "-o", out, "-quiet", mpi=2, check=0)
    assert same_data(out, reference / "F.h5") and leftovers(folder) == []


def test_a_full_disk_under_a_branch_shared_by_two_ranks_stops_both_and_resumes(tmp_path, full_disk, whirl_start):
    """-cont_ranks_per_branch 2: the group's rank 0 writes each point while both integrate the segments;
    the disk full mid-branch stops both at the next point (exit 1, one line, none aborted), the .partial
    holds the points so far, not complete; the rerun with room resumes it and ends as the run never
    stopped."""
    args = [*whirl_start[0], "-cont_max_points", 5, "-cont_ranks_per_branch", 2]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    need = needs(full_disk, args, reference, reference / "F.h5", tmp_path)
    out = folder / "F.h5"
    # the writer reserves RESERVE_MIN ahead of every point: the disk is full half way through the points
    res = run_fila(*args, "-o", out, "-quiet", mpi=2, env=disk(full_disk, folder, RESERVE_MIN + need // 2))
    stopped_together(res, "continue", f"{out}.partial")
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5.partial"]
    with h5py.File(f"{out}.partial", "r") as fh:
        assert not fh.attrs["complete"] and 0 < len(fh["points"]) < 5
    res = run_fila(*args, "-o", out, "-quiet", mpi=2)
    assert res.returncode == 0, res.stderr
    assert same_data(out, reference / "F.h5") and leftovers(folder) == []


@pytest.mark.slow
def test_a_full_disk_under_a_torus_branch_on_two_ranks_stops_both_and_goes_on_from_its_file(tmp_path, full_disk):
    """QP1's torus branch (5 nodes) on 2 ranks, the file rewritten whole at each point by rank 0: its
    second point finds the disk full, and both ranks stop before the next (exit 1, one line, none
    aborted), the file as the first point left it; the rerun from it with room appends to it."""
    ivp = tmp_path / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", os.path.join(ROOT, "tests", "data",
             "qp1_k0_f138_state.npy"), "-ivp_perturb", 0, "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp,
             "-quiet", check=0)
    folder = tmp_path / "run"
    folder.mkdir()
    out = folder / "F.h5"
    common = ["torus", "-torus_nodes", 5, "-torus_tail_max", 0.5, "-torus_stability", 0, "-cont_ds", 0.01,
              "-cont_end", 139, "-o", out, "-quiet"]
    # room for the claim and the file of one point (30 kB), not for that of two (60 kB more)
    res = run_fila(*common, "-torus_init_file", ivp, "-cont_max_points", 3, mpi=2, env=disk(full_disk, folder, 60000))
    stopped_together(res, "torus", out)
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5"]
    _, (first,) = read_points(out)
    res = run_fila(*common, "-torus_init_file", out, "-cont_max_points", 2, mpi=2)
    assert res.returncode == 0, res.stderr
    _, points = read_points(out)
    assert len(points) == 2 and np.array_equal(points[0]["data"]["circle"], first["data"]["circle"])
    assert points[1]["params"]["f"] > first["params"]["f"] and leftovers(folder) == []


@pytest.mark.parametrize("command", ["sweep", "spectrum", "continue"])
def test_a_full_disk_at_a_farms_first_claim_on_two_ranks_stops_every_rank_with_one_line(tmp_path, full_disk,
                                                                                        command):
    """No room for the first claim either rank takes (a sweep's or spectrum's point, a branch of two):
    every rank stops together after its own items (none taken), exit 1 with rank 0's one line naming the
    claim, none aborted, nothing on disk."""
    args = [*COMMANDS[command][0]]
    if command == "continue":
        args[args.index("-fil_kappa0") + 1] = f"{K3},2"        # a branch for each rank
    res = run_fila(*args, "-o", tmp_path / "F.h5", "-quiet", mpi=2, env=disk(full_disk, tmp_path, 0))
    stopped_together(res, command, f"{tmp_path}/F*.claim")
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


# command -> (its arguments, the option that resumes it): runs whose .partial grows at many flushes (a
# branch at every point; an IVP whose frames fill their first chunk of 64 and take a second)
GROWING = {"ivp": (["ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 3, "-ivp_dt", 0.002, "-ivp_output_dt", 0.02],
                   "-ivp_resume"),
           "continue": COMMANDS["continue"]}
WINDOW = 12        # writes before the superblock's, and it: one whole flush of a branch point or of a new chunk


def partial_writes(lib, args, folder, log):
    """(offset, size) of every write of an unfaulted run into folder/F.h5.partial, in order."""
    res = on_full_disk(lib, args, folder, 10 ** 12, files="F.h5.partial", log=log)
    assert res.returncode == 0, res.stderr
    return [tuple(map(int, line.split())) for line in log.read_text().splitlines()]


def metadata_flush(writes):
    """The indices of the WINDOW writes that end with the superblock's (offset 0) in the first flush past a
    third of the run that makes the file longer: new chunks or objects, the metadata pointing to them, and
    the superblock that records the file's new end. A write that fails among them stops HDF5 with its
    metadata half written."""
    end = 0
    for k, (offset, size) in enumerate(writes):
        if offset + size > end and k > len(writes) // 3:
            superblock = next(j for j in range(k, len(writes)) if writes[j][0] == 0)
            return range(superblock - WINDOW + 1, superblock + 1)
        end = max(end, offset + size)
    raise AssertionError("no write past a third of the run makes the file longer")


def readable(partial):
    """A problem with the .partial `partial` (None: it opens, is not complete, and every dataset reads back
    through its checksum)."""
    try:
        with h5py.File(partial, "r") as fh:
            if fh.attrs["complete"]:
                return "marked complete"
            fh.visititems(lambda name, node: node[()] if isinstance(node, h5py.Dataset) else None)
    except (OSError, RuntimeError, KeyError) as err:
        return f"unreadable ({str(err).splitlines()[0]})"
    return None


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(GROWING))
def test_an_eio_inside_a_metadata_flush_keeps_the_partial_readable_and_the_rerun_exact(tmp_path, full_disk, command):
    """The disk fails (EIO) at each write of one whole flush that makes the .partial longer, its metadata
    included, and stays failed: for every one, one line naming the .partial and EIO, exit 1, nothing renamed
    or left beside it, the .partial readable through its checksums, and the rerun after the fault ends bit
    for bit as an unfaulted run."""
    args, resume = GROWING[command]
    reference = tmp_path / "ref"
    reference.mkdir()
    writes = partial_writes(full_disk, args, reference, tmp_path / "writes")
    wrong = {}
    for k in metadata_flush(writes):
        folder = tmp_path / f"w{k}"
        folder.mkdir()
        res = on_full_disk(full_disk, args, folder, sum(size for _, size in writes[:k]), 5, files="F.h5.partial")
        partial = folder / "F.h5.partial"
        problems = []
        if res.returncode != 1 or res.stderr.strip() != (f"fila {command}: error: cannot write {partial}: EIO "
                                                         "(Input/output error)"):
            problems.append(f"exit {res.returncode}: {res.stderr.strip()[-300:]}")
        if sorted(p.name for p in folder.iterdir()) != ["F.h5.partial"]:
            problems.append(f"left {sorted(p.name for p in folder.iterdir())}")
        problem = readable(partial) if partial.exists() else "no .partial"
        if problem:
            problems.append(problem)
        res = run_fila(*args, *([resume] if resume else []), "-o", folder / "F.h5", "-quiet")
        if res.returncode != 0:
            problems.append(f"rerun exit {res.returncode}: {res.stderr.strip()[-300:]}")
        elif not same_data(folder / "F.h5", reference / "F.h5") or leftovers(folder) or partial.exists():
            problems.append("rerun not bit for bit, or files left")
        if problems:
            wrong[f"write {k} of {len(writes)} (offset {writes[k][0]}, {writes[k][1]} bytes)"] = problems
    assert not wrong, "\n".join(f"{k}: {'; '.join(v)}" for k, v in wrong.items())


@pytest.mark.parametrize("command", ["continue", "ivp"])
@pytest.mark.parametrize("code, name", [(5, "EIO"), (28, "ENOSPC")])
def test_a_last_good_copy_that_cannot_be_written_stops_the_run_and_keeps_the_partial(tmp_path, full_disk, command,
                                                                                     code, name):
    """The disk fails, or is full, under the .partial's first last good copy (a branch's first point, an
    IVP's first checkpoint): one line naming the copy and the errno, exit 1, the .partial alone left, as its
    flush wrote it, and the rerun ends bit for bit."""
    args, resume = COMMANDS[command]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    run_fila(*args, "-o", reference / "F.h5", "-quiet", check=0)
    res = on_full_disk(full_disk, args, folder, 0, code, files="F.h5.partial.good.tmp.*")
    good = folder / "F.h5.partial.good"
    assert res.returncode == 1 and res.stderr.strip() == (f"fila {command}: error: cannot write {good}: {name} "
                                                          f"({os.strerror(code)})"), res.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5.partial"]
    assert readable(folder / "F.h5.partial") is None
    run_fila(*args, *([resume] if resume else []), "-o", folder / "F.h5", "-quiet", check=0)
    assert same_data(folder / "F.h5", reference / "F.h5")
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5"]


def killed(args, partial, points, sig):
    """`fila ARGS` (a branch) sent `sig` once its .partial holds `points` points; its exit status."""
    job = subprocess.Popen([sys.executable, "-m", "fila_petsc", *map(str, args)], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and job.poll() is None:
        try:
            with h5py.File(partial, "r", locking=False) as fh:
                if int(fh.attrs["points_done"]) >= points:
                    break
        except (OSError, KeyError, RuntimeError):   # not there yet, or read while written
            pass
        time.sleep(0.02)
    job.send_signal(sig)
    return job.wait(timeout=60)


def test_a_partial_torn_under_a_kill_resumes_from_its_last_good_copy(tmp_path):
    """SIGTERM leaves the .partial alone, closed whole; a SIGKILL leaves its last good copy beside it, and
    where the kill tore the .partial (cut here to half its size, as a kill in the middle of a flush may
    leave it), the rerun resumes from the copy: bit for bit, nothing left beside the result."""
    args, _ = COMMANDS["continue"]
    reference, folder = tmp_path / "ref", tmp_path / "run"
    reference.mkdir()
    folder.mkdir()
    run_fila(*args, "-o", reference / "F.h5", "-quiet", check=0)
    out, partial = folder / "F.h5", folder / "F.h5.partial"
    assert killed([*args, "-o", out, "-quiet"], partial, 2, signal.SIGTERM) == 143
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5.partial"]
    assert killed([*args, "-o", out, "-quiet"], partial, 5, signal.SIGKILL) == -signal.SIGKILL
    assert (folder / "F.h5.partial.good").exists()
    partial.write_bytes(partial.read_bytes()[:partial.stat().st_size // 2])
    run_fila(*args, "-o", out, "-quiet", check=0)
    assert same_data(out, reference / "F.h5")
    assert sorted(p.name for p in folder.iterdir()) == ["F.h5"]
