"""fila continue: bifurcations on steady branches (published values), resume, MPI, a periodic branch."""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc.io.branch_file import read_branch
from fila_petsc.io.hdf5 import read_attrs
from fila_petsc.problems.point import Point
from conftest import run_fila

K3 = 2.356194490192345


def specials(path):
    return read_branch(path)[3]


def steady_branch(factory, *args):
    """A steady branch file of fila continue ARGS, for the module's tests that start periodic branches at
    its Hopf points."""
    out = factory.mktemp("steady") / "steady.h5"
    run_fila("continue", *args, "-o", out, "-quiet", check=0)
    return out


@pytest.fixture(scope="module")
def steady_34(tmp_path_factory):
    """The upright filament (N = 20) from f = 34 to 36: its Hopf point at 35.3."""
    return steady_branch(tmp_path_factory, "-fil_f", 34, "-cont_end", 36)


@pytest.fixture(scope="module")
def steady_n10(tmp_path_factory):
    """The upright filament, N = 10, from f = 30 to 40: its Hopf point at 35.3."""
    return steady_branch(tmp_path_factory, "-fil_N", 10, "-fil_f", 30, "-cont_end", 40)


@pytest.fixture(scope="module")
def steady_k3(tmp_path_factory):
    """kappa0 = 3 pi/4, N = 10, from f = 30 to 45: the Hopf point of in-plane beating at 34.95."""
    return steady_branch(tmp_path_factory, "-fil_N", 10, "-fil_kappa0", K3, "-fil_f", 30, "-cont_end", 45)


@pytest.mark.slow
def test_double_hopf_of_the_upright_state_located_to_1e3(tmp_path):
    out = tmp_path / "b.h5"
    run_fila("continue", "-fil_f", 30, "-cont_end", 40, "-o", out, "-summary", tmp_path / "b.json", "-quiet", check=0)
    sp = specials(out)
    assert [s["type"] for s in sp] == ["hopf"]
    summary = json.loads((tmp_path / "b.json").read_text())            # the same, in the run's summary
    (branch,) = summary["branches"]
    assert branch["state"] == "finished" and branch["special"][0]["type"] == "hopf"
    assert branch["special"][0]["lam_bracket"] == [float(x) for x in sp[0]["lam_bracket"]]
    assert sp[0]["n_before"] == 0 and sp[0]["n_after"] == 4            # two pairs cross together
    lo, hi = sorted(sp[0]["lam_bracket"])
    assert hi - lo <= 1e-3 and lo <= 35.2753 <= hi + 1e-4              # the dense-path crossing, 35.2753
    assert sp[0]["lam"] == pytest.approx(35.3, rel=0.01)


@pytest.mark.parametrize("args, expected", [
    (["-fil_kappa0", K3, "-fil_f", 0, "-cont_end", 19], [17.8]),
    (["-fil_beta", 1.5, "-fil_f", 33, "-cont_end", 55], [35.3, 53.0]),
])
@pytest.mark.slow
def test_published_hopf_points_on_steady_branches(tmp_path, args, expected):
    out = tmp_path / "b.h5"
    run_fila("continue", *args, "-o", out, "-quiet", check=0)
    sp = specials(out)
    assert [s["type"] for s in sp] == ["hopf"] * len(expected)
    assert np.allclose([s["lam"] for s in sp], expected, rtol=0.01)


@pytest.mark.slow
def test_killed_branch_resumes_to_the_same_branch(tmp_path):
    # from f = 10: 15 points, the Hopf point at 17.8 among those computed after the resume
    args = ["-fil_kappa0", K3, "-fil_f", 10, "-cont_end", 19, "-cont_ds_max", 0.2, "-quiet"]
    full = tmp_path / "full.h5"
    run_fila("continue", *args, "-o", full, check=0)
    cut = tmp_path / "cut.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "continue", *map(str, args), "-o", str(cut)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.05)
        try:
            with h5py.File(str(cut) + ".partial", "r", locking=False) as fh:
                if len(fh["points"]) >= 4:
                    break
        except (OSError, KeyError):
            pass
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert os.path.exists(str(cut) + ".partial") and not os.path.exists(cut)
    run_fila("continue", *args, "-o", cut, check=0)
    a, b = read_branch(full), read_branch(cut)
    assert [p.lam for p in a[2]] == [p.lam for p in b[2]]                        # bit for bit
    assert [s["type"] for s in a[3]] == ["hopf"] and [s["lam"] for s in a[3]] == [s["lam"] for s in b[3]]


