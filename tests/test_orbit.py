"""Periodic orbits at (0, 1, 40) from an IVP file in one command, and their Floquet multipliers."""
import json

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
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", d / "ivp.h5", "-orbit_steps", 100,
             "-floquet_method", "both", "-summary", d / "orbit.json", "-o", d / "orbit.h5", "-quiet", check=0)
    return json.loads((d / "orbit.json").read_text()), d


def test_whirling_is_a_stable_rotating_wave(whirling):
    s, _ = whirling
    assert s["converged"] and s["relative_residual"] < 1e-10
    mu = multipliers(s)
    assert np.sum(np.abs(mu - 1) < 1e-7) == 1                 # one unit multiplier: a rotating wave
    assert s["trivial_multiplier_error"] < 1e-7
    assert s["unit_multipliers"] == 1 and s["unit_multiplier_errors"][0] < 1e-7
    assert s["stable"] and np.all(np.abs(mu[np.abs(mu - 1) > 1e-7]) < 1)
    assert 0.3 < s["period"] < 0.5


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


def test_planar_beating_is_unstable_with_two_unit_multipliers(tmp_path):
    run_fila("ivp", *IVP, "-fil_planar", "-o", tmp_path / "ivp.h5", check=0)
    # the 3D orbit from the planar model's trajectory: -fil_planar false, or the file's true is taken
    run_fila("orbit", "-fil_f", 40, "-fil_planar", "false", "-orbit_init_file", tmp_path / "ivp.h5",
             "-summary", tmp_path / "o.json", "-quiet", check=0)
    s = json.loads((tmp_path / "o.json").read_text())
    assert s["converged"] and s["relative_residual"] < 1e-10
    mu = multipliers(s)
    # rotation about z: exact in the discrete map; the time shift: 1 + O(dt^2) (5.8e-4 at 200 steps)
    assert np.sum(np.abs(mu - 1) < 1e-7) == 1
    assert np.sum(np.abs(mu - 1) < 2e-3) == 2
    assert not s["stable"] and np.abs(mu[0]) > 2
    assert s["unit_multipliers"] == 2 and max(s["unit_multiplier_errors"]) < 2e-3    # by symmetry
    assert 0.35 < s["period"] < 0.5


def test_period_guess_from_coarse_samples_is_not_a_multiple(tmp_path):
    # asymmetric beating of the planar model, stored every 0.05 tau (about 9 frames per period): the
    # sampled signal recurs after 3 T; the orbit must still be the one of period T, not its triple
    ivp = tmp_path / "planar.h5"
    run_fila("ivp", "-fil_planar", "-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-ivp_t_final", 20,
             "-o", ivp, "-quiet", check=0)
    run_fila("orbit", "-fil_planar", "-fil_kappa0", 3 * np.pi / 4, "-fil_f", 40, "-orbit_init_file", ivp,
             "-floquet_method", "none", "-summary", tmp_path / "o.json", check=0)
    T = json.load(open(tmp_path / "o.json"))["period"]
    assert T == pytest.approx(0.4675, rel=1e-3)
