"""The BDF2 integrator: reference agreement, order 2, determinism, smoothness, and the dynamics."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc import _core, linalg
from fila_petsc.integrate import bdf_ref
from fila_petsc.integrate.bdf import BDFIntegrator, flow_map
from fila_petsc.model import filament_ref as ref
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time
from conftest import lu_product, perturbed, run_fila


@pytest.mark.parametrize("planar, order", [(False, 2), (True, 2), (False, 4), (True, 4)])
def test_compiled_step_equals_reference(planar, order):
    p = FilamentParams(N=10, f=50, kappa0=1.0, beta=1.3, planar=planar)
    fil = Filament(p)
    tau = relaxation_time(p)
    dt = 2e-3 * tau
    integ = BDFIntegrator(fil, dt, order, tol=1e-13)
    integ.start(perturbed(fil, fil.arc(), 0.01, seed=1))
    for _ in range(order + 1):
        integ.step()
    problem, z0, _, _ = integ.formula_problem()
    nl = fil.nlam
    q, _, _, _, _ = bdf_ref.step(p, problem.qn, problem.Htr, problem.Hrot, z0[:nl], z0[nl:], dt, problem.b,
                                 tol=1e-13)
    integ.step()
    assert np.max(np.abs(integ.q - q)) < 1e-10
    # the core's centres are the Python ones to round-off: it adds the links to the base one by one,
    # NumPy adds their cumulative sum
    assert np.max(np.abs(integ.Y - fil.positions(integ.q))) < 1e-13 * p.L


@pytest.mark.parametrize("mobility", ["local", "rpy-wall"])
def test_approximate_jacobian_against_reference(mobility):
    """The core's J is bdf_ref's for local mobility; otherwise it keeps the model's mobility (frozen)."""
    p = FilamentParams(N=8, f=50, kappa0=1.0, mobility=mobility)
    fil = Filament(p)
    integ = BDFIntegrator(fil, 0.01)
    integ.start(perturbed(fil, fil.arc(), 0.05, seed=1))
    integ.step()
    integ.step()
    problem, z0, _, _ = integ.formula_problem()
    LU, piv = np.empty((len(z0), len(z0))), np.empty(len(z0), dtype=np.intc)
    assert _core.step_factor(fil.core_params, problem, z0, LU, piv) == 0
    J = lu_product(LU, piv)
    args = (problem.qn, problem.Htr, problem.Hrot, problem.dt, problem.b)
    J_ref = bdf_ref.approximate_jacobian(lambda z: bdf_ref.residual(p, z, *args, mobility="local"), z0)
    J_model = bdf_ref.approximate_jacobian(lambda z: bdf_ref.residual(p, z, *args), z0)
    scale = np.max(np.abs(J_ref))
    if mobility == "local":
        assert np.max(np.abs(J - J_ref)) < 1e-6 * scale
    else:
        assert np.max(np.abs(J - J_ref)) > 1e-5 * scale
        assert np.max(np.abs(J - J_model)) < 1e-5 * scale


def test_lapack_and_builtin_factorisations_agree():
    """The core factorises with the LAPACK linalg.py found (PETSc's, on every supported install): the
    step's LU has the built-in loop's pivots and factors, the multipliers' Cholesky its velocities."""
    assert linalg.LAPACK != "built-in", "linalg.py found no LAPACK for the compiled core"
    addresses = linalg.routines(linalg.LAPACK)
    p = FilamentParams(N=12, f=50, kappa0=1.0)
    fil = Filament(p)
    integ = BDFIntegrator(fil, 0.01)
    q = perturbed(fil, fil.arc(), 0.05, seed=2)
    integ.start(q)
    integ.step()
    problem, z0, _, _ = integ.formula_problem()
    out = {}
    try:
        for use in (True, False):
            assert _core.set_lapack(*(addresses if use else (0, 0))) is use
            LU, piv = np.empty((len(z0), len(z0))), np.empty(len(z0), dtype=np.intc)
            assert _core.step_factor(fil.core_params, problem, z0, LU, piv) == 0
            out[use] = (LU, piv) + fil.velocities(q)
    finally:
        linalg.connect()
    (LU, piv, U, lam), (LU0, piv0, U0, lam0) = out[True], out[False]
    assert np.array_equal(piv, piv0)
    assert np.max(np.abs(LU - LU0)) < 1e-12 * np.max(np.abs(LU0))
    assert np.max(np.abs(U - U0)) < 1e-12 * np.max(np.abs(U0))
    assert np.max(np.abs(lam - lam0)) < 1e-12 * np.max(np.abs(lam0))


