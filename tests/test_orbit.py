"""Periodic orbits at (0, 1, 40) from an IVP file in one command, and their Floquet multipliers."""
import dataclasses
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from conftest import run_fila

IVP = ["-fil_f", 40, "-ivp_t_final", 6, "-ivp_dt", 0.002, "-ivp_output_dt", 0.005, "-quiet"]


def multipliers(summary, key="floquet_multipliers"):
    return np.array([complex(*z) for z in summary[key]])


@pytest.fixture(scope="module")
def whirling(tmp_path_factory):
    d = tmp_path_factory.mktemp("whirl")
    run_fila("ivp", *IVP, "-o", d / "ivp.h5", check=0)
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_steps", 100, "-accuracy", 1e-9,
             "-floquet_method", "both", "-summary", d / "orbit.json", "-o", d / "orbit.h5", "-quiet", check=0)
    return json.loads((d / "orbit.json").read_text()), d


@pytest.mark.slow
def test_whirling_is_a_stable_rotating_wave(whirling):
    s, _ = whirling
    assert s["converged"] and s["relative_residual"] < 1e-10
    mu = multipliers(s)
    assert np.sum(np.abs(mu - 1) < 1e-7) == 1                 # one unit multiplier: a rotating wave
    assert s["trivial_multiplier_error"] < 1e-7
    assert s["unit_multipliers"] == 1 and s["unit_multiplier_errors"][0] < 1e-7
    assert s["stable"] and np.all(np.abs(mu[np.abs(mu - 1) > 1e-7]) < 1)
    assert 0.3 < s["period"] < 0.5 and s["period_divided_by"] == 1


def test_floquet_slepc_matches_dense(whirling):
    s, _ = whirling
    mu, md = multipliers(s), multipliers(s, "dense_floquet_multipliers")
    big = np.abs(md) > 1e-3
    assert np.max(np.abs(mu[big] - md[big])) < 1e-7


def test_orbit_file_restarts_the_orbit(whirling):
    s, d = whirling
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "orbit.h5", "-orbit_steps", 100,
                   "-floquet_method", "none", "-summary", d / "again.json", check=0)
    again = json.loads((d / "again.json").read_text())
    assert again["newton_iterations"] == 0, res.stdout
    assert again["period"] == s["period"]