@pytest.mark.slow
def test_two_branches_on_two_ranks(tmp_path):
    out = tmp_path / "two.h5"
    run_fila("continue", "-fil_kappa0", f"0,{K3}", "-fil_f", 10, "-cont_end", 19, "-o", out, "-quiet",
             mpi=2, check=0)
    a, b = tmp_path / "two_k000.h5", tmp_path / "two_k001.h5"
    assert specials(a) == [] and [s["type"] for s in specials(b)] == ["hopf"]
    assert not list(tmp_path.glob("*.claim"))
    res = run_fila("plot", "bifurcation", f"{a}=steady", b, "-o", tmp_path / "bif.png", check=0)
    assert (tmp_path / "bif.png").stat().st_size > 10000, res.stderr


@pytest.mark.slow
def test_periodic_branch_from_a_hopf_point(tmp_path, steady_34):
    st = steady_34
    per = tmp_path / "per.h5"
    run_fila("continue", "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", st, "-cont_special", 0,
             "-cont_end", 40, "-cont_max_points", 3, "-orbit_steps", 100, "-o", per, "-quiet", check=0)
    meta, _, pts, _ = read_branch(per)
    assert meta["branch"] == "periodic" and len(pts) == 3
    T = [p.T for p in pts]
    assert all(0.4 < x < 0.5 for x in T)
    assert T[0] == pytest.approx(2 * np.pi / 13.3186, rel=1e-4)            # starts at the Hopf's 2 pi / omega
    E = [p.measures["mean_bending_energy"] for p in pts]
    assert E[0] < 1e-12 < E[1] < E[2]                                       # grows from the upright state
    assert all(p.spectrum_resolved for p in pts)
    # the branch file as a start: its point nearest the given f, converged again by fila orbit
    run_fila("orbit", "-fil_f", pts[2].lam + 1e-3, "-orbit_init_file", per, "-orbit_steps", 100,
             "-floquet_method", "none", "-summary", tmp_path / "o.json", check=0)
    assert json.load(open(tmp_path / "o.json"))["period"] == pytest.approx(T[2], rel=1e-4)
    lam = [p.lam for p in pts]
    assert lam[0] < lam[1] < lam[2]                                         # supercritical: beyond f*
    res = run_fila("plot", "frequency", per, "-o", tmp_path / "freq.png", check=0)
    assert (tmp_path / "freq.png").stat().st_size > 10000, res.stderr
    res = run_fila("plot", "frequency", st, "-o", tmp_path / "no.png")
    assert res.returncode == 1 and "steady branch" in res.stderr


@pytest.mark.slow
def test_located_branch_point_and_its_time_step_error(tmp_path):
    """In-plane beating at beta = 1.2 loses stability off the plane through +1 near f = 45.83 (its
    planar orbits solved in the planar model, the off-plane multipliers from the 3D block). Located on
    maps of 60 and 120 steps: the estimate of the time-step error of the located f, from the maps with
    steps/2 and /4 at the located state, against the error that the two locations show at order 2
    (4/3 of their difference). The time shift's multiplier (0.99926 at 100 steps) is told apart by its
    vector: taken as the one nearest 1 it hid the crossing until the critical multiplier passed it."""
    ivp = tmp_path / "ivp.h5"
    run_fila("ivp", "-fil_planar", "true", "-fil_beta", 1.2, "-fil_f", 45.5, "-ivp_t_final", 4, "-ivp_dt", 0.002,
             "-ivp_output_dt", 0.005, "-quiet", "-o", ivp, check=0)
    located = {}
    for steps in (60, 120):
        out = tmp_path / f"bp{steps}.h5"
        run_fila("continue", "-fil_planar", "false", "-fil_beta", 1.2, "-fil_f", 45.5, "-cont_branch", "periodic",
                 "-cont_init_file", ivp, "-cont_end", 46.2, "-orbit_steps", steps, "-o", out, "-quiet", check=0)
        (bp,) = specials(out)
        assert bp["type"] == "branch point" and 45.8 < bp["lam"] < 45.9
        assert bp["lam_error_asymptotic"]
        located[steps] = (bp["lam"], bp["lam_error_estimate"])
    (f60, e60), (f120, e120) = located[60], located[120]
    actual60 = 4 / 3 * (f60 - f120)                       # measured: 0.0117 against the estimate 0.015
    assert 0.5 < e60 / actual60 < 2
    assert 0.5 < e120 / (actual60 / 4) < 2                # order 2: a quarter at twice the steps (0.0029)


