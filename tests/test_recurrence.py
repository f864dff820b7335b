import numpy as np
import pytest

from fila_petsc.states.recurrence import estimate_period


def test_period_of_synthetic_signals():
    t = np.linspace(0, 10, 2001)
    X = np.stack([np.cos(2 * np.pi * t / 0.7), np.sin(2 * np.pi * t / 0.7)], 1)
    assert estimate_period(t, X) == pytest.approx(0.7, rel=1e-4)
    beat = np.stack([np.sin(2 * np.pi * t / 1.3) + 0.5 * np.sin(4 * np.pi * t / 1.3)], 1)
    assert estimate_period(t, beat) == pytest.approx(1.3, rel=1e-4)
    assert estimate_period(t, np.exp(-t)[:, None]) is None          # decays, never returns