def test_the_period_check_costs_its_share_of_the_steps_and_is_skipped_on_an_orbit(whirling):
    # re-solving a converged orbit: one residual map, plus the check's returns after T/m (m = 1..8) each
    # with 1/m of the steps (H_8 = 2.72 periods) when the guess is not known to be an orbit
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.periodic import PeriodicProblem
    from fila_petsc.states.guess import initial_guess
    from fila_petsc.states.orbit import solve_orbit
    s, d = whirling
    q, T = initial_guess(str(d / "orbit.h5"), 20, 0.0)
    checked, info_checked = solve_orbit(PeriodicProblem(FilamentParams(f=40.0), steps=100), q, T)
    known, info_known = solve_orbit(PeriodicProblem(FilamentParams(f=40.0), steps=100), q, T, guess_is_orbit=True)
    assert info_known["time_maps"] == 1 and info_known["iterations"] == 0
    # the guess's check (each T/m with its share of the steps) and the converged orbit's (one period)
    assert abs(info_checked["time_maps"] - 2 - sum(-(-100 // m) for m in range(1, 9)) / 100) < 1e-12
    assert checked.T == known.T == s["period"]


def test_a_converged_orbit_traversed_three_times_is_told(whirling):
    # the whirling orbit with its period tripled is a converged orbit too (of the 3T map): repeats finds
    # it back at its start after T, and solve_orbit then returns the orbit of period T
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.periodic import PeriodicProblem
    from fila_petsc.problems.point import Point
    from fila_petsc.states.guess import initial_guess
    from fila_petsc.states.orbit import repeats
    s, d = whirling
    q, T = initial_guess(str(d / "orbit.h5"), 20, 0.0)
    once = PeriodicProblem(FilamentParams(f=40.0), steps=100)
    thrice = PeriodicProblem(FilamentParams(f=40.0), steps=300)
    fil = once.filament()
    assert repeats(once, fil, Point(q, T, 40.0)) == 1
    assert repeats(thrice, fil, Point(q, 3 * T, 40.0)) == 3
    assert thrice.maps == 1
    eleven = PeriodicProblem(FilamentParams(f=40.0), steps=1100)       # as the whirl at (pi/4, 1, 125.4) was
    assert repeats(eleven, fil, Point(q, 11 * T, 40.0)) == 11
    # T need not fall on a step (the levels 50, 100, 200 ... that -accuracy chooses never divide by 3; the
    # tilted whirl at (pi/4, 1, 126.3) was returned traversed three times): the orbit of the BDF5 map
    # (100 steps), then 200 steps of it over 3 T
    from fila_petsc.states.orbit import solve_orbit
    fifth = PeriodicProblem(FilamentParams(f=40.0), steps=100, order=5)
    orbit5, _ = solve_orbit(fifth, q, T, guess_is_orbit=True)
    thrice5 = PeriodicProblem(FilamentParams(f=40.0), steps=200, order=5)
    assert repeats(thrice5, fil, dataclasses.replace(orbit5, T=3 * orbit5.T)) == 3
    assert repeats(thrice5, fil, dataclasses.replace(orbit5, T=3.1 * orbit5.T)) == 1


@pytest.mark.slow
def test_planar_beating_is_unstable_with_two_unit_multipliers(tmp_path):
    run_fila("ivp", *IVP, "-fil_planar", "-o", tmp_path / "ivp.h5", check=0)
    # the 3D orbit from the planar model's trajectory (-fil_planar false, or the file's true is taken): a
    # guess in the (x, z) plane is solved in the planar model, and the off-plane multipliers come from the
    # off-plane block of the 3D linearisation (-orbit_planar auto, the default)
    common = ["-fil_f", 40, "-fil_planar", "false", "-orbit_init_file", tmp_path / "ivp.h5", "-orbit_steps", 200,
              "-accuracy", 1e-9]
    run_fila("orbit", *common, "-summary", tmp_path / "o.json", "-quiet", check=0)
    s = json.loads((tmp_path / "o.json").read_text())
    assert s["converged"] and s["relative_residual"] < 1e-10 and s["solved_in"].startswith("planar model")
    mu = multipliers(s)
    # rotation about z: exact in the discrete map; the time shift: 1 + O(dt^2) (1.2e-4 at 200 steps)
    assert np.sum(np.abs(mu - 1) < 1e-7) == 1
    assert np.sum(np.abs(mu - 1) < 2e-3) == 2
    assert not s["stable"] and np.abs(mu[0]) > 2
    assert s["unit_multipliers"] == 2 and max(s["unit_multiplier_errors"]) < 2e-3    # by symmetry
    assert 0.35 < s["period"] < 0.5
    # the reflection y -> -y decouples the blocks: the unstable multiplier and the rotation's are off-plane
    off, inside = multipliers(s, "off_plane_multipliers"), multipliers(s, "in_plane_multipliers")
    assert abs(off[0] - mu[0]) < 1e-12 and np.min(np.abs(off - 1)) < 1e-7 and np.all(np.abs(inside) < 1)
    # the same orbit solved in 3D throughout: the same period and multipliers, to round-off and the
    # eigensolver's tolerance
    run_fila("orbit", *common, "-orbit_planar", "false", "-summary", tmp_path / "3d.json", "-quiet", check=0)
    full = json.loads((tmp_path / "3d.json").read_text())
    assert full["solved_in"] == "3D model" and abs(full["period"] - s["period"]) < 1e-12 * s["period"]
    assert np.max(np.abs(multipliers(full) - mu)) < 1e-8


@pytest.mark.slow
def test_period_guess_from_coarse_samples_is_not_a_multiple(tmp_path):
    # asymmetric beating of the planar model, stored every 0.05 tau (about 9 frames per period): the
    # sampled signal recurs after 3 T; the orbit must still be the one of period T, not its triple
    ivp = tmp_path / "planar.h5"
    run_fila("ivp", "-fil_planar", "-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-ivp_t_final", 20,
             "-o", ivp, "-quiet", check=0)
    run_fila("orbit", "-fil_planar", "-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-orbit_init_file", ivp,
             "-orbit_steps", 200, "-floquet_method", "none", "-summary", tmp_path / "o.json", check=0)
    T = json.load(open(tmp_path / "o.json"))["period"]
    assert T == pytest.approx(0.4675, rel=1e-3)


@pytest.mark.slow
def test_multiple_shooting_finds_the_orbit_of_single_shooting(whirling):
    # the same whirling orbit in 4 segments: its stations restart the BDF2 steps, so the discrete orbit
    # differs by O(dt^2) (single shooting's own error at 100 steps is ~1e-3 in the period); the rotating
    # wave stays exact (one unit multiplier), and the cyclic SLEPc path equals the dense one
    s, d = whirling
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_steps", 100, "-orbit_segments", 4,
             "-accuracy", 1e-9, "-floquet_method", "both", "-summary", d / "ms.json", "-o", d / "ms.h5", "-quiet", check=0)
    m = json.loads((d / "ms.json").read_text())
    assert m["converged"] and m["relative_residual"] < 1e-10
    assert abs(m["period"] - s["period"]) < 1e-3 * s["period"]
    mu, md = multipliers(m), multipliers(m, "dense_floquet_multipliers")
    assert np.sum(np.abs(mu - 1) < 1e-7) == 1 and m["stable"]
    big = np.abs(md) > 1e-3
    assert np.max(np.abs(mu[big] - md[big])) < 1e-6
    assert np.max(np.abs(mu[big] - multipliers(s)[big])) < 5e-3             # the same orbit's multipliers
    with h5py.File(d / "ms.h5") as fh:
        assert fh["points/000000/stations"].shape == (4, 20, 4)
    # the segments spread over 2 ranks that all run the same solve: the same orbit, bit for bit (the
    # eigensolver's dense kernels may use another BLAS thread count under mpiexec: round-off there)
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_steps", 100, "-orbit_segments", 4,
             "-accuracy", 1e-9, "-floquet_method", "slepc", "-summary", d / "ms2.json", "-quiet", mpi=2, check=0)
    m2 = json.loads((d / "ms2.json").read_text())
    assert m2["period"] == m["period"] and m2["residual"] == m["residual"]
    assert np.max(np.abs(multipliers(m2) - mu)) < 1e-12
    assert m2["time_maps"] == m["time_maps"]                # every rank's integrations counted


@pytest.mark.slow
def test_accuracy_chooses_the_steps_and_its_estimates_predict_the_errors(tmp_path):
    # -orbit_steps 0 (the default) with -accuracy 1e-6: BDF5, steps doubled from 50 until the estimated
    # errors of the period, the mean bending energy and every multiplier are within 1e-6. Each estimate
    # must predict the error of what is reported: the period's and energy's against a finer orbit
    # (400 steps, computed apart), the time shift's multiplier against its exact value 1
    run_fila("ivp", *IVP, "-fil_planar", "-o", tmp_path / "ivp.h5", check=0)
    run_fila("orbit", "-fil_f", 40, "-fil_planar", "-orbit_init_file", tmp_path / "ivp.h5", "-accuracy", 1e-6,
             "-summary", tmp_path / "a.json", "-o", tmp_path / "a.h5", "-quiet", check=0)
    s = json.loads((tmp_path / "a.json").read_text())
    assert s["resolution"] == "accuracy" and s["map_order"] == 5 and s["multipliers_resolved"]
    assert [lv["steps"] for lv in s["levels"]][0] == 50 and s["steps"] == s["levels"][-1]["steps"]
    assert s["period_error_estimate"] <= 1e-6 * s["period"] and s["estimates_asymptotic"]
    assert s["mean_bending_energy_error_estimate"] <= 1e-6 * s["mean_bending_energy"]
    fine = tmp_path / "fine.json"
    run_fila("orbit", "-fil_f", 40, "-fil_planar", "-orbit_init_file", tmp_path / "a.h5", "-orbit_steps",
             2 * s["steps"], "-orbit_order", 5, "-floquet_method", "none", "-summary", fine, "-quiet", check=0)
    f = json.loads(fine.read_text())
    assert 0.5 < abs(s["period"] - f["period"]) / s["period_error_estimate"] < 2
    assert 0.5 < abs(s["mean_bending_energy"] - f["mean_bending_energy"]) / s["mean_bending_energy_error_estimate"] < 2
    assert abs(s["period_extrapolated"] - f["period"]) < 0.2 * s["period_error_estimate"]
    mu, errors = multipliers(s), np.array(s["multiplier_error_estimate"])
    trivial = np.argmin(np.abs(mu - 1))
    assert 0.2 < abs(mu[trivial] - 1) / errors[trivial] < 2 and abs(mu[trivial] - 1) < 1e-6


def test_accuracy_not_reached_within_the_step_limit_is_a_failed_solve(whirling):
    _, d = whirling
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-accuracy", 1e-9, "-orbit_max_steps", 100,
                   "-floquet_method", "none", "-o", d / "unreached.h5")
    assert res.returncode == 1 and "200 steps per period exceed the limit 100 (-orbit_max_steps)" in res.stderr
    assert "at 100 steps the estimates are period" in res.stderr, res.stderr
    assert not (d / "unreached.h5").exists()


