"""The planar model is the 3D model restricted to the invariant (x, z) plane (docs/models.md): the
planar-beating orbit at (0, 1, 40), N = 10, has the same period in both, to the solvers' tolerance."""
import json

import pytest

from conftest import run_fila

N10 = ["-fil_N", 10, "-fil_f", 40]


@pytest.mark.slow
def test_planar_beating_period_is_the_same_in_the_planar_and_the_3d_model(tmp_path):
    run_fila("ivp", *N10, "-fil_planar", "-ivp_t_final", 6, "-ivp_dt", 0.002, "-ivp_output_dt", 0.005,
             "-o", tmp_path / "ivp.h5", "-quiet", check=0)
    periods = {}
    for planar in ("true", "false"):
        # fixed steps: the same discrete time-T map in both, so only Newton's tolerance separates them;
        # the 3D run in 3D throughout (-orbit_planar auto would solve it in the planar model)
        run_fila("orbit", *N10, "-fil_planar", planar, "-orbit_planar", "false", "-orbit_init_file", tmp_path / "ivp.h5",
                 "-orbit_steps", 50, "-accuracy", 1e-9, "-floquet_method", "none", "-summary", tmp_path / f"{planar}.json",
                 "-quiet", check=0)
        s = json.loads((tmp_path / f"{planar}.json").read_text())
        assert s["converged"] and s["params"]["planar"] == (planar == "true")
        periods[planar] = s["period"]
    assert 0.35 < periods["true"] < 0.6
    assert periods["false"] == pytest.approx(periods["true"], rel=1e-8)
