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