@pytest.mark.slow
def test_periodic_branch_from_a_hopf_point_in_segments(tmp_path, steady_34):
    # multiple shooting from the trivial orbit: the stations are the steady state, the first step's tangent
    # the critical mode at each station's phase; the branch is the single-shooting one up to the O(dt^2)
    # of the stations' restarted steps
    st = steady_34
    per = tmp_path / "per4.h5"
    args = ["-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", st, "-cont_special", 0,
            "-cont_hopf_mode", "rotating", "-cont_end", 40, "-cont_max_points", 3, "-orbit_steps", 100,
            "-orbit_segments", 4, "-o", per]
    run_fila("continue", *args, "-quiet", check=0)
    meta, _, pts, _ = read_branch(per)
    assert meta["orbit_segments"] == 4 and len(pts) == 3 and all(p.stations.shape == (4, 20, 4) for p in pts)
    T = [p.T for p in pts]
    assert T[0] == pytest.approx(2 * np.pi / 13.3186, rel=1e-4)
    E = [p.measures["mean_bending_energy"] for p in pts]
    assert E[0] < 1e-12 < E[1] < E[2] and all(p.spectrum_resolved for p in pts)
    # the branch's orbit restarts from its file in the branch's own map (4 segments): the same orbit, not
    # the steady state beside it (single shooting walks onto that one this near the Hopf point)
    run_fila("orbit", "-fil_f", pts[2].lam, "-orbit_init_file", per, "-orbit_steps", 100, "-orbit_segments", 4,
             "-floquet_method", "none", "-summary", tmp_path / "o.json", check=0)
    orbit = json.load(open(tmp_path / "o.json"))
    assert orbit["period"] == pytest.approx(T[2], rel=2e-3)
    assert orbit["mean_bending_energy"] == pytest.approx(E[2], rel=1e-3)
    # the same branch on two ranks that share it (their segments' integrations split between them, rank
    # 0 writing): the same points bit for bit, the multipliers to the BLAS round-off of the eigensolver
    two = tmp_path / "per4_two_ranks.h5"
    res = run_fila("continue", *args[:-2], "-o", two, "-cont_ranks_per_branch", 2)          # on one rank
    assert res.returncode == 2 and "-cont_ranks_per_branch 2 must divide the number of ranks (1)" in res.stderr
    res = run_fila("continue", *args[:-2], "-o", two, "-cont_ranks_per_branch", 2, mpi=2, check=0)
    assert "[rank 1" not in res.stdout and "point 2:" in res.stdout
    _, _, pts2, _ = read_branch(two)
    assert len(pts2) == 3 and not list(tmp_path.glob("*.partial"))
    for a, b in zip(pts, pts2):
        assert a.lam == b.lam and a.T == b.T and np.array_equal(a.stations, b.stations)
        assert np.max(np.abs(a.eigenvalues - b.eigenvalues)) < 1e-12


@pytest.mark.slow
def test_bifurcations_are_not_located_among_unresolved_multipliers(tmp_path):
    # asymmetric in-plane beating at (3 pi/4, 1, 40) is an orbit of the 3D model whose off-plane multiplier
    # (~1e10) swamps, in single shooting, the multipliers near the unit circle (and perturbations of a
    # difference step grow out of the linear range in one period): changes of their count must not become
    # special points
    ivp = tmp_path / "planar.h5"
    run_fila("ivp", "-fil_planar", "-fil_kappa0", K3, "-fil_f", 40, "-ivp_t_final", 10, "-o", ivp, "-quiet",
             check=0)
    out = tmp_path / "b.h5"
    args = ["-fil_kappa0", K3, "-fil_planar", "false", "-fil_f", 40, "-cont_branch", "periodic", "-cont_init_file", ivp,
            "-cont_end", 42, "-cont_max_points", 2, "-orbit_steps", 100, "-orbit_segments", 1]
    res = run_fila("continue", *args, "-o", out, check=0)
    assert "solved in the planar model" in res.stdout              # the start lies in the (x, z) plane
    _, params, pts, sp = read_branch(out)
    assert sp == [] and not any(p.spectrum_resolved for p in pts)
    assert all(p.n_unstable > 0 for p in pts)
    assert np.abs(pts[0].eigenvalues).max() > 1e9          # tangent products: above what resolves 1
    # the same branch in 3D throughout: the same points, and the same largest (off-plane) multiplier
    run_fila("continue", *args, "-orbit_planar", "false", "-o", tmp_path / "b3d.h5", "-quiet", check=0)
    _, _, pts3, sp3 = read_branch(tmp_path / "b3d.h5")
    assert sp3 == [] and len(pts3) == len(pts)
    for a, b in zip(pts, pts3):
        assert abs(a.lam - b.lam) < 1e-9 and abs(a.T - b.T) < 1e-9 * a.T
        big_a, big_b = np.abs(a.eigenvalues).max(), np.abs(b.eigenvalues).max()
        assert abs(big_a - big_b) < 1e-6 * big_b
    # independent of the guard: differences of the map are not linear there, a 100 times smaller step
    # gives far larger multipliers (not converged in it)
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.periodic import PeriodicProblem
    from fila_petsc.spectra.floquet import multipliers
    prm = FilamentParams(kappa0=K3, f=float(pts[0].lam))
    point = Point(pts[0].q, float(pts[0].T), prm.f)
    problem = PeriodicProblem(prm, steps=100, derivatives="differences")
    big = [np.abs(multipliers(problem, point, h=h, nev=4)[0]).max() for h in (1e-4, 1e-6)]
    assert big[1] > 10 * big[0]


