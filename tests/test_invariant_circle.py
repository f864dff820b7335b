"""Invariant tori as invariant circles of the time-T map (problems/torus.py, states/torus.py, fila torus):
the interpolation, the exact Jacobian against differences, and QP1 at (0, 1, 138) against IVPs."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.torus import TorusProblem, interpolation
from fila_petsc.states.torus import circle_from_iterates, resampled
from fila_petsc.integrate.bdf import flow_map
from fila_petsc.model.tau import relaxation_time
from conftest import DATA, run_fila

QP1_STATE = os.path.join(DATA, "qp1_k0_f138_state.npy")     # an IVP from upright at (0, 1, 138) at t = 15 tau


def test_interpolation_is_exact_for_trigonometric_polynomials_of_the_nodes_degree():
    K, shift = 9, 0.37
    th = 2 * np.pi * np.arange(K) / K

    def g(x):
        return np.stack([np.cos(x) + 0.3 * np.sin(4 * x), np.sin(2 * x) - 0.1 * np.cos(3 * x)], axis=1)

    def dg(x):
        return np.stack([-np.sin(x) + 1.2 * np.cos(4 * x), 2 * np.cos(2 * x) + 0.3 * np.sin(3 * x)], axis=1)

    W, dW = interpolation(K, shift)
    np.testing.assert_allclose(W @ g(th), g(th + shift), atol=1e-13)
    np.testing.assert_allclose(dW @ g(th), dg(th + shift), atol=1e-12)
    th15 = 2 * np.pi * np.arange(15) / 15
    np.testing.assert_allclose(resampled(g(th), 15), g(th15), atol=1e-13)
    with pytest.raises(ValueError, match="odd"):
        interpolation(8, 0.0)


def test_the_assembled_jacobian_is_the_residuals_derivative():
    """On a circle near QP1 (5 nodes, 40 BDF5 steps): every column family (nodes, T, rho) of the exact
    Jacobian against central differences of the residual."""
    p = FilamentParams(N=20, kappa0=0.0, f=138.0)
    fil, tau = Filament(p), relaxation_time(p)
    T, rho = 1 / 11.15, 0.359
    it = [fil.canonical(np.load(QP1_STATE))]
    for _ in range(7):
        it.append(flow_map(fil, it[-1], T * tau, 40, 5))
    c, _ = circle_from_iterates(fil, it[0], it, rho, 5)
    pb = TorusProblem(p, it[0], 5, steps=40, order=5)
    X = np.concatenate([c.ravel(), [T, rho]])
    anchor = c + 0.01                                        # the phase rows away from their zero
    rows = pb.phase_rows(fil, anchor)
    J = pb.jacobian(fil, anchor, rows, X)
    rng = np.random.default_rng(1)
    for v in (np.append(rng.standard_normal(pb.nu - 2), [0, 0]), np.eye(pb.nu)[-2], np.eye(pb.nu)[-1]):
        h = 1e-6
        fd = (pb.residual_at(fil, anchor, rows, X + h * v) - pb.residual_at(fil, anchor, rows, X - h * v)) / (2 * h)
        assert np.max(np.abs(fd - J @ v)) < 1e-6 * np.max(np.abs(fd))


def test_qp1_as_an_invariant_circle_agrees_with_extrapolated_ivps(tmp_path):
    """QP1 at (0, 1, 138) from 3 tau of an IVP on it: T and rho of the circle (7 nodes, 100 BDF5 steps)
    against the IVPs' tip spectra at dt = 1e-3 and 5e-4 tau over t = 10-20 tau (f1 11.0819, 11.1370 /tau;
    fm/f1 0.35058, 0.35729; BDF2's error ~ dt^2, so extrapolated 11.1554 and 0.35953: docs/attractors.md).
    Then from that torus file with 11 nodes: the same to 1e-5 (the circle is smooth: spectral)."""
    ivp = tmp_path / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", QP1_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp, "-quiet", check=0)
    first = tmp_path / "t7.h5"
    res = run_fila("torus", "-torus_init_file", ivp, "-torus_nodes", 7, "-o", first, "-summary", tmp_path / "t7.json",
                   check=0)
    s7 = json.load(open(tmp_path / "t7.json"))["points"][0]
    assert abs(s7["f1"] - 11.1554) < 0.005 and abs(s7["rho"] - 0.35953) < 0.001, res.stdout
    assert s7["radius"] > 0.5 and s7["fourier_tail"] < 0.01
    res = run_fila("torus", "-torus_init_file", first, "-torus_nodes", 11, "-summary", tmp_path / "t11.json", check=0)
    s11 = json.load(open(tmp_path / "t11.json"))["points"][0]
    assert abs(s11["T"] - s7["T"]) < 1e-5 * s7["T"] and abs(s11["rho"] - s7["rho"]) < 1e-5, res.stdout


def test_qp1_followed_in_f_turns_as_the_ivps_say(tmp_path):
    """QP1 followed from f = 138 by the arclength stepper (9 nodes): fm/f1 falls with f at the rate of
    the IVP scan (0.35056 at 138, 0.31596 at 138.5 at dt = 1e-3: -0.069 per unit f)."""
    ivp = tmp_path / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", QP1_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp, "-quiet", check=0)
    res = run_fila("torus", "-torus_init_file", ivp, "-torus_nodes", 9, "-cont_end", 138.5, "-cont_ds", 0.02,
                   "-cont_max_points", 3, "-o", tmp_path / "b.h5", "-summary", tmp_path / "b.json", check=0)
    points = json.load(open(tmp_path / "b.json"))["points"]
    f = [p["f"] for p in points]
    assert len(points) == 3 and f[0] == 138 and f[0] < f[1] < f[2], res.stdout      # first step: 10 ds in f
    slope = (points[-1]["fm_over_f1"] - points[0]["fm_over_f1"]) / (f[-1] - f[0])
    assert -0.09 < slope < -0.05, res.stdout


def test_bad_input_and_a_start_without_a_torus(tmp_path):
    res = run_fila("torus", "-torus_nodes", 7)
    assert res.returncode == 2 and "-torus_init_file PATH is required" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-torus_nodes", 8)
    assert res.returncode == 2 and "-torus_nodes 8 is out of range: allowed odd, >= 5" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-torus_f1", 10, "-torus_fm", 6)
    assert res.returncode == 2 and "0 < fm <= f1/2" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-fil_f", 138)
    assert res.returncode == 1 and "neither a trajectory nor a torus file" in res.stderr
    steady = tmp_path / "steady.h5"                 # f = 20: the upright state relaxes, no line at all
    run_fila("ivp", "-fil_f", 20, "-ivp_t_final", 1, "-o", steady, "-quiet", check=0)
    res = run_fila("torus", "-torus_init_file", steady)
    assert res.returncode == 1 and "no second independent frequency" in res.stderr


def test_a_stopped_branch_keeps_its_points_and_goes_on_from_its_file(tmp_path):
    """SIGTERM during a continuation: exit 143 after the point in hand, the file holding every point so
    far; a rerun from that file starts at its last point."""
    ivp = tmp_path / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", QP1_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp, "-quiet", check=0)
    out = tmp_path / "b.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "torus", "-torus_init_file", str(ivp), "-torus_nodes", "5",
           "-torus_tail_max", "0.5", "-cont_end", "139", "-cont_ds", "0.01", "-o", str(out)]   # 5 nodes: cheap
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and not out.exists():
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 143 and "stopped by a signal" in stdout, stdout
    from fila_petsc.io.hdf5 import read_points
    _, points = read_points(out)
    last = points[-1]["params"]["f"]
    res = run_fila("torus", "-torus_init_file", out, "-torus_nodes", 5, "-torus_tail_max", 0.5,
                   "-summary", tmp_path / "r.json", check=0)
    again = json.load(open(tmp_path / "r.json"))["points"][0]
    assert again["f"] == last and abs(again["rho"] - points[-1]["attrs"]["rho"]) < 1e-6, res.stdout


def test_the_nodes_spread_over_two_ranks_give_the_one_rank_circle(tmp_path):
    """The nodes' flows shared out over two ranks (every rank running the same solve): the circle of one
    rank, to round-off."""
    ivp = tmp_path / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", QP1_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp, "-quiet", check=0)
    common = ["torus", "-torus_init_file", ivp, "-torus_nodes", 5, "-torus_tail_max", 0.5, "-quiet"]
    run_fila(*common, "-summary", tmp_path / "one.json", check=0)
    run_fila(*common, "-summary", tmp_path / "two.json", mpi=2, check=0)
    one, two = (json.load(open(tmp_path / f"{n}.json")) for n in ("one", "two"))
    assert two["node_flows"] == one["node_flows"] > 0
    for key in ("T", "rho", "radius"):
        assert abs(two["points"][0][key] - one["points"][0][key]) < 1e-12
