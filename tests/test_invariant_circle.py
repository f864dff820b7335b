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
from fila_petsc.io.hdf5 import read_points
from fila_petsc.problems.point import TorusPoint
from fila_petsc.problems.torus import TorusProblem, interpolation
from fila_petsc.spectra.torus import circle_multipliers, judged, transfer_matrix
from fila_petsc.states.torus import circle_from_iterates, resampled
from fila_petsc.integrate.bdf import flow_map
from fila_petsc.model.tau import relaxation_time
from conftest import DATA, run_fila

QP1_STATE = os.path.join(DATA, "qp1_k0_f138_state.npy")     # an IVP from upright at (0, 1, 138) at t = 15 tau
WHIRL_STATE = os.path.join(DATA, "whirl_pi4_f126.47_state.npy")   # the tilted whirl's orbit (100 BDF5 steps)
PI4 = 0.7853981633974483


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


def rotation(S):
    """exp(S) of a real skew-symmetric S (its eigen-decomposition)."""
    w, V = np.linalg.eig(S)
    return (V @ np.diag(np.exp(w)) @ np.linalg.inv(V)).real


def cocycle_multipliers(K, amplitude):
    """circle_multipliers, judged, of the linear map v(theta) -> Q(theta + 2 pi rho) D Q(theta)^T v(theta)
    over a rotation by rho: Q a smooth rotation-valued function of theta (not a trigonometric polynomial,
    the larger `amplitude` the richer), D a pair 1.2 e^{+-0.7i}, two own directions of 1 and a real -0.5;
    and how many of all the members lie more than 1e-3 off every circle."""
    n, rho = 5, 0.5 * (np.sqrt(5) - 1) / 2
    rng = np.random.default_rng(1)
    S1, S2 = rng.standard_normal((2, n, n))
    S1, S2 = S1 - S1.T, S2 - S2.T

    def Q(th):
        return rotation(amplitude * (0.3 * np.sin(th) * S1 + 0.2 * np.cos(2 * th) * S2))

    D = np.zeros((n, n))
    D[:2, :2] = 1.2 * np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    D[2, 2], D[3, 3], D[4, 4] = 1.0, 1.0, -0.5
    th = 2 * np.pi * np.arange(K) / K
    L = transfer_matrix([(Q(t + 2 * np.pi * rho) @ D @ Q(t).T, -np.eye(n)) for t in th], K, n, rho)
    own = np.column_stack([np.concatenate([Q(t)[:, j] for t in th]) for j in (2, 3)])
    off = np.min(np.abs(np.abs(np.linalg.eigvals(L))[:, None] - [1.2, 1.0, 0.5]), axis=1)
    return judged(circle_multipliers(L, K, n, own), 0.1), int(np.sum(off > 1e-3))


def test_circle_multipliers_of_a_reducible_linear_cocycle():
    """The cocycle's circles' radii are |D|'s, one kept member each, to spectral accuracy (25 nodes),
    while the aliased members lie off their circles (the choice matters); the own directions are found
    and the pair counted as two unstable directions. With 7 nodes for a richer Q the kept multipliers are
    wrong by 1 % and more, the own ones too: the stability is then reported as not resolved."""
    out, off = cocycle_multipliers(25, 1.0)
    np.testing.assert_allclose(out["moduli"], [1.2, 1.2, 1.0, 1.0, 0.5], atol=1e-9)
    assert list(out["own"]) == [False, False, True, True, False] and off >= 5
    assert out["resolved"] and out["unstable"] == 2 and out["undecided"] == 0
    out, _ = cocycle_multipliers(7, 3.0)
    assert abs(out["moduli"][0] - 1.2) > 0.01 and out["own_error"] > 0.01
    assert not out["resolved"] and out["unstable"] is None


@pytest.mark.slow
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