@pytest.mark.slow
def test_bad_continuation_input():
    res = run_fila("continue", "-fil_f", 30, "-o", "x.h5")
    assert res.returncode == 2 and "-cont_end is required" in res.stderr
    res = run_fila("continue", "-fil_f", 30, "-cont_end", 40, "-cont_branch", "periodic", "-o", "x.h5")
    assert res.returncode == 2 and "needs -cont_init_file" in res.stderr
    res = run_fila("continue", "-fil_f", 30, "-cont_end", 40, "-o", "x.h5", "-cont_ranks_per_branch", 2, mpi=2)
    assert res.returncode == 2 and "-cont_ranks_per_branch 2 needs -cont_branch periodic" in res.stderr


class FakeOrbitBranch:
    """An orbit 'branch' whose spectrum is given: to test the choice of the critical Floquet vector."""

    def __init__(self, problem, mu, V):
        self.problem, self.mu, self.V, self.nev = problem, np.asarray(mu), np.asarray(V), 6

    def spectrum(self, point, nev=None):
        return self.mu, self.V


def test_branch_switch_direction_avoids_the_symmetries():
    from fila_petsc.continuation.switching import BranchSwitchError, null_direction
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.periodic import PeriodicProblem
    problem = PeriodicProblem(FilamentParams(f=40.0))
    fil = problem.filament()
    rng = np.random.default_rng(3)
    q = fil.perturb(fil.upright(), 0.1 * rng.standard_normal(fil.ndof))
    flow, rotation = problem.symmetry_directions(fil, q)          # isotropic 3D: time shift and rotation
    critical = rng.standard_normal(fil.ndof)
    critical -= (critical @ flow) * flow + (critical @ rotation) * rotation
    V = np.column_stack([flow, rotation, critical, rng.standard_normal(fil.ndof)])
    point = Point(q, 0.4, 40.0)
    x = null_direction(FakeOrbitBranch(problem, [1.0005, 1.0, 1.003, 0.5], V), point)
    assert abs(abs(x @ critical) / np.linalg.norm(critical) - 1) < 1e-12
    with pytest.raises(BranchSwitchError, match="drift along the symmetry"):
        null_direction(FakeOrbitBranch(problem, [1.0005, 1.0, 0.5, 0.4], V), point)


@pytest.mark.parametrize("mu, turned_back, change, expected", [
    ([1.0, 1.0084 - 0.0077j, 1.0084 + 0.0077j, 0.3], True, 1, "fold"),  # noise splits the Jordan block at 1
    ([1.0, 1.00003 - 0.0058j, 1.00003 + 0.0058j, 2.1], False, 1, "branch point"),
    ([1.0, 0.95 - 0.35j, 0.95 + 0.35j, 0.3], False, 2, "torus"),
    ([1.0, 0.95 - 0.35j, 0.95 + 0.35j, 0.3], True, -2, "torus"),          # a genuine pair, far from 1
    ([1.0, 1.003, 0.3], False, 1, "branch point"),
    ([1.0, 1.003, 0.3], True, -1, "fold"),
    ([1.0, 0.97 - 0.2j, 0.97 + 0.2j, -0.998, 0.3], False, 1, "period doubling"),
    ([1.0007, 1.0135, -1.0126, -0.41], True, 1, "fold"),                   # a turn: +1 crossed, not -1
])
def test_classification_of_periodic_bifurcations(mu, turned_back, change, expected):
    from fila_petsc.continuation.branches import periodic_bifurcation
    values = np.asarray(mu)
    nontrivial = np.delete(values, np.argmin(np.abs(values - 1)))        # one trivial multiplier
    kind, k = periodic_bifurcation(values, nontrivial, turned_back, change)
    assert kind == expected and abs(abs(mu[k]) - 1) < 0.4


