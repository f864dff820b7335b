"""The observed order of the time-T maps in their step: 2 for BDF2, 4 for its Richardson extrapolation
(the successive differences of the end state over 0.1 tau from a moving state, steps doubled)."""
import numpy as np
import pytest

from fila_petsc.integrate.bdf2 import BDF2Integrator
from fila_petsc.integrate.richardson import extrapolated_map
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time


@pytest.mark.parametrize("order, steps", [(2, [10, 20, 40, 80]), (4, [5, 10, 20, 40])])
def test_observed_order_of_the_map(order, steps):
    p = FilamentParams(f=40.0)
    fil, tau = Filament(p), relaxation_time(p)
    integ = BDF2Integrator(fil, 0.002 * tau)
    integ.start(fil.perturb(fil.upright(), 1e-2 * np.random.default_rng(1).standard_normal(fil.ndof)))
    for _ in range(300):
        integ.step()
    ends = [extrapolated_map(fil, integ.q, 0.1 * tau, n, order, 1e-13) for n in steps]
    d = [np.linalg.norm(fil.difference(a, b)) for a, b in zip(ends, ends[1:])]
    slopes = np.log2(np.array(d[:-1]) / np.array(d[1:]))
    # measured: 1.93, 1.98 (order 2); 3.73, 3.92 (order 4)
    assert abs(slopes[-1] - order) < 0.25 and slopes[0] > order - 0.5, slopes


def test_observed_order_of_fila_ivp_at_order_4(tmp_path):
    # the tip after 0.5 tau from a moving state, no perturbation force (a force switched off within a step
    # would depend on the step, a first-order error), against -ivp_dt tau/800. Measured: slopes 3.49,
    # 3.84, 4.03 (dt = 0.02 ... 0.0025), where BDF2 gives 1.84, 1.95, 1.98
    import json
    from conftest import run_fila
    run_fila("ivp", "-fil_f", 40, "-ivp_t_final", 2, "-ivp_dt", 0.002, "-o", tmp_path / "start.h5", "-quiet", check=0)
    tips = {}
    for dt in (0.01, 0.005, 0.0025, 0.00125):
        out = tmp_path / f"o{dt}.json"
        run_fila("ivp", "-fil_f", 40, "-ivp_init", "file", "-ivp_init_file", tmp_path / "start.h5", "-ivp_perturb", 0,
                 "-ivp_t_final", 0.5, "-ivp_dt", dt, "-ivp_order", 4, "-summary", out, "-quiet", check=0)
        tips[dt] = np.array(json.loads(out.read_text())["tip_final"])
    e = [np.linalg.norm(tips[dt] - tips[0.00125]) for dt in (0.01, 0.005, 0.0025)]
    slopes = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    assert np.all(np.abs(slopes - 4) < 0.5), slopes


def test_order_4_integrator_restores_bit_for_bit():
    # a checkpoint of the three levels, restored into a new integrator, continues exactly
    from fila_petsc.integrate.richardson import ExtrapolatedIntegrator
    p = FilamentParams(f=40.0)
    fil, tau = Filament(p), relaxation_time(p)
    q0 = fil.perturb(fil.upright(), 1e-2 * np.random.default_rng(2).standard_normal(fil.ndof))
    straight = ExtrapolatedIntegrator(fil, 0.01 * tau, 4)
    straight.start(q0)
    for _ in range(6):
        straight.step()
    half = ExtrapolatedIntegrator(fil, 0.01 * tau, 4)
    half.start(q0)
    for _ in range(3):
        half.step()
    resumed = ExtrapolatedIntegrator(fil, 0.01 * tau, 4)
    resumed.restore(half.state())
    for _ in range(3):
        resumed.step()
    assert np.array_equal(resumed.q, straight.q) and resumed.n == straight.n == 6 and resumed.t == straight.t
