"""The hard cases with nothing but the physical parameters and -accuracy: each reports its result with
an error estimate that holds against an independent value, or fails naming the remedy
(docs/hard_cases.md; scripts/bench_hard_cases.py times them beside expert options)."""
import json

import numpy as np
import pytest

from conftest import run_fila

K3 = 3 * np.pi / 4
# the whirling period at (0, 1, 40), N = 20, from a Richardson-extrapolated order-4 map of BDF2: another
# scheme than the BDF5 levels of -accuracy (docs/numerics.md)
WHIRLING_PERIOD = 0.3993767212


def summary(path):
    return json.loads(path.read_text())


@pytest.mark.slow
def test_whirling_from_the_defaults(tmp_path):
    ivp = tmp_path / "ivp.h5"
    run_fila("ivp", "-fil_f", 40, "-accuracy", 1e-6, "-o", ivp, "-summary", tmp_path / "ivp.json", "-quiet", check=0)
    assert summary(tmp_path / "ivp.json")["state_error_estimate"] <= 1e-6
    run_fila("orbit", "-fil_f", 40, "-orbit_init_file", ivp, "-accuracy", 1e-6, "-summary", tmp_path / "o.json",
             "-quiet", check=0)
    s = summary(tmp_path / "o.json")
    assert s["stable"] and s["multipliers_resolved"] and s["period_error_estimate"] <= 1e-6 * s["period"]
    # the estimate bounds the error, up to the reference's own (7.6e-10 relative)
    assert abs(s["period"] - WHIRLING_PERIOD) <= 2 * s["period_error_estimate"] + 1e-9 * WHIRLING_PERIOD


@pytest.mark.slow
def test_asymmetric_beating_in_3d_at_beta_2_from_the_defaults(tmp_path):
    # (3 pi/4, 2, 40) in 3D from a planar IVP: every multiplier within the target or at its block's
    # round-off, and the leading one within its estimate of multiple shooting at 800 steps in 8
    # segments with LAPACK (another discretisation)
    ivp = tmp_path / "ivp.h5"
    run_fila("ivp", "-fil_planar", "-fil_kappa0", K3, "-fil_beta", 2, "-fil_f", 40, "-accuracy", 1e-6, "-o", ivp,
             "-quiet", check=0)
    model = ["-fil_kappa0", K3, "-fil_beta", 2, "-fil_f", 40, "-fil_planar", "false"]
    run_fila("orbit", *model, "-orbit_init_file", ivp, "-accuracy", 1e-6, "-o", tmp_path / "o.h5", "-summary",
             tmp_path / "o.json", "-quiet", check=0)
    # (its Newton target far below the first's errors, or it would take that orbit as it stands)
    run_fila("orbit", *model, "-orbit_init_file", tmp_path / "o.h5", "-orbit_steps", 800, "-orbit_order", 5,
             "-orbit_segments", 8, "-floquet_method", "dense", "-accuracy", 1e-9, "-summary", tmp_path / "ref.json",
             "-quiet", check=0)
    s, ref = summary(tmp_path / "o.json"), summary(tmp_path / "ref.json")
    mu = np.array([complex(*z) for z in s["floquet_multipliers"]])
    ref_mu = np.array([complex(*z) for z in ref["floquet_multipliers"]])
    errors = np.array(s["multiplier_error_estimate"])
    target = 1e-6 * np.maximum(1, np.abs(mu))
    limited = np.zeros(len(mu), dtype=bool)
    limited[s["multipliers_roundoff_limited"]] = True
    assert np.all((errors <= target) | limited)
    assert abs(mu[0] - ref_mu[0]) <= 2 * errors[0] + 1e-6 * abs(ref_mu[0]), (mu[0], ref_mu[0], errors[0])
    assert abs(s["period"] - ref["period"]) <= 2 * s["period_error_estimate"] + 1e-6 * ref["period"]


@pytest.mark.slow
def test_large_force_spectrum_and_ivp_from_the_defaults(tmp_path):
    # f = 300: the steady state's rightmost eigenvalues by SLEPc against the dense path, and the IVP with
    # -accuracy reporting its estimate within the target (its first steps, too long at f = 300, fail and are
    # halved)
    run_fila("spectrum", "-fil_f", 300, "-summary", tmp_path / "s.json", "-quiet", check=0)
    run_fila("spectrum", "-fil_f", 300, "-spectrum_method", "dense", "-summary", tmp_path / "d.json", "-quiet", check=0)
    lam = complex(*summary(tmp_path / "s.json")["eigenvalues"][0])
    dense = complex(*summary(tmp_path / "d.json")["eigenvalues"][0])
    assert dense.real > 900 and abs(lam - dense) < 1e-8 * abs(dense)
    run_fila("ivp", "-fil_f", 300, "-ivp_t_final", 0.2, "-accuracy", 1e-6, "-summary", tmp_path / "i.json", "-quiet",
             check=0)
    s = summary(tmp_path / "i.json")
    assert s["resolution"] == "accuracy" and s["state_error_estimate"] <= 1e-6