def test_a_corrector_trial_beyond_the_parameter_range_is_a_failed_step():
    # Newton trials can wander far (kappa0 = -16 was seen): a step to halve, not a bad option ending the run
    from fila_petsc.continuation.arclength import CorrectorFailure, correct
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.steady import SteadyProblem
    prm = FilamentParams(kappa0=1.0, f=10.0)
    problem = SteadyProblem(prm, "kappa0")
    base = Point(Filament(prm).upright(), None, 1.0)
    X_pred = np.append(np.zeros(problem.nu), 100.0)                   # kappa0 = 100 rad
    tangent = np.append(np.zeros(problem.nu), 1.0)
    with pytest.raises(CorrectorFailure, match="left the parameter's range"):
        correct(problem, base, X_pred, tangent, 1.0)


def test_a_fold_inside_one_step_is_seen_from_its_bracket():
    # the elliptical whirl at beta = 1.3: points at f = 110.802 and 110.817 on either side of a fold at
    # 110.829 (the parameter rises past it and falls back within the step); a branch point sits inside
    from fila_petsc.continuation.branch import beyond_step
    assert beyond_step(110.802, 110.817, (110.8289, 110.8281))
    assert not beyond_step(54.0, 54.2, (54.1034, 54.1040))
    assert not beyond_step(54.2, 54.0, (54.2, 54.0))


def test_a_branch_point_retyped_as_a_fold_is_stored_so(tmp_path):
    # a fold's crossing can fall just before the turn in the discretisation: run_branch retypes it when
    # the next step turns the parameter back (the turn as seen at kappa0 = 2.2741 on the tilted whirl at
    # f = 50, and no turn on a monotone stretch), and the finished file must say fold
    from fila_petsc.continuation.branch import reverses
    assert reverses(2.27198, 2.2741, 2.26845) and not reverses(2.24797, 2.26393, 2.27198)
    from fila_petsc.io.branch_file import BranchWriter
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    prm = FilamentParams(f=10.0)
    q = Filament(prm).upright()
    path = str(tmp_path / "b.h5")
    w = BranchWriter(path, {"branch": "steady", "param": "f"}, prm, "", 1.0, {})
    point = Point(q, None, 10.0, n_unstable=0, eigenvalues=np.array([-1.0 + 0j]))
    w.add_point(point)
    w.add_special("branch point", point, point.lam, [1e-4 + 0j], np.zeros(prm.ndof), 0, 1, [9.9, 10.0])
    w.retype_special(w.special_count - 1, "fold")
    w.finish("test")
    assert [s["type"] for s in specials(path)] == ["fold"]
    # a file from before the retype rule: reclassify applies it from the stored points (10 -> 10.2 -> 10.1)
    from fila_petsc.continuation.branch import reclassify
    old = str(tmp_path / "old.h5")
    w = BranchWriter(old, {"branch": "steady", "param": "f"}, prm, "", 1.0, {})
    for lam in (10.0, 10.2):
        w.add_point(dataclasses.replace(point, lam=lam))
    w.add_special("branch point", dataclasses.replace(point, lam=10.1), 10.1, [1e-4 + 0j], np.zeros(prm.ndof), 0, 1,
                  [10.0, 10.2])
    w.add_point(dataclasses.replace(point, lam=10.1, eigenvalues=np.array([1e-3 + 0j])))
    w.finish("test")
    meta, _, pts, sp = read_branch(old)
    assert sp[0]["type"] == "branch point" and reclassify(meta, pts, sp[0]) == "fold"


def test_segments_chosen_at_a_hopf_point_from_the_steady_eigenvalues(tmp_path):
    # the trivial orbit at a Hopf point is the steady state, so its multipliers are exactly exp(lambda T):
    # an unstable eigenvalue of 250 /tau beside the critical pair 13i grows exp(250 2pi/13) ~ 1e52 over a
    # period, 27 segments at 100 per segment: 40 of 1000 steps (the next divisor), or with 100 steps the
    # most that keep 5 steps each, 20; none unstable: one (two for two ranks sharing the branch)
    from fila_petsc.cli.continue_ import chosen_segments
    from fila_petsc.io.branch_file import BranchWriter
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    prm = FilamentParams(f=160.0)
    point = Point(Filament(prm).upright(), None, 160.0, n_unstable=2, eigenvalues=np.array([1.0 + 0j]))
    path = str(tmp_path / "steady.h5")
    w = BranchWriter(path, {"branch": "steady", "param": "f"}, prm, "", 1.0, {})
    w.add_point(point)
    w.add_special("hopf", point, point.lam, [250 + 0j, 1e-6 + 13j, 1e-6 - 13j, -5 + 0j], np.zeros(prm.ndof), 2, 4,
                  [159.9, 160])
    w.add_special("hopf", point, point.lam, [1e-6 + 13j, 1e-6 - 13j, -5 + 0j], np.zeros(prm.ndof), 0, 2, [159.9, 160])
    w.finish("test")
    v = {"orbit_steps": 1000, "cont_ranks_per_branch": 1, "cont_init_file": path, "cont_special": 0,
         "orbit_symmetry": "none"}
    assert chosen_segments(prm, v) == 40 and chosen_segments(prm, dict(v, orbit_steps=100)) == 20
    assert chosen_segments(prm, dict(v, cont_special=1)) == 1
    assert chosen_segments(prm, dict(v, cont_special=1, cont_ranks_per_branch=2)) == 2