@pytest.fixture(scope="module")
def beating_3pi4(tmp_path_factory):
    """A planar IVP of asymmetric in-plane beating at (3 pi/4, 1, 40): its last frame guesses the orbit."""
    ivp = tmp_path_factory.mktemp("beat") / "planar.h5"
    run_fila("ivp", "-fil_planar", "-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-ivp_t_final", 10, "-o", ivp,
             "-quiet", check=0)
    return ivp


@pytest.mark.slow
def test_accuracy_resolves_multipliers_a_billion_apart(beating_3pi4, tmp_path):
    # the same beating in 3D with the defaults and -accuracy only: its off-plane multiplier 3.2e9 beside
    # 119.7, the time shift's 1 and the in-plane 0.154. Each is followed by its vector in its block and
    # estimated relative to max(1, |mu|); the off-plane block's products carry round-off of ~1e-5
    # absolute, which its multipliers of modulus ~1e-6 (zero within it) cannot beat and are not refined
    # for. Every estimate must hold against an independent discretisation: multiple shooting in 8
    # segments (stations restarting the steps) at 1600 steps, its multipliers by LAPACK on the lifted matrix
    orbit = ["-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-fil_planar", "false", "-orbit_init_file", beating_3pi4]
    run_fila("orbit", *orbit, "-accuracy", 1e-6, "-summary", tmp_path / "a.json", "-quiet", check=0)
    run_fila("orbit", *orbit, "-orbit_steps", 1600, "-orbit_order", 5, "-orbit_segments", 8, "-floquet_method",
             "dense", "-summary", tmp_path / "ref.json", "-quiet", check=0)
    s, ref = (json.loads((tmp_path / f"{name}.json").read_text()) for name in ("a", "ref"))
    mu, ref_mu = multipliers(s), multipliers(ref)
    errors = np.array(s["multiplier_error_estimate"])
    assert abs(mu[0]) > 3e9 and s["unit_multipliers"] == 1 and not s["stable"]
    for k in range(4):                               # 3.2e9, 119.7, 1, 0.154
        assert abs(mu[k] - ref_mu[k]) <= 2 * errors[k], (k, mu[k], ref_mu[k], errors[k])
        assert errors[k] <= 1e-6 * max(1, abs(mu[k]))
    assert abs(s["period"] - ref["period"]) <= 2 * s["period_error_estimate"] <= 2e-6 * s["period"]
    assert s["multipliers_roundoff_limited"] == [4, 5] and np.all(np.abs(mu[4:]) < errors[4:])


