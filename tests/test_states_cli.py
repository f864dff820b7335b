"""fila steady / spectrum end to end: summaries, sweeps over MPI ranks, failures reported."""
import json

import h5py
import numpy as np
import pytest

from conftest import run_fila

K3 = ["-fil_kappa0", 2.356194490192345]


def test_spectrum_summary_and_file(tmp_path):
    run_fila("spectrum", *K3, "-fil_f", 17.8, "-spectrum_method", "both", "-o", tmp_path / "s.h5",
             "-summary", tmp_path / "s.json", "-quiet", check=0)
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["converged"] and s["residual"] < 1e-9
    lam = np.array(s["eigenvalues"])
    assert np.all(np.diff(lam[:, 0]) <= 1e-12)                       # sorted by decreasing real part
    assert abs(lam[0, 0]) < 0.2 and s["in_plane_fraction"][0] < 0.5  # the off-plane pair near onset
    assert np.allclose(lam, s["dense_eigenvalues"], rtol=1e-8, atol=1e-9)
    with h5py.File(tmp_path / "s.h5") as fh:
        g = fh["points/000000"]
        assert g["eigenvectors"].shape == (6, 57) and g["q"].shape == (20, 4)
        assert fh["state/q"].shape == (20, 4) and fh.attrs["tau"] == s["tau"]
    res = run_fila("plot", "eigenvector", tmp_path / "s.h5", "-k", 0, "-o", tmp_path / "e.png", check=0)
    assert (tmp_path / "e.png").stat().st_size > 10000, res.stderr


@pytest.mark.slow
def test_sweep_over_two_ranks_equals_one_rank(tmp_path):
    args = ["spectrum", *K3, "-fil_f", "17:18:0.5", "-eps_nev", 4, "-quiet"]
    run_fila(*args, "-summary", tmp_path / "one.json", check=0)
    run_fila(*args, "-summary", tmp_path / "two.json", "-o", tmp_path / "two.h5", mpi=2, check=0)
    one, two = (json.loads((tmp_path / n).read_text()) for n in ("one.json", "two.json"))
    assert [p["params"]["f"] for p in two["points"]] == [17.0, 17.5, 18.0]
    for a, b in zip(one["points"], two["points"]):
        assert np.allclose(a["eigenvalues"], b["eigenvalues"], rtol=1e-12)
    # the off-plane pair crosses between 17.5 and 18 (published 17.8)
    re = [p["eigenvalues"][0][0] for p in two["points"]]
    assert re[1] < 0 < re[2]
    run_fila("plot", "spectrum", tmp_path / "two.h5", "-o", tmp_path / "sp.png", check=0)


def test_steady_writes_a_state_that_starts_an_ivp(tmp_path):
    run_fila("steady", *K3, "-fil_f", 10, "-o", tmp_path / "st.h5", "-summary", tmp_path / "st.json", "-quiet",
             check=0)
    s = json.loads((tmp_path / "st.json").read_text())
    assert s["converged"] and "mean_bending_energy" in s and s["tip"][0] < 0
    run_fila("ivp", *K3, "-fil_f", 10, "-ivp_init", "file", "-ivp_init_file", tmp_path / "st.h5",
             "-ivp_perturb", 0, "-ivp_t_final", 0.1, "-ivp_dt", 0.01, "-summary", tmp_path / "i.json", check=0)
    i = json.loads((tmp_path / "i.json").read_text())
    assert np.allclose(i["tip_final"], s["tip"], atol=1e-6)             # a steady state stays put


def test_failed_solve_is_reported_and_not_stored_as_converged(tmp_path):
    res = run_fila("steady", *K3, "-fil_f", 30, "-steady_init", "arc", "-steady_snes_max_it", 1,
                   "-summary", tmp_path / "f.json")
    assert res.returncode == 1
    s = json.loads((tmp_path / "f.json").read_text())
    assert s["converged"] is False and "DIVERGED_MAX_IT" in s["error"]


@pytest.mark.parametrize("args, text", [
    (["spectrum", "-fil_f", "30:40:-1"], "range a:b:step"),
    (["spectrum", "-spectrum_method", "arpack"], "allowed slepc | dense | both"),
    (["steady", "-accuracy", 0.1], "-accuracy 0.1 is out of range"),
    (["steady", "-steady_snse_type", "newtontr"], "unknown option"),
    (["orbit", "-fil_f", 40], "-orbit_init_file PATH is required"),
])
def test_bad_solver_input(args, text):
    res = run_fila(*args)
    assert res.returncode == 2 and text in res.stderr, res.stderr


def test_plot_steady_shapes(tmp_path):
    out = tmp_path / "shapes.h5"
    run_fila("steady", "-fil_planar", "-fil_f", 0, "-fil_kappa0", "0.5,1.5", "-o", out, "-quiet", check=0)
    res = run_fila("plot", "shapes", out, "-o", tmp_path / "shapes.png", check=0)
    assert (tmp_path / "shapes.png").stat().st_size > 10000, res.stderr


def test_steady_solve_is_judged_by_its_own_norm(monkeypatch):
    # the target is |F|_inf <= A; SNES tests |F|_2 and may end DIVERGED_LINE_SEARCH at the noise floor
    # above it while |F|_inf already meets A (seen at N = 40): that state is converged; one that does not
    # meet it still fails, with SNES's reason
    import numpy as np
    import pytest
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    from fila_petsc.problems.steady import SteadyProblem
    from fila_petsc.solvers.newton import SolveFailure
    from fila_petsc.states import steady
    problem = SteadyProblem(FilamentParams(f=20.0))
    upright = Filament(problem.params).upright()          # steady at any f for kappa0 = 0

    def stalled(step):
        def newton_krylov(residual, x0, **kw):
            return np.full_like(x0, step), {"converged": False, "snes_reason": "DIVERGED_LINE_SEARCH",
                                            "snes_type": "newtonls", "iterations": 3, "ksp_reason": "CONVERGED_RTOL"}
        return newton_krylov
    monkeypatch.setattr(steady, "newton_krylov", stalled(0.0))
    q, info = steady.solve_steady(problem, upright)
    assert info["converged"] and info["residual"] <= problem.accuracy.steady().atol
    monkeypatch.setattr(steady, "newton_krylov", stalled(1e-3))
    with pytest.raises(SolveFailure, match="DIVERGED_LINE_SEARCH"):
        steady.solve_steady(problem, upright)
    # an evaluation that failed inside the solve (here every one: a state said to be through the wall) is
    # named in the failure, not only the huge residual PETSc saw in its place
    def through_the_wall(fil, q_base):
        def residual(u):
            raise ArithmeticError("a segment centre is below the wall (z <= 0)")
        return residual
    monkeypatch.setattr(problem, "state_residual", through_the_wall)
    with pytest.raises(SolveFailure, match=r"1\.000e\+10 .*; a failed evaluation: a segment centre is below the wall"):
        steady.solve_steady(problem, upright)