def test_a_secant_across_the_branch_is_corrected_not_refined_to_ds_min(monkeypatch):
    """A secant that runs nearly across the branch (its last point off it by 0.3 rad, as the first secant
    off a Hopf point whose fixed-step map moved the branch: (3pi/4, 1, 140.2)) lands the corrector about
    ds from its predictor at every ds, so halving the step cannot meet the ds/2 rule. The step takes the
    correction once a halving leaves error/ds within DIRECTION_ERROR of the rejected one: the point is on
    the steady branch (the steady state solved at its f to 1e-9 rad). Without that rule the step is
    halved down to ds_min and fails. A corrector landing a fixed distance away (another branch), whose
    error/ds doubles with each halving, is still refused."""
    from fila_petsc.continuation import arclength
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.steady import SteadyProblem
    from fila_petsc.states.steady import solve_steady
    prm = FilamentParams(kappa0=1.0, f=10.0)
    problem = SteadyProblem(prm, "f")
    q10, _ = solve_steady(problem, problem.filament().upright(), 10.0)
    off = np.zeros(problem.nu)
    off[::7] = 0.3 / np.sqrt(len(off[::7]))
    before = Point(problem.filament(9.99).perturb(q10, off), None, 9.99)

    def stepped():
        cont = arclength.Continuation(problem, arclength.Start(point=before), 1.0, 0.05, 1e-4, 0.5, lam_scale=10.0)
        cont.points.append(Point(q10, None, 10.0))
        return cont.step()
    point = stepped()
    q, _ = solve_steady(problem, point.q, point.lam)
    assert np.abs(problem.filament(point.lam).difference(point.q, q)).max() < 1e-9
    assert point.ds == 0.025                      # the first halving's correction
    monkeypatch.setattr(arclength, "DIRECTION_ERROR", (np.inf, np.inf))
    with pytest.raises(arclength.CorrectorFailure, match="step size below ds_min"):
        stepped()
    monkeypatch.setattr(arclength, "DIRECTION_ERROR", (0.8, 1.25))
    elsewhere = np.zeros(problem.nu + 1)
    elsewhere[1] = 0.05                                   # every correction 0.05 off its predictor
    monkeypatch.setattr(arclength, "correct",
                        lambda pb, cur, X_pred, *a, **k: (X_pred + elsewhere, 2))
    with pytest.raises(arclength.CorrectorFailure, match="step size below ds_min"):
        stepped()


def test_a_branch_that_ends_after_its_first_point_is_a_failure(tmp_path, steady_n10):
    """A corrector that fails on the first step leaves a branch of one point: the numerics ended it, not
    the branch, so the run fails (exit 1), names a remedy, and leaves no file (a rerun with the remedy
    starts afresh)."""
    steady, out = steady_n10, tmp_path / "one.h5"
    res = run_fila("continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
                   "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-orbit_steps", 100,
                   "-cont_ds_min", 0.05, "-cont_snes_max_it", 1, "-o", out, "-quiet", check=1)
    assert "the branch ended after its first point (corrector failed" in res.stderr
    assert "shoot over more segments than its 1 (-orbit_segments M)" in res.stderr
    assert not out.exists() and not os.path.exists(str(out) + ".partial")