@pytest.mark.slow
def test_multiple_shooting_resolves_an_orbit_too_unstable_for_single_shooting(beating_3pi4, tmp_path):
    # asymmetric in-plane beating in 3D at (3 pi/4, 1, 40): a multiplier ~1e10, so that single shooting's
    # difference quotients leave the linear range (tests/test_continuation.py). The segments are chosen
    # from the guess's growth: 8, over each of which a perturbation grows ~1e4-fold. From the default
    # difference step 1e-4 differences of the map still leave the linear range there, the rings of roots
    # of the cyclic operator disagree, and that is reported, not returned as multipliers. Tangent-linear
    # products (the default) have no such range: two independent eigen-paths (SLEPc on the cyclic
    # operator, LAPACK on the lifted matrix) agree to 1e-6 relative, and the time shift's unit multiplier
    # is found
    orbit = ["-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-fil_planar", "false", "-orbit_init_file", beating_3pi4,
             "-orbit_steps", 80, "-eps_nev", 4]
    common = orbit + ["-orbit_planar", "false", "-orbit_segments", 0]          # 3D throughout
    res = run_fila("orbit", *common, "-floquet_method", "slepc", "-orbit_derivatives", "differences")
    assert "8 segment(s)" in res.stdout                         # chosen from the guess's growth (~1e11)
    assert res.returncode == 1 and "segment monodromies are not linear" in res.stderr, res.stderr
    run_fila("orbit", *common, "-floquet_method", "both", "-summary", tmp_path / "t.json", "-quiet", check=0)
    s = json.loads((tmp_path / "t.json").read_text())
    assert s["converged"] and not s["stable"] and s["segments"] == 8
    mu, md = multipliers(s), multipliers(s, "dense_floquet_multipliers")
    assert abs(md[0]) > 1e8 and abs(mu[0] - md[0]) < 1e-6 * abs(md[0])
    for z in md[1:4]:                                # 1e2, the unit multiplier and 0.17: resolved beside 1e10
        assert np.min(np.abs(mu - z)) < 1e-6 * abs(z)
    assert np.min(np.abs(mu - 1)) < 1e-3 and s["unit_multipliers"] == 1
    # the same discrete orbit (8 segments) solved in the planar model, its off-plane multipliers from the
    # off-plane block (-orbit_planar auto): the 1e10 is off-plane, and every multiplier is the 3D one
    run_fila("orbit", *orbit, "-orbit_segments", 8, "-floquet_method", "slepc", "-summary",
             tmp_path / "split.json", "-quiet", check=0)
    split = json.loads((tmp_path / "split.json").read_text())
    assert split["solved_in"].startswith("planar model") and abs(split["period"] - s["period"]) < 1e-12
    assert abs(multipliers(split, "off_plane_multipliers")[0] - md[0]) < 1e-6 * abs(md[0])
    for z in md[1:4]:
        assert np.min(np.abs(multipliers(split) - z)) < 1e-6 * abs(z)


