"""A run never writes a wrong file: resumes refuse other settings, claims exclude live jobs, bad input is
refused before any work with one line, every multi-point command resumes, every rank exits."""
import json
import os
import socket
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from conftest import run_fila, stopped

IVP = ["-fil_f", 40, "-ivp_t_final", 4.0, "-ivp_dt", 0.002, "-ivp_output_dt", 0.01, "-quiet"]
K3 = 2.356194490192345


def one_line_error(res, *words):
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.mark.slow
def test_ivp_resume_with_another_step_is_refused_and_a_longer_run_is_exact(tmp_path):
    h5 = tmp_path / "cut.h5"
    partial = str(h5) + ".partial"
    assert stopped("ivp", [*IVP, "-o", h5], partial, lambda fh: fh["trajectory/t"].shape[0] > 20) == 143
    res = run_fila("ivp", *IVP, "-ivp_dt", 0.001, "-o", h5, "-ivp_resume")
    assert res.returncode == 1
    one_line_error(res, "-ivp_dt: 0.002 -> 0.001", partial)
    res = run_fila("ivp", *IVP, "-o", h5)                    # a stopped run is not overwritten silently
    assert res.returncode == 1 and "-ivp_resume" in res.stderr
    full = tmp_path / "full.h5"
    run_fila("ivp", *IVP, "-ivp_t_final", 5.0, "-o", full, check=0)
    run_fila("ivp", *IVP, "-ivp_t_final", 5.0, "-o", h5, "-ivp_resume", check=0)   # exact: only longer
    with h5py.File(full) as a, h5py.File(h5) as b:
        assert np.array_equal(a["trajectory/q"][()], b["trajectory/q"][()])
        assert b.attrs["complete"] and b["ivp"].attrs["t_final"] == 5.0
        assert json.loads(b.attrs["summary"])["t_final"] == pytest.approx(5.0)
        changed = json.loads(b.attrs["resumes"])[-1]["changed"]
        assert changed == ["-ivp_t_final: 4.0 -> 5.0"]


def test_branch_resume_with_another_beta_is_refused(tmp_path):
    args = ["-fil_kappa0", K3, "-fil_f", 0, "-cont_end", 19, "-cont_ds_max", 0.2, "-quiet"]
    out = tmp_path / "b.h5"
    partial = str(out) + ".partial"
    assert stopped("continue", [*args, "-o", out], partial, lambda fh: len(fh["points"]) >= 3) == 143
    res = run_fila("continue", *args, "-fil_beta", 1.2, "-o", out)
    assert res.returncode != 0
    one_line_error(res, "-fil_beta: 1.0 -> 1.2")
    with h5py.File(partial) as fh:
        assert not fh.attrs["complete"] and fh["params"].attrs["beta"] == 1.0
    assert not list(tmp_path.glob("*.claim"))


def test_a_live_claim_excludes_and_a_dead_one_is_taken_over(tmp_path):
    out = tmp_path / "c.h5"
    holder = subprocess.Popen(["sleep", "60"])
    try:
        with open(str(out) + ".claim", "w") as fh:
            json.dump({"host": socket.gethostname(), "pid": holder.pid, "token": "other", "started": "now"}, fh)
        res = run_fila("ivp", *IVP, "-ivp_t_final", 0.1, "-o", out)
        assert res.returncode == 75
        one_line_error(res, f"pid {holder.pid}")
        assert not out.exists() and os.path.exists(str(out) + ".claim")
    finally:
        holder.kill()
        holder.wait()
    run_fila("ivp", *IVP, "-ivp_t_final", 0.1, "-o", out, check=0)        # its holder is gone: stale
    assert out.exists() and not os.path.exists(str(out) + ".claim")