def test_a_first_corrector_point_on_the_steady_state_is_a_failed_branch(tmp_path, steady_n10):
    """Whirling from its Hopf point (N = 10) with a first step of 1e-11 (-cont_ds): the corrector's point
    is the upright state with 1e-11 of the critical mode, whose states move under 10 Newton targets over
    the period: the steady state, which any period closes, not an orbit. The run refuses it (exit 1, one
    line naming it and the remedy, no file), where without the guard it was the branch's second point
    and the run ended normally at -cont_max_points. With a first step of 1e-8 (an orbit moving 9e-9 rad,
    over the 1e-9 the guard asks) the same start is a branch."""
    steady, out = steady_n10, tmp_path / "w.h5"
    args = ["-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady, "-cont_special", 0,
            "-cont_hopf_mode", "rotating", "-cont_end", 40, "-cont_max_points", 3, "-orbit_steps", 100, "-quiet"]
    res = run_fila("continue", *args, "-cont_ds", 1e-11, "-cont_ds_min", 1e-11, "-o", out, check=1)
    (line,) = res.stderr.strip().splitlines()
    assert "the branch ended after its first point (corrector failed: Newton converged onto a steady state" in line
    assert line.endswith("start farther from the steady state (a larger -cont_ds, or a guess of larger amplitude)")
    assert not out.exists() and not os.path.exists(str(out) + ".partial")
    run_fila("continue", *args, "-cont_ds", 1e-8, "-cont_ds_min", 1e-8, "-o", out, check=0)
    pts = read_branch(out)[2]
    assert len(pts) == 3 and all(p.measures["excursion"] > 1e-9 for p in pts[1:])


def test_a_corrector_point_on_the_steady_state_ends_the_branch_before_it():
    """Whirling grown out of its Hopf point in steps of 1e-8 (N = 10), then followed back in the same
    steps from its third point (the stopped run's points, reversed): the step lands on the upright
    state. The branch ends there as a failed corrector naming the steady state; its points are the two
    it went on from, the steady state not among them (without the guard it was the branch's next point,
    and the branch went on to max_points)."""
    import fila_petsc
    from fila_petsc.continuation.arclength import Start
    from fila_petsc.drivers import continuation as following
    upright = fila_petsc.continue_branch({"N": 10, "f": 30}, end=40)
    f_hopf = upright.special[0]["lam"]
    steps = dict(ds=1e-8, ds_min=1e-8, ds_max=1e-8)
    grown = fila_petsc.continue_branch({"N": 10, "f": f_hopf}, end=40, start=upright, special=0, kind="periodic",
                                       rotating=True, max_points=3, orbit_steps=100, **steps)
    _, second, third = grown.points
    branch = following.make_branch(grown.params, following.BranchSpec("periodic", orbit_steps=100, segments=1))
    back = following.continue_branch(branch, Start(third), following.stepper_settings("f", f_hopf, 40, max_points=5,
                                                                                        **steps),
                                     resumed=[third, second])
    assert back.end_reason.startswith("corrector failed: Newton converged onto a steady state, not an orbit")
    assert [p.lam for p in back.points] == [third.lam, second.lam]
    assert [p.measures["excursion"] for p in back.points] == [third.measures["excursion"], second.measures["excursion"]]


@pytest.mark.slow
def test_a_branch_from_a_very_unstable_hopf_point_runs_with_the_defaults(tmp_path):
    """The second Hopf point of the upright filament (N = 10, f = 148.8: the trivial orbit grows
    perturbations by e^(Re lambda T) ~ 1e4 a period) starts its branch with the default segments, chosen
    from that growth (4), where single shooting's first corrector fails (exit 1)."""
    steady, out = tmp_path / "steady.h5", tmp_path / "second.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 250, "-cont_nev", 8, "-o", steady, "-quiet", check=0)
    args = ["-fil_N", 10, "-fil_f", 148.8, "-cont_branch", "periodic", "-cont_init_file", steady, "-cont_special", 1,
            "-cont_end", 160, "-cont_max_points", 3, "-orbit_steps", 160]
    res = run_fila("continue", *args, "-o", out, check=0)
    assert "4 shooting segment(s), from the start's estimated growth" in res.stdout
    meta, _, pts, _ = read_branch(out)
    assert meta["orbit_segments"] == 4 and len(pts) == 3 and pts[-1].lam > pts[0].lam
    res = run_fila("continue", *args, "-orbit_segments", 1, "-o", tmp_path / "single.h5", check=1)
    assert "the branch ended after its first point" in res.stderr