def test_a_start_frame_inside_the_trajectory(whirling):
    """-orbit_init_time starts from the frame nearest that time, the period its first return after it:
    from the whirl's transient (t = 2 tau of the IVP) the same orbit as from the last frame; a time
    outside the trajectory is refused naming the option and the range."""
    s, d = whirling
    with h5py.File(d / "ivp.h5", "r") as fh:
        t_end = float(fh["trajectory/t"][-1])
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_init_time", 0.8 * t_end,
             "-orbit_steps", 100, "-accuracy", 1e-9, "-floquet_method", "none", "-summary", d / "mid.json",
             "-quiet", check=0)
    assert json.loads((d / "mid.json").read_text())["period"] == pytest.approx(s["period"], rel=1e-9)
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_init_time", t_end + 1)
    assert res.returncode == 2 and "-orbit_init_time" in res.stderr and f"[0, {t_end:g}] tau" in res.stderr
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_init_time", -2)
    assert res.returncode == 2 and "-orbit_init_time -2 is out of range" in res.stderr


def test_an_edge_trajectory_starts_where_it_returns_most_closely(whirling, tmp_path):
    """An edge trajectory (a file of fila bisect) given alone starts the orbit after the refinement
    from which it returns most closely, its first return the period guess: the whirl's IVP relabelled as
    an edge trajectory refined early in its transient and late on its orbit gives the orbit of the IVP
    itself; one with no refinement to start from is refused, naming the options that start it anyway."""
    from fila_petsc.drivers.orbit import guess_from_file
    from fila_petsc.model.params import FilamentParams
    s, d = whirling
    with h5py.File(d / "ivp.h5", "r") as fh:
        t_end = float(fh["trajectory/t"][-1])
    edge = tmp_path / "edge.h5"

    def relabelled(refined):
        edge.write_bytes((d / "ivp.h5").read_bytes())
        with h5py.File(edge, "a") as fh:          # what fila bisect's summary holds besides the IVP's
            summary = json.loads(fh.attrs["summary"])
            fh.attrs["summary"] = json.dumps(dict(summary, command="bisect", refinements=[
                {"t": t, "distance_after": 1e-7} for t in refined]))
    relabelled([])
    res = run_fila("orbit", "-fil_f", 40, "-orbit_init_file", edge)
    assert res.returncode == 2 and "does not return after any refinement" in res.stderr, res.stderr
    assert "-orbit_init_time" in res.stderr
    relabelled([0.5, 0.8 * t_end])
    q0, T0 = guess_from_file(str(edge), FilamentParams(f=40))
    with h5py.File(edge, "r") as fh:
        t = fh["trajectory/t"][()]
        assert np.array_equal(q0, fh["trajectory/q"][int(np.argmin(np.abs(t - 0.8 * t_end)))])
    assert T0 == pytest.approx(s["period"], rel=2e-2)
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", edge, "-orbit_steps", 100, "-accuracy", 1e-9,
             "-floquet_method", "none", "-summary", tmp_path / "edge.json", "-quiet", check=0)
    assert json.loads((tmp_path / "edge.json").read_text())["period"] == pytest.approx(s["period"], rel=1e-9)