@pytest.mark.slow
def test_two_jobs_on_one_branch_without_file_locks(tmp_path):
    args = ["continue", "-fil_kappa0", K3, "-fil_f", 0, "-cont_end", 19, "-cont_ds_max", 0.2, "-quiet"]
    out = tmp_path / "two.h5"
    env = dict(os.environ, HDF5_USE_FILE_LOCKING="FALSE")
    cmd = [sys.executable, "-m", "fila_petsc", *map(str, args), "-o", str(out)]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    while not os.path.exists(str(out) + ".partial") and first.poll() is None:
        time.sleep(0.05)
    second = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert first.wait(timeout=300) == 0
    assert second.returncode == 75 and "being computed by another job" in second.stderr
    ref = tmp_path / "ref.h5"
    run_fila(*args, "-o", ref, check=0)
    with h5py.File(out) as a, h5py.File(ref) as b:
        assert a.attrs["complete"]
        assert [a["points"][k].attrs["lam"] for k in a["points"]] == [b["points"][k].attrs["lam"] for k in b["points"]]


@pytest.mark.parametrize("args, words", [
    (["-steady_snes_typ", "newtontr"], ["-steady_snes_typ"]),
    (["-steady_snes_type", "newtonxx"], ["newtonxx"]),
    (["-fil_N", 100000], ["-fil_N", "GiB"]),
    (["-fil_f", "0:1e12:1"], ["-fil_f", "at most"]),
    (["-o", "/proc/nowhere/x.h5"], ["-o", "/proc/nowhere"]),
    (["-steady_init_file", "missing.h5"], ["-steady_init_file", "missing.h5"]),
    (["-steady_ksp_rtol", -1], ["-steady_ksp_rtol -1 is out of range: allowed [0, 1)"]),
    (["-steady_snes_max_it", 0], ["-steady_snes_max_it 0 is out of range"]),
    (["-steady_snes_max_it", "inf"], ["-steady_snes_max_it inf is out of range"]),
    (["-steady_snes_atol", "inf"], ["-steady_snes_atol inf is out of range: allowed finite, >= 0"]),
])
def test_bad_input_is_one_line_before_any_work(tmp_path, args, words):
    res = run_fila("steady", "-fil_f", 5, *args, "-quiet")
    assert res.returncode == 2
    one_line_error(res, *words)


def test_options_read_only_when_a_solve_ends_are_not_called_unused():
    # viewers and reasons are read at the end of a solve, after the check before work: still accepted
    res = run_fila("steady", "-fil_f", 5, "-steady_snes_converged_reason", "-quiet")
    assert res.returncode == 0 and "converged due to" in res.stdout, res.stderr


def test_bad_options_files_are_one_line(tmp_path):
    garbage = tmp_path / "garbage.opts"
    garbage.write_text("-fil_f 5\nthis is not an option\n")
    binary = tmp_path / "binary.opts"
    binary.write_bytes(bytes(range(256)))
    for path, word in [(tmp_path / "missing.opts", "No such file"), (garbage, "line 2"), (binary, "not a text")]:
        res = run_fila("steady", "-options_file", path)
        assert res.returncode == 2
        one_line_error(res, "-options_file", word)


