"""fila sweep: the phase map over a grid, point files usable by fila orbit, resume after a kill, MPI."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc.io.sweep_file import read_map
from conftest import DATA, run_fila

# Cheap settling: short windows. f = 20 is steady, f = 40 whirls (kappa0 = 0, beta = 1).
FAST = ["-sweep_t_min", 6, "-sweep_window", 3, "-sweep_check", 1.5, "-sweep_t_max", 20]
# where the time-step check is not the subject (its own tests are the first two)
UNCHECKED = [*FAST, "-sweep_dt_halvings", 0]


@pytest.mark.slow
def test_sweep_map_and_orbit_from_a_point(tmp_path):
    out = tmp_path / "map.h5"
    res = run_fila("sweep", "-fil_f", "20,40", *FAST, "-o", out, "-summary", tmp_path / "s.json", check=0)
    data, attrs = read_map(out)
    assert list(data["label"]) == ["steady", "whirling"], res.stdout
    assert data["settled"].all() and np.isnan(data["period"][0]) and np.isfinite(data["period"][1])
    assert abs(data["period"][1] - 0.3995) < 0.01 * 0.3995        # the whirling period (orbit: 0.39951 tau)
    assert attrs["swept"] == ["f"] and "-fil_f 20,40" in attrs["options"]
    # the whirl is the same with the step halved (checked once); the steady state is not checked
    with h5py.File(tmp_path / data["point_file"][1]) as fh:
        checks = json.loads(fh.attrs["summary"])["time_step_checks"]
    assert [(c["dt"], c["label"]) for c in checks] == [(2e-3, "whirling"), (1e-3, "whirling")]
    assert list(data["dt"]) == [2e-3, 1e-3] and np.isnan(data["dt_resolved"][0]) and data["dt_resolved"][1] == 1
    res = run_fila("sweep", "-fil_f", "20,40", *FAST, "-o", out, "-summary", tmp_path / "s2.json",
                   "-sweep_reclassify", "-classify_steady_spread", 1.0, check=0)      # whirling spreads 0.59 L
    again, _ = read_map(out)
    assert list(again["label"]) == ["steady", "steady"]
    assert json.load(open(tmp_path / "s2.json"))["computed_this_run"] == 0
    point = tmp_path / data["point_file"][1]
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", point, "-orbit_steps", 200, "-floquet_method", "none",
                   "-summary", tmp_path / "o.json", check=0)
    orbit = json.load(open(tmp_path / "o.json"))
    assert orbit["converged"] and abs(orbit["period"] - 0.399513) < 1e-4


@pytest.mark.slow
def test_a_state_of_the_fixed_step_is_not_taken_for_the_models(tmp_path):
    """From a state of the rosette that the step dt = 2e-3 tau makes at (pi/4, 1, 125.4) (ten petals,
    T = 1.0918 tau, read as in-plane beating; accurate shooting finds no orbit near it), dt = 1e-3
    settles into a five-petal one (P2, 0.544 tau) and 5e-4 into the tilted whirl (0.099 tau): the point
    is stored as the finest step has it and, two halvings allowed and the last two disagreeing, marked
    not resolved in the time step (hollow in the plot)."""
    out = tmp_path / "r.h5"
    res = run_fila("sweep", "-fil_kappa0", np.pi / 4, "-fil_f", 125.4, "-ivp_init", "file", "-ivp_perturb", 0,
                   "-ivp_init_file", os.path.join(DATA, "rosette_pi4_f125.4_dt2e-3.npy"), "-sweep_dt_halvings", 2,
                   "-o", out, check=0)
    data, _ = read_map(out)
    with h5py.File(tmp_path / data["point_file"][0]) as fh:
        summary = json.loads(fh.attrs["summary"])
    checks = summary["time_step_checks"]
    assert [(c["dt"], c["label"]) for c in checks] == [(2e-3, "in-plane beating"), (1e-3, "P2"), (5e-4, "whirling")]
    assert abs(checks[0]["periods"][0] - 1.0918) < 0.01 and abs(checks[1]["periods"][0] - 0.5443) < 0.01
    assert list(data["label"]) == ["whirling"] and abs(data["period"][0] - 0.0993) < 0.001
    assert data["dt"][0] == 5e-4 and data["dt_resolved"][0] == 0 and not summary["time_step_resolved"]
    assert "NOT RESOLVED in the time step" in res.stdout and "1 not resolved in the time step" in res.stdout


@pytest.mark.slow
def test_sweep_killed_and_rerun_recomputes_nothing_finished(tmp_path):
    args = ["-fil_f", "10,20,30,40", *UNCHECKED]
    full = tmp_path / "full.h5"
    run_fila("sweep", *args, "-o", full, "-quiet", mpi=2, check=0)
    cut = tmp_path / "cut.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "sweep", *map(str, args), "-o", str(cut)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    folder = str(cut) + ".points"
    deadline = time.time() + 300
    while time.time() < deadline and not (os.path.isdir(folder) and
                                          len([f for f in os.listdir(folder) if f.endswith(".h5")]) >= 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 143
    finished = {f: os.stat(os.path.join(folder, f)).st_mtime_ns for f in os.listdir(folder) if f.endswith(".h5")}
    assert 2 <= len(finished) < 4
    partial, attrs = read_map(cut)                                  # the map of the finished points
    assert len(partial["label"]) == len(finished) and not attrs["complete"]
    res = run_fila("sweep", *args, "-o", cut, "-summary", tmp_path / "cut.json", check=0)
    summary = json.load(open(tmp_path / "cut.json"))
    assert summary["computed_this_run"] == 4 - len(finished) and summary["complete"], res.stdout
    for f, mtime in finished.items():                              # finished points were not touched
        assert os.stat(os.path.join(folder, f)).st_mtime_ns == mtime
    a, _ = read_map(full)
    b, _ = read_map(cut)
    assert list(a["label"]) == list(b["label"]) == ["steady", "steady", "steady", "whirling"]
    np.testing.assert_array_equal(a["period"], b["period"])         # deterministic: same map bit for bit
    assert not list(tmp_path.glob("*.points/*.claim"))


@pytest.mark.slow
def test_sweep_bad_input_and_a_different_grid(tmp_path):
    res = run_fila("sweep", "-fil_f", 20, "-sweep_t_min", 2, "-o", tmp_path / "x.h5")
    assert res.returncode == 2 and "-sweep_t_min 2.0 is out of range" in res.stderr
    res = run_fila("sweep", "-fil_f", 20, "-o", tmp_path / "x.h5", "-sweep_sample_dt", 1e-4)
    assert res.returncode == 2 and "-sweep_sample_dt" in res.stderr
    res = run_fila("sweep", "-fil_f", 20)
    assert res.returncode == 2 and "-o PATH is required" in res.stderr
    out = tmp_path / "g.h5"
    run_fila("sweep", "-fil_f", 20, *UNCHECKED, "-o", out, "-quiet", check=0)
    res = run_fila("sweep", "-fil_f", 25, *UNCHECKED, "-o", out)
    assert res.returncode == 2 and "a different grid needs a different -o" in res.stderr
    with h5py.File(out) as fh:
        assert fh["label"][0] == b"steady"


@pytest.mark.slow
def test_plot_phase(tmp_path):
    out = tmp_path / "m.h5"
    run_fila("sweep", "-fil_f", "20,40", "-fil_beta", "1,1.1", *UNCHECKED, "-o", out, "-quiet", mpi=2, check=0)
    data, attrs = read_map(out)
    assert sorted(attrs["swept"]) == ["beta", "f"] and len(data["label"]) == 4
    assert list(data["label"][data["f"] == 20]) == ["steady", "steady"]
    res = run_fila("plot", "phase", out, "-o", tmp_path / "m.png", check=0)
    assert (tmp_path / "m.png").stat().st_size > 10000, res.stderr
    whirl = tmp_path / data["point_file"][(data["f"] == 40) & (data["beta"] == 1)][0]
    res = run_fila("plot", "animation", whirl, "-o", tmp_path / "w.mp4", check=0)     # GIF without ffmpeg
    movie = json.loads(res.stdout)["figure"]
    assert os.path.getsize(movie) > 10000 and movie.endswith((".mp4", ".gif"))
    res = run_fila("plot", "mu", whirl, "-o", tmp_path / "mu.png", check=0)
    assert (tmp_path / "mu.png").stat().st_size > 10000, res.stderr


@pytest.mark.slow
def test_sweep_refine_brackets_the_hopf_point_and_a_deeper_rerun_adds_only_new_points(tmp_path):
    """Two grid points (steady f = 20, whirling f = 40) refined 2 levels on 2 ranks: 30 and 35, both
    steady; a rerun 3 levels deep computes only f = 37.5 (whirling): the first Hopf point f* = 35.275
    (docs/published_values.md) lies in the final bracket [35, 37.5]."""
    out = tmp_path / "r.h5"
    run_fila("sweep", "-fil_f", "20,40", *UNCHECKED, "-sweep_refine", 2, "-o", out, "-quiet", mpi=2, check=0)
    data, attrs = read_map(out)
    assert list(data["f"]) == [20, 40, 30, 35] and list(data["level"]) == [0, 0, 1, 2] and attrs["complete"]
    assert list(data["label"]) == ["steady", "whirling", "steady", "steady"]
    res = run_fila("sweep", "-fil_f", "20,40", *UNCHECKED, "-sweep_refine", 3, "-o", out, "-summary", tmp_path / "s.json",
                   mpi=2, check=0)
    summary = json.load(open(tmp_path / "s.json"))
    assert summary["computed_this_run"] == 1 and summary["refined_points_per_level"] == [1, 1, 1], res.stdout
    assert summary["uniform_points_at_finest_spacing"] == 9
    data, _ = read_map(out)
    steady, whirl = data["f"][data["label"] == "steady"].max(), data["f"][data["label"] == "whirling"].min()
    assert (steady, whirl) == (35, 37.5) and steady < 35.275 < whirl
    assert os.path.exists(str(out) + ".points/r3_7.h5")             # its own level's index: stable under deeper runs
    # reclassified so that whirling reads as steady (it spreads 0.59 L): no cell is mixed, and the map
    # holds the grid alone, complete, with nothing computed
    res = run_fila("sweep", "-fil_f", "20,40", *UNCHECKED, "-sweep_refine", 3, "-o", out, "-summary", tmp_path / "r.json",
                   "-sweep_reclassify", "-classify_steady_spread", 1.0, check=0)
    data, attrs = read_map(out)
    summary = json.load(open(tmp_path / "r.json"))
    assert list(data["f"]) == [20, 40] and attrs["complete"] and summary["computed_this_run"] == 0, res.stdout


def test_sweep_refine_bad_input(tmp_path):
    res = run_fila("sweep", "-fil_f", 20, "-sweep_refine", 1, "-o", tmp_path / "x.h5")
    assert res.returncode == 2 and "-sweep_refine 1 needs a grid" in res.stderr
    res = run_fila("sweep", "-fil_f", "20,40,30", "-sweep_refine", 1, "-o", tmp_path / "x.h5")
    assert res.returncode == 2 and "strictly increasing or decreasing" in res.stderr
    res = run_fila("sweep", "-fil_f", "20,40", "-sweep_refine", 11, "-o", tmp_path / "x.h5")
    assert res.returncode == 2 and "-sweep_refine 11 is out of range: allowed [0, 10]" in res.stderr


def test_a_fading_asymmetry_does_not_settle_as_p2():
    """Two P2 windows whose mirror errors differ (0.21, then 0.118: the asymmetry of the start decaying
    along P1's weakly damped mode, as at (pi/32, 1, 250)) do not settle; the same error twice does; P1
    windows at the symmetry's floor settle."""
    from fila_petsc.attractors.classify import Classification
    from fila_petsc.attractors.settle import SettleSettings, agree
    s = SettleSettings()

    def window(label, mirror):
        return Classification(label, 0.8, [0.0514], {"spread": 1.0, "mirror_error": mirror})
    assert not agree(window("P2", 0.21), window("P2", 0.118), s)
    assert agree(window("P2", 0.118), window("P2", 0.121), s)
    assert agree(window("P1", 0.0049), window("P1", 0.0047), s)