@pytest.mark.slow
def test_an_orbit_that_collapsed_onto_the_steady_state_is_a_failed_solve(tmp_path):
    """The whirling branch's first points sit at its Hopf point (amplitude near zero); shooting from one
    at f = 36 walks onto the upright steady state, which any period closes. That is no orbit: the solve
    fails (exit 1) naming it, and writes no orbit file, where it used to report 'converged' with two unit
    multipliers and none near 1."""
    steady, whirl = tmp_path / "steady.h5", tmp_path / "whirl.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 40, "-o", steady, "-quiet", check=0)
    run_fila("continue", "-fil_N", 10, "-fil_f", 35.3, "-cont_branch", "periodic", "-cont_init_file", steady,
             "-cont_special", 0, "-cont_hopf_mode", "rotating", "-cont_end", 40, "-cont_max_points", 3,
             "-orbit_steps", 100, "-o", whirl, "-quiet", check=0)
    res = run_fila("orbit", "-fil_N", 10, "-fil_f", 36, "-orbit_init_file", whirl, "-orbit_steps", 100,
                   "-o", tmp_path / "o.h5", "-quiet", check=1)
    assert "Newton converged onto a steady state, not an orbit" in res.stderr
    assert not (tmp_path / "o.h5").exists()
    # the same guard in fila continue's start orbit: no first point (exit 1), no branch file
    res = run_fila("continue", "-fil_N", 10, "-fil_f", 36, "-cont_branch", "periodic", "-cont_init_file", whirl,
                   "-cont_end", 40, "-orbit_steps", 100, "-o", tmp_path / "c.h5", "-quiet", check=1)
    assert "no first point: the start orbit: Newton converged onto a steady state" in res.stderr
    assert not (tmp_path / "c.h5").exists()
    # and in fila bisect's shooting of its edge orbit: a trajectory that repeats the branch point's
    # near-Hopf motion three times is periodic to the edge tracker, and its orbit is refused, not reported
    script = f"""
import json
import numpy as np
from fila_petsc.petsc_env import petsc
petsc()
from fila_petsc.drivers.edge import edge_orbit
from fila_petsc.drivers.orbit import OrbitSettings
from fila_petsc.io.branch_file import read_branch
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.periodic import PeriodicProblem
point = min(read_branch({str(whirl)!r})[2], key=lambda pt: abs(pt.lam - 36))
params = FilamentParams(N=10, f=36)
problem = PeriodicProblem(params, steps=100)
fil = problem.filament()
states = problem.one_period(fil, point)[0][:-1]
q = np.concatenate([states] * 3 + [states[:1]])
t = np.arange(len(q)) * point.T / len(states)
summary = {{}}
orbit = edge_orbit(params, t, np.array([fil.tip(x) for x in q]), q, [{{"t": 0.0, "distance_after": 1.0}}], summary,
                   OrbitSettings(steps=100, floquet_method="none"), T=point.T)
print(json.dumps({{"orbit": orbit is not None, "error": summary.get("edge_orbit_error", "")}}))
"""
    out = json.loads(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                                    check=True).stdout.splitlines()[-1])
    assert not out["orbit"] and "Newton converged onto a steady state" in out["error"], out