@pytest.fixture(scope="module")
def qp1_circle(tmp_path_factory):
    """QP1's circle of 7 nodes (100 BDF5 steps) from 3 tau of an IVP on it at (0, 1, 138), its multipliers
    computed: (torus file, its point's record, the run's output)."""
    ivp = tmp_path_factory.mktemp("qp1") / "qp1.h5"
    run_fila("ivp", "-fil_f", 138, "-ivp_init", "file", "-ivp_init_file", QP1_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 3, "-ivp_output_dt", 0.002, "-o", ivp, "-quiet", check=0)
    out = ivp.parent / "t7.h5"
    res = run_fila("torus", "-torus_init_file", ivp, "-torus_nodes", 7, "-o", out, "-summary", out.with_suffix(".json"),
                   check=0)
    return out, json.load(open(out.with_suffix(".json")))["points"][0], res.stdout


# the tests of the branch's mechanics (files, signals, ranks) use 5 nodes of 50 steps: cheap
COARSE = ["-torus_nodes", 5, "-torus_tail_max", 0.5, "-torus_steps", 50]


@pytest.fixture(scope="module")
def qp1_circle5(qp1_circle, tmp_path_factory):
    """QP1's circle of 5 nodes solved on one rank from the 7-node circle, its multipliers computed:
    (torus file, the run's summary)."""
    out = tmp_path_factory.mktemp("qp1_5") / "c5.h5"
    run_fila("torus", "-torus_init_file", qp1_circle[0], *COARSE, "-o", out, "-summary", out.with_suffix(".json"),
             "-quiet", check=0)
    return out, json.load(open(out.with_suffix(".json")))


@pytest.fixture(scope="module")
def qp1_branch(qp1_circle5):
    """The first 4 points of QP1's branch of 5-node circles from f = 138 towards 139 (its torus file)."""
    whole = qp1_circle5[0].parent / "whole.h5"
    run_fila("torus", "-torus_init_file", qp1_circle5[0], *COARSE, "-torus_stability", 0, "-cont_ds", 0.01,
             "-cont_end", 139, "-cont_max_points", 4, "-o", whole, "-quiet", check=0)
    return whole


@pytest.mark.slow
def test_qp1_as_an_invariant_circle_agrees_with_extrapolated_ivps(tmp_path, qp1_circle):
    """QP1 at (0, 1, 138) from 3 tau of an IVP on it: T and rho of the circle (7 nodes, 100 BDF5 steps)
    against the IVPs' tip spectra at dt = 1e-3 and 5e-4 tau over t = 10-20 tau (f1 11.0819, 11.1370 /tau;
    fm/f1 0.35058, 0.35729; BDF2's error ~ dt^2, so extrapolated 11.1554 and 0.35953: docs/attractors.md).
    Then from that torus file with 11 nodes: the same to 1e-5 (the circle is smooth: spectral)."""
    first, s7, stdout = qp1_circle
    assert abs(s7["f1"] - 11.1554) < 0.005 and abs(s7["rho"] - 0.35953) < 0.001, stdout
    assert s7["radius"] > 0.5 and s7["fourier_tail"] < 0.01
    # an attractor (IVPs go there): its normal multipliers inside the unit circle, its own two on it
    assert s7["unstable"] == 0 and s7["undecided"] == 0 and s7["leading_normal_modulus"] < 1, stdout
    assert s7["own_modulus_error"] < 1e-3 and len(s7["normal_moduli"]) == 57 - 2
    res = run_fila("torus", "-torus_init_file", first, "-torus_nodes", 11, "-torus_stability", 0,
                   "-summary", tmp_path / "t11.json", check=0)
    s11 = json.load(open(tmp_path / "t11.json"))["points"][0]
    assert abs(s11["T"] - s7["T"]) < 1e-5 * s7["T"] and abs(s11["rho"] - s7["rho"]) < 1e-5, res.stdout