@pytest.mark.slow
def test_bad_start_files_leave_nothing_behind(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["x"] = np.zeros(3)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(40))
    nan = tmp_path / "nan.npy"
    q = np.tile([1.0, 0, 0, 0], (20, 1))
    q[3, 2] = np.nan
    np.save(nan, q)
    out = tmp_path / "out.h5"
    for path in (tmp_path / "missing.h5", foreign, truncated):
        res = run_fila("continue", "-fil_f", 0, "-cont_end", 5, "-cont_init_file", path, "-o", out)
        assert res.returncode == 2
        one_line_error(res, "-cont_init_file", str(path))
    res = run_fila("continue", "-cont_branch", "periodic", "-fil_f", 40, "-cont_end", 45,
                   "-cont_init_file", foreign, "-o", out)
    assert res.returncode == 2
    res = run_fila("ivp", "-ivp_init", "file", "-ivp_init_file", nan, "-o", out)
    one_line_error(res, "-ivp_init_file", "non-finite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["foreign.h5", "nan.npy", "truncated.h5"]


def test_unset_model_options_come_from_the_start_file(tmp_path):
    a = tmp_path / "a.h5"
    run_fila("ivp", "-fil_f", 45, "-fil_kappa0", 0.5, "-ivp_t_final", 0.05, "-o", a, "-quiet", check=0)
    b = tmp_path / "b.h5"
    res = run_fila("ivp", "-fil_kappa0", 0.25, "-ivp_init", "file", "-ivp_init_file", a, "-ivp_t_final", 0.05,
                   "-o", b, check=0)
    assert "-fil_f 45.0 (not given here)" in res.stdout and "kappa0" not in res.stdout.split("\n")[0]
    with h5py.File(b) as fh:
        assert fh["params"].attrs["f"] == 45.0 and fh["params"].attrs["kappa0"] == 0.25


@pytest.mark.slow
def test_spectrum_sweep_writes_each_point_and_resumes(tmp_path):
    args = ["-fil_kappa0", K3, "-fil_f", "10:20:5", "-eps_nev", 3, "-quiet"]
    ref = tmp_path / "ref.h5"
    run_fila("spectrum", *args, "-o", ref, check=0)
    out = tmp_path / "s.h5"
    run_fila("spectrum", *args, "-o", out, check=0)
    os.remove(out)
    os.remove(tmp_path / "s.h5.points" / "p00001.h5")
    mtime = os.path.getmtime(tmp_path / "s.h5.points" / "p00000.h5")
    run_fila("spectrum", *args, "-o", out, check=0)                       # only the missing point again
    assert os.path.getmtime(tmp_path / "s.h5.points" / "p00000.h5") == mtime
    with h5py.File(ref) as a, h5py.File(out) as b:
        for k in a["points"]:
            assert np.array_equal(a["points"][k]["eigenvalues"][()], b["points"][k]["eigenvalues"][()])
    res = run_fila("spectrum", *args, "-eps_nev", 4, "-o", out)          # finished points of other settings
    assert res.returncode == 2 and "-eps_nev: 3 -> 4" in res.stderr


@pytest.mark.parametrize("command, args", [
    ("continue", ["-fil_f", 0, "-cont_end", 5, "-o", "b.h5"]),
    ("sweep", ["-fil_f", 30, "-sweep_t_min", 2, "-sweep_window", 1, "-sweep_check", 1, "-sweep_t_max", 2,
               "-o", "s.h5"]),
    ("spectrum", ["-fil_f", 5, "-eps_nev", 2, "-o", "e.h5"]),
])
def test_every_rank_exits_when_some_have_no_work(tmp_path, command, args):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        t0 = time.time()
        run_fila(command, *args, "-quiet", mpi=3, timeout=120, check=0)
        assert time.time() - t0 < 100
        assert not list(tmp_path.rglob("*.claim"))
    finally:
        os.chdir(cwd)


def test_a_torn_checkpoint_is_never_resumed_from(tmp_path):
    # a SIGKILL while a checkpoint is written tears that slot: its digest fails, the other slot (one
    # checkpoint older) is used and the frames after it are dropped, to be written again
    from fila_petsc.io.hdf5 import TrajectoryWriter
    from fila_petsc.model.params import FilamentParams
    p = FilamentParams(N=3)
    path = str(tmp_path / "t.h5")
    identity = {"code": '"test"'}
    w = TrajectoryWriter(path, p, {}, "", 1.0, identity)
    for n in (10, 20):
        q = np.full((3, 4), float(n))
        w.append(float(n), n, q, np.zeros((3, 3)), np.zeros(3), 0.0, {"n": n, "t": float(n), "q": q})
    w.close()
    with h5py.File(path + ".partial", "a") as fh:
        assert sorted(fh["checkpoint"]) == ["a", "b"]
        torn = fh["checkpoint/b"][()]
        torn[-3] ^= 0xFF
        fh["checkpoint/b"][...] = torn
    w = TrajectoryWriter(path, p, {}, "", 1.0, identity, resume=True)
    ck = w.checkpoint()
    assert ck["n"] == 10 and np.array_equal(ck["q"], np.full((3, 4), 10.0))
    assert list(w.fh["trajectory/step"][()]) == [10]
    w.close()
    with h5py.File(path + ".partial", "a") as fh:        # both torn: refused, naming the file
        for slot in ("a", "b"):
            fh[f"checkpoint/{slot}"][0] ^= 0xFF
    with pytest.raises(ValueError, match="no intact checkpoint"):
        TrajectoryWriter(path, p, {}, "", 1.0, identity, resume=True)


def flip_bytes(path, dataset, count=64):
    """Random bytes written over the middle of a dataset's first stored chunk, behind HDF5's back (what
    a bad disk or a stray writer does)."""
    with h5py.File(path, "r") as fh:
        info = fh[dataset].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2 - count // 2)
        fh.write(np.random.default_rng(5).integers(0, 256, count, dtype=np.uint8).tobytes())


@pytest.mark.slow
def test_changed_bytes_in_kept_data_are_refused(tmp_path):
    """Bytes changed inside the frames of a stopped IVP's .partial, of a finished sweep point, or of a
    finished branch: the resume or the rerun that would keep them refuses, naming the file and the
    dataset (their Fletcher-32 checksums), and nothing is marked complete."""
    from fila_petsc.io.hdf5 import TrajectoryWriter
    from fila_petsc.model.params import FilamentParams
    p, path, identity = FilamentParams(N=3), str(tmp_path / "t.h5"), {"code": '"test"'}
    w = TrajectoryWriter(path, p, {}, "", 1.0, identity)
    for n in range(1, 40):
        q = np.full((3, 4), float(n))
        w.append(float(n), n, q, np.zeros((3, 3)), np.zeros(3), 0.0, {"n": n, "t": float(n), "q": q})
    w.close()
    flip_bytes(path + ".partial", "trajectory/q")
    with pytest.raises(ValueError, match=r"t\.h5\.partial: its dataset /trajectory/q fails its checksum"):
        TrajectoryWriter(path, p, {}, "", 1.0, identity, resume=True)
    assert not os.path.exists(path)
    sweep = tmp_path / "map.h5"
    args = ["sweep", "-fil_N", 10, "-fil_f", 10, "-sweep_t_max", 3, "-sweep_t_min", 1, "-sweep_window", 0.5,
            "-sweep_check", 0.25, "-o", sweep, "-quiet"]
    run_fila(*args, check=0)
    point = tmp_path / "map.h5.points" / "p00000.h5"
    flip_bytes(point, "trajectory/q")
    res = run_fila(*args, check=2)
    one_line_error(res, "p00000.h5", "/trajectory/q fails its checksum")
    ivp = tmp_path / "i.h5"                                  # a finished IVP that a rerun would keep
    run_fila("ivp", "-fil_N", 10, "-ivp_t_final", 0.5, "-o", ivp, "-quiet", check=0)
    flip_bytes(ivp, "trajectory/q")
    one_line_error(run_fila("ivp", "-fil_N", 10, "-ivp_t_final", 0.5, "-o", ivp, "-quiet", check=2), "i.h5",
                   "/trajectory/q fails its checksum")
    branch = tmp_path / "b.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 31, "-o", branch, "-quiet", check=0)
    flip_bytes(branch, "points/000000/q", count=16)
    res = run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 31, "-o", branch, "-quiet", check=2)
    one_line_error(res, "b.h5", "/points/000000/q fails its checksum")