def test_one_snes_per_solve_and_the_trust_region_keeps_its_radius(monkeypatch):
    # a state far from the whirling orbit (2 tau into the instability) with a period guess near its own:
    # each solve builds one SNES, whose Newton steps each re-centre the chart about the iterate, and
    # newtontr's radius carries from step to step (a SNES per step, each starting from the initial
    # radius, took 13 steps here); both globalisations reach the same orbit, the monitor once per iterate
    import pytest
    from fila_petsc.integrate.bdf import BDFIntegrator
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.petsc_env import petsc
    from fila_petsc.problems.periodic import PeriodicProblem
    from fila_petsc.solvers.newton import NewtonKrylov, SolveFailure
    from fila_petsc.states import orbit
    p = FilamentParams(f=40.0)
    problem = PeriodicProblem(p, steps=100)
    fil = problem.filament()
    kick = 0.1 * p.KB / p.L**2 * np.random.default_rng(1).standard_normal((p.N, 3))
    kick[0] = 0
    integ = BDFIntegrator(fil, 0.002 * problem.tau)
    integ.start(fil.upright())
    while integ.t < 2.0 * problem.tau:
        integ.step(kick if integ.t < 0.01 * problem.tau else None)
    built = []

    class Counted(NewtonKrylov):
        def __init__(self, *args, **kw):
            built.append(self)
            super().__init__(*args, **kw)
    monkeypatch.setattr(orbit, "NewtonKrylov", Counted)
    options = petsc().Options()
    found = {}
    try:
        for snes_type in ("newtonls", "newtontr"):
            options.setValue("orbit_snes_type", snes_type)
            seen = []
            point, info = orbit.solve_orbit(problem, integ.q, 0.40, guess_is_orbit=True,
                                            monitor=lambda it, r, T: seen.append(it))
            assert seen == list(range(info["iterations"] + 1)) and len(info["history"]) == len(seen)
            found[snes_type] = (point.T, info["iterations"])
        assert len(built) == 2
        with pytest.raises(SolveFailure, match="no convergence in 2 Newton steps.*last SNES DIVERGED_MAX_IT"):
            orbit.solve_orbit(problem, integ.q, 0.40, guess_is_orbit=True, max_it=2)
    finally:
        options.delValue("orbit_snes_type")
    assert found["newtonls"][1] == 5 and found["newtontr"][1] <= 8
    assert abs(found["newtontr"][0] - found["newtonls"][0]) < 1e-12