@pytest.mark.slow
def test_qp1_followed_in_f_turns_as_the_ivps_say(tmp_path, qp1_circle):
    """QP1 followed from its 7-node circle at f = 138 by the arclength stepper: fm/f1 falls with f at the
    rate of the IVP scan (0.35056 at 138, 0.31596 at 138.5 at dt = 1e-3: -0.069 per unit f)."""
    res = run_fila("torus", "-torus_init_file", qp1_circle[0], "-torus_nodes", 7, "-torus_stability", 0,
                   "-torus_tail_max", 0.05, "-cont_end", 138.5, "-cont_ds", 0.02, "-cont_max_points", 3,
                   "-accuracy", 1e-6,        # Newton to 1e-6 rad: ample for a slope checked to 0.02
                   "-o", tmp_path / "b.h5", "-summary", tmp_path / "b.json", check=0)
    points = json.load(open(tmp_path / "b.json"))["points"]
    f = [p["f"] for p in points]
    assert len(points) == 3 and f[0] == 138 and f[0] < f[1] < f[2], res.stdout      # first step: 10 ds in f
    slope = (points[-1]["fm_over_f1"] - points[0]["fm_over_f1"]) / (f[-1] - f[0])
    assert -0.09 < slope < -0.05, res.stdout


@pytest.mark.slow
def test_bad_input_and_a_start_without_a_torus(tmp_path):
    res = run_fila("torus", "-torus_nodes", 7)
    assert res.returncode == 2 and "-torus_init_file PATH is required" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-torus_nodes", 8)
    assert res.returncode == 2 and "-torus_nodes 8 is out of range: allowed odd, >= 5" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-torus_f1", 10, "-torus_fm", 6)
    assert res.returncode == 2 and "0 < fm <= f1/2" in res.stderr
    res = run_fila("torus", "-torus_init_file", QP1_STATE, "-fil_f", 138)
    assert res.returncode == 1 and "neither a trajectory, an orbit nor a torus file" in res.stderr
    steady = tmp_path / "steady.h5"                 # f = 20: the upright state relaxes, no line at all
    run_fila("ivp", "-fil_f", 20, "-ivp_t_final", 1, "-o", steady, "-quiet", check=0)
    res = run_fila("torus", "-torus_init_file", steady)
    assert res.returncode == 1 and "no second independent frequency" in res.stderr
    res = run_fila("torus", "-torus_init_file", steady, "-torus_init_point", 0)
    assert res.returncode == 2 and "is not a torus file (the option picks a point of one)" in res.stderr


@pytest.mark.slow
def test_a_stopped_branch_keeps_its_points_and_goes_on_from_its_file(tmp_path, qp1_branch):
    """SIGTERM during a continuation: exit 143 after the point in hand, the file holding every point so
    far; a rerun from that file starts at its last point (the rerun's secant: the test below)."""
    out = tmp_path / "b.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "torus", "-torus_init_file", str(qp1_branch), *map(str, COARSE),
           "-torus_stability", "0", "-cont_end", "139", "-cont_ds", "0.01", "-o", str(out)]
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
    res = run_fila("torus", "-torus_init_file", out, *COARSE, "-torus_stability", 0, "-summary", tmp_path / "r.json",
                   check=0)
    again = json.load(open(tmp_path / "r.json"))["points"][0]
    assert again["f"] == last and abs(again["rho"] - points[-1]["attrs"]["rho"]) < 1e-6, res.stdout