def test_unreadable_inputs_and_claims_are_named(tmp_path):
    """A .npy of strings as a start state, a truncated finished branch, an empty claim file: one line
    naming the file (no traceback, no empty name), before any work."""
    strings = tmp_path / "s.npy"
    np.save(strings, np.array(["a", "b"]))
    res = run_fila("ivp", "-ivp_init", "file", "-ivp_init_file", strings, "-ivp_t_final", 0.01)
    assert res.returncode == 2
    one_line_error(res, "-ivp_init_file", "s.npy", "expected a (20, 4) array of numbers")
    branch = tmp_path / "c.h5"
    args = ["continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 31, "-o", branch, "-quiet"]
    run_fila(*args, check=0)
    branch.write_bytes(branch.read_bytes()[:3000])
    one_line_error(run_fila(*args, check=2), "c.h5 is unreadable", "remove it")
    from fila_petsc.io.claims import Holder
    assert str(Holder("x.h5.claim", {}, 3.0)) == "an unreadable claim file, written 3 s ago (x.h5.claim)"


def test_a_finished_ivp_is_kept_or_refused_never_overwritten_silently(tmp_path):
    """A finished `fila ivp -o F` rerun: with the same settings F is kept (exit 0, its summary written
    again); with another -fil_f refused before the run (exit 2, naming the difference); -overwrite
    replaces it."""
    out, summary = tmp_path / "i.h5", tmp_path / "i.json"
    args = ["ivp", "-fil_N", 10, "-ivp_t_final", 0.05, "-o", out, "-quiet"]
    run_fila(*args, check=0)
    before = out.read_bytes()
    run_fila(*args, "-summary", summary, check=0)
    assert out.read_bytes() == before and json.loads(summary.read_text())["steps"] == 50
    res = run_fila(*args, "-fil_f", 5, check=2)
    one_line_error(res, "-o", "made with other settings: -fil_f: 0.0 -> 5.0", "-overwrite replaces it")
    assert out.read_bytes() == before
    run_fila(*args, "-fil_f", 5, "-overwrite", check=0)
    with h5py.File(out) as fh:
        assert fh["params"].attrs["f"] == 5.0


def test_a_steady_state_claims_its_output(tmp_path):
    """`fila steady -o F` at one point claims F like every other writer: while a live job holds the claim
    a second one exits 75 naming it, and F is not written."""
    out = tmp_path / "s.h5"
    holder = subprocess.Popen(["sleep", "60"])
    try:
        with open(str(out) + ".claim", "w") as fh:
            json.dump({"host": socket.gethostname(), "pid": holder.pid, "token": "other", "started": "now"}, fh)
        res = run_fila("steady", "-fil_N", 10, "-o", out)
        assert res.returncode == 75 and not out.exists()
        one_line_error(res, f"pid {holder.pid}")
    finally:
        holder.kill()
        holder.wait()


def test_two_torus_jobs_on_one_output_exclude_each_other(tmp_path):
    """`fila torus -o F` claims F as every other writer does: while a live job holds the claim a second
    one exits 75 naming it, before any work."""
    out = tmp_path / "t.h5"
    holder = subprocess.Popen(["sleep", "60"])
    try:
        with open(str(out) + ".claim", "w") as fh:
            json.dump({"host": socket.gethostname(), "pid": holder.pid, "token": "other", "started": "now"}, fh)
        ivp = tmp_path / "i.h5"
        run_fila("ivp", "-fil_N", 10, "-ivp_t_final", 0.05, "-o", ivp, "-quiet", check=0)
        res = run_fila("torus", "-fil_N", 10, "-torus_init_file", ivp, "-o", out)
        assert res.returncode == 75
        one_line_error(res, f"pid {holder.pid}")
    finally:
        holder.kill()
        holder.wait()


def test_a_file_that_reads_back_wrong_is_never_renamed_into_place(tmp_path, monkeypatch):
    """A finished trajectory is read back through its checksums before it takes its name: one that fails
    stays the .partial (the error names it), never the result."""
    import fila_petsc.io.hdf5 as hdf5
    from fila_petsc.model.params import FilamentParams
    path = str(tmp_path / "t.h5")
    w = hdf5.TrajectoryWriter(path, FilamentParams(N=3), {}, "", 1.0, {"code": '"test"'})
    q = np.ones((3, 4))
    w.append(1.0, 1, q, np.zeros((3, 3)), np.zeros(3), 0.0, {"n": 1, "t": 1.0, "q": q})

    def fails(p):
        raise hdf5.ChecksumError(f"{p}: its dataset /trajectory/q fails its checksum")
    monkeypatch.setattr(hdf5, "verified", fails)
    with pytest.raises(hdf5.ChecksumError, match=r"t\.h5\.partial"):
        w.finish({})
    assert not os.path.exists(path) and os.path.exists(path + ".partial")


@pytest.mark.parametrize("command, args", [
    ("orbit", ["-orbit_init_file", "IN"]), ("continue", ["-cont_init_file", "IN", "-cont_end", 3]),
    ("spectrum", ["-steady_init", "file", "-steady_init_file", "IN"]),
    ("sweep", ["-ivp_init", "file", "-ivp_init_file", "IN", "-fil_f", "1,2"]), ("bisect", ["-bisect_a", "IN",
                                                                                        "-bisect_b", "arc"]),
    ("torus", ["-torus_init_file", "IN"])])
def test_an_output_that_is_an_input_is_refused_before_any_work(tmp_path, command, args):
    """-o naming the start file the run reads: one line naming both, exit 2, the input unchanged."""
    start = tmp_path / "i.h5"
    run_fila("ivp", "-fil_N", 10, "-ivp_t_final", 0.05, "-o", start, "-quiet", check=0)
    before = start.read_bytes()
    res = run_fila(command, "-fil_N", 10, *[start if a == "IN" else a for a in args], "-o", start)
    assert res.returncode == 2 and f"-o {start} is the -" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and start.read_bytes() == before


def test_a_finished_output_made_otherwise_or_no_result_is_refused_not_replaced(tmp_path):
    """A finished `fila steady -o F` (or the file of a spectrum's points) rerun with another -fil_f is
    refused before any work naming the difference (-overwrite replaces it); the same settings replace it;
    a file that is no fila result (a text file) is refused by every writer, sweep's map included."""
    out = tmp_path / "s.h5"
    args = ["steady", "-fil_N", 10, "-fil_f", 10, "-o", out, "-quiet"]
    run_fila(*args, check=0)
    before = out.read_bytes()
    res = run_fila(*args, "-fil_f", 12, check=2)
    one_line_error(res, "-o", "made with other settings: -fil_f: 10.0 -> 12.0", "-overwrite replaces it")
    assert out.read_bytes() == before
    run_fila(*args, check=0)
    run_fila(*args, "-fil_f", 12, "-overwrite", check=0)
    with h5py.File(out) as fh:
        assert fh["points/000000"].attrs["param_f"] == 12.0
    points = tmp_path / "p.h5"
    run_fila("spectrum", "-fil_N", 10, "-fil_f", "0,5", "-o", points, "-quiet", check=0)
    res = run_fila("spectrum", "-fil_N", 10, "-fil_f", "0,6", "-o", points, "-quiet", check=2)
    one_line_error(res, "-o", "p.h5 was made with other settings", "-overwrite replaces it")
    notes = tmp_path / "notes.txt"
    notes.write_text("not a result\n")
    for command in (["steady"], ["ivp", "-ivp_t_final", 0.05], ["sweep", "-fil_f", "1,2"]):
        res = run_fila(*command, "-fil_N", 10, "-o", notes, "-quiet", check=2)
        one_line_error(res, "notes.txt", "not an HDF5 file")
    assert notes.read_text() == "not a result\n"


def test_changed_bytes_in_a_finished_spectrum_point_are_named(tmp_path):
    """A rerun that would skip a finished spectrum point whose state's bytes changed on disk refuses it
    before any work, naming the point's file and the dataset."""
    out = tmp_path / "s.h5"
    args = ["spectrum", "-fil_N", 10, "-fil_f", "0,10", "-o", out, "-quiet"]
    run_fila(*args, check=0)
    flip_bytes(tmp_path / "s.h5.points" / "p00000.h5", "points/000000/q")
    one_line_error(run_fila(*args, check=2), "p00000.h5", "/points/000000/q fails its checksum")
