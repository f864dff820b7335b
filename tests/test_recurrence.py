import numpy as np
import pytest

from fila_petsc.states.guess import closest_return, first_return
from fila_petsc.states.recurrence import estimate_period


def test_period_of_synthetic_signals():
    t = np.linspace(0, 10, 2001)
    X = np.stack([np.cos(2 * np.pi * t / 0.7), np.sin(2 * np.pi * t / 0.7)], 1)
    assert estimate_period(t, X) == pytest.approx(0.7, rel=1e-4)
    beat = np.stack([np.sin(2 * np.pi * t / 1.3) + 0.5 * np.sin(4 * np.pi * t / 1.3)], 1)
    assert estimate_period(t, beat) == pytest.approx(1.3, rel=1e-4)
    assert estimate_period(t, np.exp(-t)[:, None]) is None          # decays, never returns


def test_first_return_after_a_start_on_a_signal_that_leaves():
    """A state leaving an unstable orbit (its deviation growing fivefold each period, as an edge state's
    neighbour does): looking back from the end finds no return; the first return after the start is the
    orbit's period."""
    t = np.linspace(0, 2.4, 2401)
    orbit = np.stack([np.cos(2 * np.pi * t / 0.3), np.sin(2 * np.pi * t / 0.3)], 1)
    leaving = orbit + 1e-4 * np.exp(t * np.log(5) / 0.3)[:, None] * np.array([1.0, 0.5])
    assert estimate_period(t, leaving) is None
    assert first_return(t, leaving) == pytest.approx(0.3, rel=1e-3)
    assert first_return(t, np.exp(-t)[:, None]) is None


def test_the_stretch_that_returns_most_closely_is_chosen():
    """Stretches of a trajectory starting at refinements: the one that stays on the orbit (a deviation
    growing from 1e-6) returns more closely than those starting 1e-2 off, and is the one chosen."""
    t = np.linspace(0, 3.0, 3001)
    orbit = np.stack([np.cos(2 * np.pi * t / 0.3), np.sin(2 * np.pi * t / 0.3)], 1)
    off = np.where((t >= 1.0) & (t < 2.0), 1e-6, 1e-2) * np.exp((t % 1.0) * np.log(5) / 0.3)
    start, T, closure = closest_return(t, orbit + off[:, None] * np.array([1.0, 0.5]), [0.0, 1.0, 2.0])
    assert start == 1.0 and T == pytest.approx(0.3, rel=1e-3) and closure < 1e-4