@pytest.mark.slow
def test_a_rerun_goes_on_along_its_files_branch(tmp_path, qp1_circle, qp1_branch):
    """A torus file rerun with -cont_end takes its first step along the secant of the start point and
    the one before, in the file's chart: from point 2 of a branch its next point comes out as the
    branch's own point 3 (to 1e-7 in f); -o the same file appends (the start not written twice); back
    along a branch that never turned where -cont_end lies behind; bad points, appending at another
    resolution, model or from inside the file, appending back along the branch, and -o a start file that
    is not a torus file refused."""
    from fila_petsc.io.hdf5 import read_points
    common = ["torus", *COARSE, "-torus_stability", 0, "-cont_ds", 0.01, "-quiet"]
    whole, cut = qp1_branch, tmp_path / "cut.h5"
    attrs, points = read_points(whole)
    f_whole, rho_whole = [pt["params"]["f"] for pt in points], [pt["attrs"]["rho"] for pt in points]
    run_fila(*common, "-torus_init_file", whole, "-torus_init_point", 2, "-cont_end", 139, "-cont_max_points", 2,
             "-o", cut, check=0)
    f_cut = [pt["params"]["f"] for pt in read_points(cut)[1]]
    assert len(f_cut) == 2 and f_cut[0] == f_whole[2] and abs(f_cut[1] - f_whole[3]) < 1e-7, (f_cut, f_whole)
    run_fila(*common, "-torus_init_file", cut, "-cont_end", 139, "-cont_max_points", 2, "-o", cut, check=0)
    cut_attrs, cut_points = read_points(cut)
    assert [pt["params"]["f"] for pt in cut_points][:2] == f_cut and len(cut_points) == 3
    assert cut_points[2]["params"]["f"] > f_cut[1]
    assert json.loads(cut_attrs["summary"])["start"] == f"{whole}, its point 2"
    res = run_fila(*common[:-1], "-torus_init_file", whole, "-cont_end", 137.9, "-cont_max_points", 2,
                   "-summary", tmp_path / "back.json", check=0)
    assert "(back along the branch: -cont_end lies behind it)" in res.stdout, res.stdout
    back = json.load(open(tmp_path / "back.json"))["points"]
    assert f_whole[1] < back[1]["f"] < f_whole[3], (back, f_whole)          # on the branch, behind its end
    assert abs(back[1]["rho"] - np.interp(back[1]["f"], f_whole, rho_whole)) < 1e-5, (back, rho_whole)
    for extra, message in ((["-torus_init_point", 4], "-torus_init_point 4 is out of range: "),
                           (["-torus_nodes", 7, "-torus_steps", 50, "-o", whole],
                            "appending needs the same -torus_nodes"),
                           (["-torus_init_point", 1, "-o", whole], "appended to from its last point only"),
                           ([*COARSE, "-fil_beta", 1.1, "-o", whole], "-fil_beta: the file has 1.0, the command 1.1"),
                           ([*COARSE, "-cont_end", 137.9, "-o", whole], "would retrace its points"),
                           (["-cont_end", f_whole[3]], f"-cont_end {f_whole[3]:g} is out of range: allowed != the "
                            "start")):
        res = run_fila("torus", "-torus_init_file", whole, "-cont_end", 139, *extra)
        assert res.returncode == 2 and message in res.stderr, (extra, res.stderr)
    res = run_fila("torus", "-torus_init_file", qp1_circle[0].parent / "qp1.h5", "-o", qp1_circle[0].parent / "qp1.h5")
    assert res.returncode == 2 and "which is not a torus file: give another -o" in res.stderr, res.stderr


@pytest.mark.slow
def test_the_nodes_spread_over_two_ranks_give_the_one_rank_circle(tmp_path, qp1_circle, qp1_circle5):
    """The nodes' flows shared out over two ranks (every rank running the same solve): the circle of one
    rank and its multipliers, to round-off."""
    run_fila("torus", "-torus_init_file", qp1_circle[0], *COARSE, "-summary", tmp_path / "two.json", "-quiet", mpi=2,
             check=0)
    one, two = qp1_circle5[1], json.load(open(tmp_path / "two.json"))
    assert two["node_flows"] == one["node_flows"] > 0
    for key in ("T", "rho", "radius", "leading_normal_modulus"):
        assert abs(two["points"][0][key] - one["points"][0][key]) < 1e-12