@pytest.mark.parametrize("user, expected", [(None, 1), ("2", 2)])
def test_one_blas_thread_even_after_numpy_unless_the_user_chose(user, expected):
    """A program that imports numpy before fila_petsc has OpenBLAS's threads started (os.cpu_count() of
    them); connecting the core's LAPACK holds them to one, but a user's OPENBLAS_NUM_THREADS stands."""
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    if user:
        env["OPENBLAS_NUM_THREADS"] = user
    code = ("import numpy, ctypes\nfrom fila_petsc import linalg\n"
            "print(getattr(ctypes.CDLL(linalg.LAPACK), 'openblas_get_num_threads', lambda: -1)())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    if int(out) == -1:
        pytest.skip("the LAPACK found is not OpenBLAS")
    assert int(out) == expected


def tip_after(fil, q0, T, nsteps):
    return fil.tip(flow_map(fil, q0, T, nsteps, tol=1e-13))


def test_second_order_convergence():
    p = FilamentParams(f=40)
    fil = Filament(p)
    tau = relaxation_time(p)
    q0 = perturbed(fil, fil.arc(turning=0.5), 0.002, seed=3)   # smooth: no fast transient
    T = 0.1 * tau
    tips = [tip_after(fil, q0, T, n) for n in (50, 100, 200, 400)]
    errs = [np.linalg.norm(tips[k] - tips[k + 1]) for k in range(3)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2) < 0.05), orders


def test_time_map_is_deterministic_and_smooth():
    p = FilamentParams(f=40)
    fil = Filament(p)
    tau = relaxation_time(p)
    q0 = perturbed(fil, fil.upright(), 0.01, seed=4)
    T, n = 0.2 * tau, 100
    a = flow_map(fil, q0, T, n)
    assert np.array_equal(a, flow_map(fil, q0, T, n))             # bit for bit
    rng = np.random.default_rng(0)
    v = rng.standard_normal(fil.ndof)
    v /= np.linalg.norm(v)
    products = []
    for eps in (1e-5, 5e-6):
        qp, qm = flow_map(fil, fil.perturb(q0, eps * v), T, n), flow_map(fil, fil.perturb(q0, -eps * v), T, n)
        products.append(fil.difference(qp, qm) / (2 * eps))
    rel = np.linalg.norm(products[0] - products[1]) / np.linalg.norm(products[1])
    assert rel < 1e-6, rel


def tip_history(f, t_final, dt=2e-3, seed=1, amp=0.1):
    p = FilamentParams(f=f)
    fil = Filament(p)
    tau = relaxation_time(p)
    rng = np.random.default_rng(seed)
    kick = amp * p.KB / p.L**2 * rng.standard_normal((p.N, 3))
    kick[0] = 0
    integ = BDFIntegrator(fil, dt * tau)
    integ.start(fil.upright())
    out = []
    while integ.t < t_final * tau:
        integ.step(kick if integ.t < 0.01 * tau else None)
        out.append((integ.t / tau, *fil.tip(integ.q)))
    return fil, integ, np.array(out)


def test_below_threshold_perturbations_decay():
    _, _, h = tip_history(30.0, 3.0)
    r = np.hypot(h[:, 1], h[:, 2])
    early, late = r[(h[:, 0] > 0.2) & (h[:, 0] < 0.4)].max(), r[h[:, 0] > 2.8].max()
    assert late < 0.2 * early


def test_above_threshold_perturbations_grow_into_whirling():
    """(0, 1, 40): the tip settles on a circle at constant height, turning at a constant rate."""
    fil, _, h = tip_history(40.0, 8.0)
    late = h[h[:, 0] > 6.0]
    r = np.hypot(late[:, 1], late[:, 2])
    assert r.mean() > 5.0                                          # a finite-amplitude state
    assert np.ptp(r) < 1e-3 * r.mean()
    assert np.ptp(late[:, 3]) < 1e-3 * fil.p.L
    phase = np.unwrap(np.arctan2(late[:, 2], late[:, 1]))
    rate = np.diff(phase) / np.diff(late[:, 0])
    assert np.ptp(rate) < 1e-3 * abs(rate.mean())


def test_large_amplitude_f300_stays_well_behaved():
    p = FilamentParams(f=300)
    fil, integ, h = tip_history(300.0, 1.5, dt=5e-4)
    q = integ.q
    assert np.all(np.isfinite(h))
    assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)
    Y = ref.positions(p, q)
    U, _ = fil.velocities(q)
    t = ref.frames(q)[0]
    link = U[1:, :3] - U[:-1, :3] - 0.5 * p.dL * (np.cross(U[:-1, 3:], t[:-1]) + np.cross(U[1:, 3:], t[1:]))
    assert np.max(np.abs(link)) < 1e-10 * np.max(np.abs(U[:, :3]))  # the constraints hold
    assert np.max(np.abs(U[0])) < 1e-10 * np.max(np.abs(U))
    assert np.min(Y[1:, 2]) > 0.9 * p.a                            # nothing passed through the wall
    assert np.min(h[:, 3]) < 0.9 * p.L                             # it really did bend a lot
    assert integ.lte_max < 0.05


