"""The observed order of the fixed-step BDF maps in their step (the successive differences of the end
state over 0.1 tau from a moving state, steps doubled), of `fila ivp -ivp_order k`, and the higher-order
integrator's checkpoint."""
import numpy as np
import pytest

from fila_petsc.integrate.bdf import BDFIntegrator, flow_map
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time


def moving_state(fil, tau, seed=1):
    integ = BDFIntegrator(fil, 0.002 * tau)
    integ.start(fil.perturb(fil.upright(), 1e-2 * np.random.default_rng(seed).standard_normal(fil.ndof)))
    for _ in range(300):
        integ.step()
    return integ.q


@pytest.mark.parametrize("order, steps, tol, first", [(2, [10, 20, 40, 80], 0.25, 1.5), (3, [10, 20, 40, 80], 0.25, 2.5),
                                                      (4, [10, 20, 40, 80], 0.25, 3.5), (5, [20, 40, 80, 160], 0.25, 4.5),
                                                      (6, [10, 20, 40, 80], 0.5, 5.0)])
def test_observed_order_of_the_map(order, steps, tol, first):
    p = FilamentParams(f=40.0)
    fil, tau = Filament(p), relaxation_time(p)
    q0 = moving_state(fil, tau)
    ends = [flow_map(fil, q0, 0.1 * tau, n, order, tol=1e-13) for n in steps]
    d = [np.linalg.norm(fil.difference(a, b)) for a, b in zip(ends, ends[1:])]
    slopes = np.log2(np.array(d[:-1]) / np.array(d[1:]))
    # measured: 1.93, 1.98 (BDF2); 2.83, 2.89 (3); 3.87, 3.94 (4); 4.73, 4.88 (5, from 20 steps); 5.21, 5.69
    # (6, from 10 steps: from 20 the last difference, 1.5e-12, is at the steps' round-off)
    assert abs(slopes[-1] - order) < tol and slopes[0] > first, slopes


@pytest.mark.slow
@pytest.mark.parametrize("order", [4, 5])
def test_observed_order_of_fila_ivp(tmp_path, order):
    # the tip after 0.5 tau from a moving state, no perturbation force (a force switched off within a step
    # would depend on the step, a first-order error), against -ivp_dt tau/1600
    import json
    from conftest import run_fila
    run_fila("ivp", "-fil_f", 40, "-ivp_t_final", 2, "-ivp_dt", 0.002, "-o", tmp_path / "start.h5", "-quiet", check=0)
    tips = {}
    for dt in (0.01, 0.005, 0.0025, 0.000625):
        out = tmp_path / f"o{dt}.json"
        run_fila("ivp", "-fil_f", 40, "-ivp_init", "file", "-ivp_init_file", tmp_path / "start.h5", "-ivp_perturb", 0,
                 "-ivp_t_final", 0.5, "-ivp_dt", dt, "-ivp_order", order, "-summary", out, "-quiet", check=0)
        tips[dt] = np.array(json.loads(out.read_text())["tip_final"])
    e = [np.linalg.norm(tips[dt] - tips[0.000625]) for dt in (0.01, 0.005, 0.0025)]
    slopes = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    assert np.all(np.abs(slopes - order) < 0.6), slopes


@pytest.mark.parametrize("split", [2, 5, 12])
def test_higher_order_integrator_restores_bit_for_bit(split):
    # a checkpoint inside the extrapolated start, just after it, and among formula steps continues exactly
    p = FilamentParams(f=40.0)
    fil, tau = Filament(p), relaxation_time(p)
    q0 = fil.perturb(fil.upright(), 1e-2 * np.random.default_rng(2).standard_normal(fil.ndof))

    def integrator():
        return BDFIntegrator(fil, 0.01 * tau, 4, start_steps=5)
    straight = integrator()
    straight.start(q0)
    for _ in range(16):
        straight.step()
    half = integrator()
    half.start(q0)
    for _ in range(split):
        half.step()
    resumed = integrator()
    resumed.restore(half.state())
    for _ in range(16 - split):
        resumed.step()
    assert np.array_equal(resumed.q, straight.q) and resumed.n == straight.n == 16 and resumed.t == straight.t
    assert resumed.total_iters == straight.total_iters and resumed.jacobians == straight.jacobians


def test_the_stiff_spectrum_lies_on_the_negative_real_axis():
    # why fixed-step BDF of order 3..6 (A(alpha)-stable only: BDF5's sector is 51.8 degrees) suits this
    # flow: at the bent, randomly kinked start of scripts/bench_accuracy.py, every eigenvalue of the
    # linearisation faster than 100/tau lies within a few degrees of the negative real axis (measured:
    # the 53 faster than 100/tau, -8.2e4 .. -117 /tau, within 2.1 degrees); the complex ones are slow
    p = FilamentParams(N=20, f=40)
    fil, tau = Filament(p), relaxation_time(p)
    q0 = fil.perturb(fil.arc(turning=0.5), 0.002 * np.random.default_rng(3).standard_normal(fil.ndof))
    h, n = 1e-6, fil.ndof
    columns = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        plus, minus = (fil.rhs(fil.perturb(q0, s * e)) for s in (1, -1))
        columns.append((plus - minus) / (2 * h))
    lam = np.linalg.eigvals(np.array(columns).T) * tau
    fast = lam[np.abs(lam) > 100]
    assert len(fast) >= 45 and np.all(fast.real < 0)
    assert np.max(np.abs(np.degrees(np.angle(-fast)))) < 5