@pytest.mark.slow
def test_a_torus_born_at_the_whirls_neimark_sacker_point(tmp_path):
    """The tilted whirl at (pi/4, 1) near its torus bifurcation, on the circles' map (100 BDF5 steps):
    its pair's |mu| at f = 126.47 and 126.472 (dense monodromy) crosses 1 at f_NS by interpolation. The
    torus started from the orbit at 126.47 along that pair (5 nodes) grows out of it there: its radius
    squared against f extrapolates to f_NS within 3e-5 (a map of another phase of the same orbit moves
    f_NS by 3.4e-4: the test tells the maps apart), rho to arg(mu) / 2 pi, and f rises with the radius
    (the torus lies where the whirl is unstable: supercritical), no normal direction unstable."""
    ivp, orbit = tmp_path / "w.h5", tmp_path / "o.h5"
    model = ["-fil_kappa0", PI4]
    run_fila("ivp", *model, "-fil_f", 126.47, "-ivp_init", "file", "-ivp_init_file", WHIRL_STATE, "-ivp_perturb", 0,
             "-ivp_t_final", 0.2, "-o", ivp, "-quiet", check=0)
    mu = {}
    for f in (126.47, 126.472):
        run_fila("orbit", *model, "-fil_f", f, "-orbit_init_file", ivp, "-orbit_T", 0.0981, "-orbit_steps", 100,
                 "-orbit_order", 5, "-floquet_method", "dense", "-eps_nev", 4, "-summary", tmp_path / "o.json",
                 *(["-o", orbit] if f == 126.47 else []), "-quiet", check=0)
        mu[f] = complex(*json.load(open(tmp_path / "o.json"))["floquet_multipliers"][1])
    f_ns = 126.47 + 0.002 * (1 - abs(mu[126.47])) / (abs(mu[126.472]) - abs(mu[126.47]))
    res = run_fila("torus", *model, "-torus_init_file", orbit, "-torus_nodes", 5)
    assert res.returncode == 2 and "a torus born at its Neimark-Sacker pair is a branch (give -cont_end)" in res.stderr
    far = tmp_path / "far.h5"                          # the whirl at 122: its pair at |mu| = 0.875
    run_fila("orbit", *model, "-fil_f", 122, "-orbit_init_file", ivp, "-orbit_T", 0.0981, "-orbit_steps", 100,
             "-orbit_order", 5, "-o", far, "-quiet", check=0)
    res = run_fila("torus", *model, "-torus_init_file", far, "-torus_nodes", 5, "-torus_steps", 50, "-cont_end", 123)
    assert res.returncode == 1 and "the orbit is not near a torus bifurcation" in res.stderr
    assert "the orbit was shot with 100 steps of order 5, the circles' map has 50 of order 5" in res.stdout
    res = run_fila("torus", *model, "-torus_init_file", orbit, "-torus_nodes", 5, "-cont_end", 127, "-cont_ds", 0.02,
                   "-cont_max_points", 3, "-summary", tmp_path / "t.json", check=0)
    points = json.load(open(tmp_path / "t.json"))["points"]
    r2, f = np.array([p["radius"] ** 2 for p in points]), np.array([p["f"] for p in points])
    assert len(points) == 3 and np.all(np.diff(r2) > 0) and np.all(np.diff(f) > 0), res.stdout
    f0 = f[0] - r2[0] * (f[1] - f[0]) / (r2[1] - r2[0])
    assert abs(f0 - f_ns) < 3e-5, (f0, f_ns, res.stdout)
    assert abs(points[0]["rho"] - abs(np.angle(mu[126.47])) / (2 * np.pi)) < 1e-4, res.stdout
    assert all(p["unstable"] == 0 for p in points), res.stdout


def test_a_failed_stability_keeps_its_point(monkeypatch):
    """A circle whose multipliers cannot be computed keeps its measures, marked with the reason."""
    import fila_petsc.drivers.torus as driver

    def fails(problem, point):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(driver, "torus_stability", fails)
    p = FilamentParams(N=20, kappa0=0.0, f=138.0)
    q = Filament(p).canonical(np.load(QP1_STATE))
    pb = TorusProblem(p, q, 5)
    theta = 2 * np.pi * np.arange(5) / 5
    c = 0.1 * np.outer(np.cos(theta), np.ones(p.ndof)) + 0.05 * np.outer(np.sin(theta), np.arange(p.ndof) / p.ndof)
    r = driver.point_record(pb, TorusPoint(q, c, 0.09, 0.36, 138.0), {"newton": 1}, True)
    assert r["stability_failed"] == "Singular matrix" and not r["stability_resolved"] and "unstable" not in r
    assert r["radius"] > 0.05 and "stability not computed (Singular matrix)" in driver.stability_text(r)


