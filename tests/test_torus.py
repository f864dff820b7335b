"""The torus analysis on signals whose frequencies are known: a modulated whirl (two incommensurate
frequencies) and a periodic orbit whose modulation is rational (a long period, not a torus)."""
import numpy as np
import pytest

from fila_petsc.attractors.torus import rotation_sense, section_spacing, tip_section, torus_frequencies


def modulated_whirl(t, f1, fm, sense=1.0):
    """A whirl of frequency f1 whose radius and height are modulated with frequency fm."""
    r = 20 + 3 * np.cos(2 * np.pi * fm * t)
    z = 30 + 2 * np.sin(2 * np.pi * fm * t)
    phase = 2 * np.pi * f1 * t
    return np.column_stack([r * np.cos(phase), sense * r * np.sin(phase), z])


def test_the_two_frequencies_of_a_modulated_whirl():
    t = np.arange(0, 40, 2e-3)
    f1, fm = 11.0, 11.0 / (1 + np.sqrt(5)) * 0.7           # ratio irrational
    res = torus_frequencies(t, modulated_whirl(t, f1, fm))
    assert res["f1"] == pytest.approx(f1, abs=1e-3) and res["fm"] == pytest.approx(fm, abs=1e-3)
    assert 0.99 < res["explained"] <= 1.0
    orders = {(line["n1"], line["n2"]) for line in res["lines"] if line["share"] > 1e-3}
    assert {(1, 0), (1, 1), (1, -1)} <= orders and (0, 1) in orders   # side bands and the height's line
    # the section fills a closed curve: small angular gaps, a hundred distinct points and more
    _, r, z, axes = tip_section(t, modulated_whirl(t, f1, fm))
    gap, distinct = section_spacing(r, z)
    assert axes == ("radius", "height") and len(r) == pytest.approx(40 * f1, abs=2) and gap < 0.1 and distinct > 100


def test_a_rational_modulation_is_periodic_and_the_section_says_so():
    t = np.arange(0, 40, 2e-3)
    _, r, z, _ = tip_section(t, modulated_whirl(t, 11.0, 11.0 * 2 / 7))
    gap, distinct = section_spacing(r, z)
    assert distinct == 7 and gap > 0.5                        # 7 points repeated
    assert rotation_sense(t, modulated_whirl(t, 11.0, 3.0, sense=-1.0)) == 0.0
    assert len(tip_section(t, modulated_whirl(t, 11.0, 3.0, sense=-1.0))[0]) == pytest.approx(440, abs=2)


def test_one_frequency_is_no_torus():
    t = np.arange(0, 20, 2e-3)
    assert torus_frequencies(t, modulated_whirl(t, 11.0, 0.0)) is None


def test_a_modulated_beating_is_cut_where_y_rises_through_its_mean():
    """A beating to one side (x > 0) whose amplitude and height are modulated: cut once a beat."""
    t = np.arange(0, 40, 2e-3)
    f1, fm = 8.0, 8.0 * 0.1766
    mod = 1 + 0.2 * np.cos(2 * np.pi * fm * t)
    tip = np.column_stack([25 + 2 * np.cos(2 * np.pi * fm * t) + np.cos(4 * np.pi * f1 * t),
                           8 * mod * np.sin(2 * np.pi * f1 * t), 30 + np.sin(2 * np.pi * fm * t)])
    ts, x, z, axes = tip_section(t, tip)
    assert axes == ("x", "z") and len(ts) == pytest.approx(40 * f1, abs=2)
    assert section_spacing(x, z)[1] > 50
    res = torus_frequencies(t, tip)
    assert res["f1"] == pytest.approx(f1, abs=1e-3) and res["fm"] == pytest.approx(fm, abs=1e-3)
