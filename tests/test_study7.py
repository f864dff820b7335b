"""Study 7's IVP against the spectrum: in the lab curvature frame at (3pi/4, 1, 25) the steady state is
stable and the off-plane component of mu decays at the rate of the rightmost (off-plane) eigenvalue."""
import json

import h5py
import numpy as np
import pytest

from fila_petsc.cli.plot import material_mu
from conftest import run_fila

K3 = 3 * np.pi / 4


@pytest.mark.slow
def test_off_plane_mu_decays_at_the_rightmost_eigenvalue(tmp_path):
    run_fila("spectrum", "-fil_kappa0", K3, "-fil_f", 25, "-fil_frame", "lab", "-eps_nev", 2,
             "-summary", tmp_path / "s.json", "-quiet", check=0)
    s = json.load(open(tmp_path / "s.json"))
    lam = s["eigenvalues"][0]
    assert lam[1] == 0.0 and s["in_plane_fraction"][0] < 1e-12        # real and off-plane
    run_fila("ivp", "-fil_kappa0", K3, "-fil_f", 25, "-fil_frame", "lab", "-ivp_init", "steady",
             "-ivp_t_final", 4, "-ivp_output_dt", 0.02, "-o", tmp_path / "ivp.h5", "-quiet", check=0)
    with h5py.File(tmp_path / "ivp.h5") as fh:
        t, q = fh["trajectory/t"][()], fh["trajectory/q"][()]
    mu = material_mu(q)
    assert np.allclose(np.linalg.norm(mu, axis=-1), 1.0)
    off = np.hypot(mu[..., 0], mu[..., 2]).max(axis=1)
    late = t > 1.5                                                     # after the faster modes have gone
    rate = np.polyfit(t[late], np.log(off[late]), 1)[0]
    assert abs(rate - lam[0]) < 1e-3 * abs(lam[0]), (rate, lam)