@pytest.mark.slow
def test_the_python_torus_is_the_commands(qp1_circle):
    """fila_petsc.torus from the same trajectory file, in memory, gives the circle `fila torus` wrote, bit
    for bit: its record and its nodes; fila_petsc.load reads that file back as the same."""
    import fila_petsc
    out, record, _ = qp1_circle
    branch = fila_petsc.torus({"f": 138}, out.parent / "qp1.h5", nodes=7)
    assert json.loads(json.dumps(branch.rows[0])) == record
    stored = read_points(str(out))[1][0]["data"]
    assert np.array_equal(branch.entries[0]["data"]["nodes"], stored["nodes"])
    assert np.array_equal(branch.entries[0]["data"]["circle"], stored["circle"])
    assert branch.ended == "one torus" and not branch.stopped
    loaded = fila_petsc.load(out)                   # the file read back as the call's type
    assert loaded.rows == [record] and np.array_equal(loaded.entries[0]["data"]["nodes"], stored["nodes"])


def test_a_collapsed_circle_is_named_for_what_it_collapsed_onto():
    """Nodes within 1e-6 rad of one another are no circle of a torus but one state that the map returns:
    at the upright state (N = 10, f = 30), which the flow leaves where it is, the steady state; at a
    state of the tilted whirl (pi/4, 1, 126.47), which it carries along the orbit, a periodic orbit. A
    circle of radius 1e-3 is a circle."""
    from fila_petsc.states.torus import circle_collapse
    p = FilamentParams(N=10, f=30.0)
    upright = Filament(p).upright()
    collapsed = np.zeros((5, p.ndof))
    why = circle_collapse(TorusProblem(p, upright, 5), TorusPoint(upright, collapsed, 0.5, 0.1, 30.0))
    assert why.startswith("the circle collapsed onto the steady state (radius 0.0e+00 rad"), why
    theta = 2 * np.pi * np.arange(5) / 5
    small = 1e-3 * np.outer(np.cos(theta), np.eye(p.ndof)[0]) + 1e-3 * np.outer(np.sin(theta), np.eye(p.ndof)[1])
    assert circle_collapse(TorusProblem(p, upright, 5), TorusPoint(upright, small, 0.5, 0.1, 30.0)) is None
    p = FilamentParams(kappa0=PI4, f=126.47)
    whirl = Filament(p).canonical(np.load(WHIRL_STATE))
    why = circle_collapse(TorusProblem(p, whirl, 5), TorusPoint(whirl, np.zeros((5, p.ndof)), 0.0981, 0.1, 126.47))
    assert why == "the circle collapsed onto a periodic orbit (radius 0.0e+00 rad, under 1e-06)", why


def test_a_circle_collapsed_onto_its_orbit_is_refused(tmp_path):
    """Whirling near its Hopf point (N = 10, f = 35.33), whose multipliers 0.989 +- 0.007i lie within
    0.05 of the unit circle as a torus's start asks, grown along that pair with a first step of 1e-8:
    the corrector's circle has a radius of 5e-9 rad, the orbit itself. fila torus refuses it with one
    line naming the collapse and the remedy, exit 1, no torus file; without the guard it stored three
    such circles as a torus branch and exited 0."""
    steady, whirl, orbit, out = (tmp_path / f"{name}.h5" for name in ("steady", "whirl", "orbit", "torus"))
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 40, "-o", steady, "-quiet", check=0)
    run_fila("continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
             "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-cont_max_points", 3,
             "-orbit_steps", 100, "-o", whirl, "-quiet", check=0)
    run_fila("orbit", "-fil_N", 10, "-fil_f", 35.33, "-orbit_init_file", whirl, "-orbit_steps", 100, "-orbit_order", 5,
             "-orbit_planar", "false", "-floquet_method", "dense", "-o", orbit, "-quiet", check=0)
    res = run_fila("torus", "-fil_N", 10, "-torus_init_file", orbit, "-torus_nodes", 5, "-cont_end", 36,
                   "-cont_ds", 1e-8, "-cont_ds_min", 1e-8, "-cont_max_points", 3, "-o", out, "-quiet", check=1)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("fila torus: error: the circle collapsed onto a periodic orbit (radius "), line
    assert line.endswith("at f = 35.33: no torus, not stored (an orbit nearer its torus bifurcation, or a larger "
                         "-cont_ds)"), line
    assert not out.exists()