def test_rotated_start_gives_the_rotated_trajectory():
    """Isotropic case: rotate a state about z (frames turned back about t): the trajectory rotates."""
    from fila_petsc.model.quaternion import qexp, qmul
    p = FilamentParams(f=45)
    fil = Filament(p)
    tau = relaxation_time(p)
    q0 = fil.canonical(perturbed(fil, fil.upright(), 0.01, seed=8))
    alpha = 1.1
    rz = qexp(np.array([0.0, 0.0, alpha]))
    q0r = qmul(qmul(rz, q0), np.broadcast_to(qexp(np.array([-alpha, 0.0, 0.0])), q0.shape))
    q0r[0] = q0[0]
    a = flow_map(fil, q0, 0.3 * tau, 150, tol=1e-13)
    b = flow_map(fil, q0r, 0.3 * tau, 150, tol=1e-13)
    R = ref.rotmat(rz)
    assert np.max(np.abs(ref.positions(p, b) - ref.positions(p, a) @ R.T)) < 1e-9 * p.L
    assert np.linalg.norm(fil.tip(a) - fil.tip(q0)) > 0.1               # it did move


def test_ivp_accuracy_chooses_the_steps_and_its_estimate_holds(tmp_path):
    """fila ivp -accuracy 1e-6: BDF5 at steps halved until the estimated error of the stored states is
    within 1e-6 rad. The estimate must hold against an independent finer run: the fixed-step BDF5 of
    -ivp_order 5 at an eighth of the step chosen, from the same state (a growing whirl, no forces)."""
    start, a, ref = tmp_path / "start.h5", tmp_path / "a.h5", tmp_path / "ref.h5"
    run_fila("ivp", "-fil_f", 40, "-ivp_t_final", 2, "-accuracy", 1e-6, "-o", start, "-quiet", check=0)
    common = ["-fil_f", 40, "-ivp_init_file", start, "-ivp_perturb", 0, "-ivp_t_final", 1, "-ivp_output_dt", 0.05,
              "-quiet"]
    run_fila("ivp", *common, "-accuracy", 1e-6, "-o", a, "-summary", tmp_path / "a.json", check=0)
    s = json.loads((tmp_path / "a.json").read_text())
    assert s["resolution"] == "accuracy" and s["order"] == 5 and s["state_error_estimate"] <= 1e-6
    assert [lv["dt"] for lv in s["levels"]][0] == 0.05 and s["dt"] == s["levels"][-1]["dt"]
    run_fila("ivp", *common, "-ivp_order", 5, "-ivp_dt", s["dt"] / 8, "-o", ref, check=0)
    fil = Filament(FilamentParams(f=40))
    with h5py.File(a, "r") as fa, h5py.File(ref, "r") as fr:
        qa, qr = fa["trajectory/q"][:], fr["trajectory/q"][:]
    assert qa.shape == qr.shape
    error = max(float(np.max(np.abs(fil.difference(x, y)))) for x, y in zip(qa, qr))
    assert 0.3 < error / s["state_error_estimate"] < 2, (error, s["state_error_estimate"])


def test_ivp_accuracy_refuses_what_it_cannot_honour():
    for args, text in [(["-accuracy", 1e-2], "-accuracy 0.01 is out of range: allowed 0 (fixed steps) or (0, 1e-3]"),
                       (["-accuracy", 1e-6, "-ivp_dt", 0.002], "-ivp_dt 0.002 fixes the steps: not with -accuracy"),
                       (["-accuracy", 1e-6, "-ivp_output_dt", 0.015], "-ivp_output_dt 0.015 is not a whole multiple"),
                       (["-accuracy", 1e-6, "-array_layout", "line"], "-accuracy is for one filament")]:
        res = run_fila("ivp", "-fil_f", 40, "-ivp_t_final", 0.1, *args)
        assert res.returncode == 2 and text in res.stderr, res.stderr


def test_ivp_accuracy_stopped_by_a_signal_keeps_nothing(tmp_path):
    # its levels are not resumable: a SIGTERM ends the run with the stop status and no file, partial or not
    out = tmp_path / "stop.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "ivp", "-fil_f", "40", "-ivp_t_final", "30", "-accuracy", "1e-7",
           "-o", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "nothing is kept" in stdout, stdout
    assert not list(tmp_path.iterdir())