@pytest.mark.slow
def test_the_segments_are_chosen_again_as_the_growth_rises(tmp_path, steady_k3):
    """In-plane beating at kappa0 = 3 pi/4 (N = 10) from its Hopf point: 2 segments for the trivial
    orbit's growth (~800 a period), which rises along the branch; past 1e4 a period (100 per segment)
    the branch shoots over 4 segments from there on, and says so. The points beyond are orbits of that
    map: fila orbit on 4 segments from one of them returns its period."""
    steady, out = steady_k3, tmp_path / "p.h5"
    res = run_fila("continue", "-fil_N", 10, "-fil_kappa0", K3, "-fil_f", 34.95, "-cont_branch", "periodic",
                   "-cont_init_file", steady, "-cont_special", 0, "-cont_end", 45, "-cont_max_points", 14,
                   "-cont_ds", 0.1, "-cont_ds_max", 1, "-orbit_steps", 200, "-o", out, check=0)
    assert "2 shooting segment(s), from the start's estimated growth" in res.stdout
    assert "per period: 4 shooting segment(s) from here (were 2)" in res.stdout, res.stdout
    _, _, pts, _ = read_branch(out)
    counts = [len(p.stations) for p in pts]
    k = counts.index(4)
    assert set(counts[:k]) == {2} and set(counts[k:]) == {4} and pts[-1].lam > pts[k].lam
    assert np.max(np.abs(pts[k - 1].eigenvalues)) > 1e4 and np.max(np.abs(pts[-1].eigenvalues)) < 1e8
    run_fila("orbit", "-fil_N", 10, "-fil_kappa0", K3, "-fil_f", pts[-1].lam, "-orbit_init_file", out,
             "-orbit_steps", 200, "-orbit_segments", 4, "-accuracy", 1e-9, "-floquet_method", "none",
             "-summary", tmp_path / "o.json", "-quiet", check=0)
    assert json.loads((tmp_path / "o.json").read_text())["period"] == pytest.approx(pts[-1].T, rel=1e-7)


def same_branch(a, b):
    """Whether two branch files hold the same branch: its end reason and special points, and its points to
    the bit (state, stations, period, parameter, multipliers, step and Newton steps)."""
    (_, _, pa, sa), (_, _, pb, sb) = read_branch(a), read_branch(b)
    return read_attrs(a)["end_reason"] == read_attrs(b)["end_reason"] and len(pa) == len(pb) and all(
        x.lam == y.lam and x.T == y.T and x.ds == y.ds and x.newton == y.newton and np.array_equal(x.q, y.q)
        and np.array_equal(x.stations, y.stations) and np.array_equal(x.eigenvalues, y.eigenvalues)
        for x, y in zip(pa, pb)) and [(s["type"], s["lam"]) for s in sa] == [(s["type"], s["lam"]) for s in sb]


def stopped_after_line(args, line):
    """Run fila continue ARGS, SIGTERM it once its progress prints `line`; returns the exit code."""
    proc = subprocess.Popen([sys.executable, "-m", "fila_petsc", "continue", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    for text in proc.stdout:
        if line in text:
            proc.send_signal(signal.SIGTERM)
            break
    proc.communicate(timeout=120)
    return proc.returncode


@pytest.mark.slow
def test_a_branch_stopped_after_its_segments_changed_resumes_to_the_same_file(tmp_path, steady_k3):
    """In-plane beating at kappa0 = 3 pi/4 (N = 10) from its Hopf point in steps of 0.5: 2 segments, 4
    from the step after point 4 (its growth past 1e4 a period). A run stopped by SIGTERM as it prints
    point 4 (its last point then the one after which it chose 4 segments, stored on 2), or point 5 (its
    last point then on 4), resumes to the unstopped run's file, bit for bit. A resume that kept the last
    point's 2 segments, or gave the points stations again from their states in place of the corrector's
    (which differ by its residual), would not."""
    steady = steady_k3
    args = ["-fil_N", 10, "-fil_kappa0", K3, "-fil_f", 34.95, "-cont_branch", "periodic", "-cont_init_file", steady,
            "-cont_special", 0, "-cont_end", 45, "-cont_max_points", 8, "-cont_ds", 0.5, "-cont_ds_max", 2,
            "-orbit_steps", 100]
    full = tmp_path / "full.h5"
    run_fila("continue", *args, "-quiet", "-o", full, check=0)
    assert [len(p.stations) for p in read_branch(full)[2]] == [2] * 5 + [4] * 3
    for name, line in (("at_the_change", "point 4:"), ("past_it", "point 5:")):
        cut = tmp_path / f"{name}.h5"
        assert stopped_after_line([*args, "-o", cut], line) == 143
        kept = read_branch(str(cut) + ".partial")[2]
        assert 5 <= len(kept) < 8, (name, len(kept))          # stopped past the change, before the end
        res = run_fila("continue", *args, "-o", cut, check=0)
        assert f"resuming at point {len(kept)}" in res.stdout, res.stdout
        assert same_branch(cut, full), name
