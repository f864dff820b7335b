"""The state classifier: synthetic tip paths with known answers, and real runs of known states."""
import numpy as np
import pytest

from fila_petsc.attractors.classify import classify
from fila_petsc.attractors.settle import SettleSettings, agree, settle
from fila_petsc.integrate.forcing import perturbation_forces
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time

L = 44.0
T = 0.4
t = np.arange(0.0, 10.0, 0.002)
w = 2 * np.pi / T
ONE = np.ones_like(t)


def path(x, y, z):
    return np.column_stack([x * ONE, y * ONE, z * ONE])


SYNTHETIC = {
    "steady": (path(1.0, 0.0, 40.0), "steady"),
    "circle": (path(12 * np.cos(w * t), 12 * np.sin(w * t), 39.0), "whirling"),
    "tilted ellipse": (path(5 + 12 * np.cos(w * t), 6 * np.sin(w * t + 0.5), 39 + 0.5 * np.cos(2 * w * t)), "whirling"),
    "x line": (path(5 + 12 * np.sin(w * t), 0.1 * np.sin(2 * w * t), 38 + np.cos(2 * w * t)), "in-plane beating"),
    "y line": (path(0.1 * np.sin(2 * w * t), 12 * np.sin(w * t), 38 + np.cos(2 * w * t)), "off-plane beating"),
    "symmetric 8 on one side": (path(20 + 4 * np.sin(2 * w * t), 12 * np.sin(w * t), 30 + np.cos(2 * w * t)), "P1"),
    "lopsided 8": (path(20 + 4 * np.sin(2 * w * t) + 1.5 * np.cos(w * t), 12 * np.sin(w * t), 30.0), "P2"),
    "modulated whirl": (path((12 + 3 * np.cos(w * t / np.sqrt(19))) * np.cos(w * t),
                             0.7 * (12 + 3 * np.cos(w * t / np.sqrt(19))) * np.sin(w * t), 39.0), "quasi-periodic"),
    "random walk": (path(np.cumsum(np.random.default_rng(1).standard_normal(len(t))),
                         np.cumsum(np.random.default_rng(2).standard_normal(len(t))), 30.0), "other"),
}


@pytest.mark.parametrize("name", SYNTHETIC)
def test_synthetic_paths(name):
    X, expected = SYNTHETIC[name]
    c = classify(t, X, L)
    assert c.label == expected, (c.label, c.features)
    assert c.confidence >= 0.4
    if expected in ("whirling", "in-plane beating", "off-plane beating", "P1", "P2"):
        assert c.periods[0] == pytest.approx(T, rel=1e-3)
    if expected == "quasi-periodic":                 # the carrier and the modulation period
        assert c.periods[0] == pytest.approx(T, rel=1e-2)
        assert c.periods[1] == pytest.approx(T * np.sqrt(19), rel=3e-2)


def test_period_is_the_fundamental_not_a_multiple():
    X = path(20 + 4 * np.sin(2 * w * t), 12 * np.sin(w * t), 30.0)
    coarse = slice(None, None, 25)                   # 8 samples per period: recurrence alone finds 2T or more
    c = classify(t[coarse], X[coarse], L)
    assert c.periods[0] == pytest.approx(T, rel=1e-3)


def test_decaying_oscillation_is_steady_only_once_decayed():
    X = path(2 * np.exp(-t) * np.cos(w * t), 0.0, 40.0)
    assert classify(t[t < 2], X[t < 2], L).label != "steady"
    assert classify(t[t > 8], X[t > 8], L).label == "steady"


# Real runs of known states (the paper, docs/reproduction.md): (kappa0, beta, f) -> label, from the upright state.
KNOWN = [((0.0, 1.0, 40.0), "whirling"), ((3 * np.pi / 4, 2.0, 40.0), "in-plane beating"),
         ((3 * np.pi / 4, 1.0, 200.0), "P1"), ((0.0, 1.2, 46.0), "whirling"), ((0.0, 1.0, 30.0), "steady")]


@pytest.mark.slow
@pytest.mark.parametrize("params,expected", KNOWN, ids=[k for _, k in KNOWN])
def test_real_runs_of_known_states(params, expected):
    kappa0, beta, f = params
    p = FilamentParams(kappa0=kappa0, beta=beta, f=f)
    fil, tau = Filament(p), relaxation_time(p)
    s = SettleSettings(t_min=10.0, t_max=30.0)
    c, info, frames = settle(fil, tau, fil.upright(), s, perturbation_forces(p, 1, 0.1), 0.01)
    assert info["settled"], (c.label, c.features)
    assert c.label == expected and c.confidence >= 0.5, (c.label, c.confidence, c.features)
    tip = np.array([fr[2] for fr in frames])
    if expected == "whirling" and beta == 1.0:       # rigid rotation: the tip on a circle about z
        r = np.hypot(tip[:, 0], tip[:, 1])
        assert np.ptp(r) < 1e-3 * r.mean() and c.features["ellipticity"] < 1e-2
    if beta > 1.0 and expected == "whirling":        # elliptical, major axis along x
        assert c.features["ellipticity"] > 0.1 and abs(np.cos(np.radians(c.features["axis_angle"]))) > 0.9
    if expected == "in-plane beating":
        assert np.abs(tip[:, 1]).max() < 1e-6 * L    # beta = 2 keeps it in the (x, z) plane


def test_planar_beating_in_any_plane_without_a_preferred_plane():
    s = 12 * np.sin(w * t)
    X = path(s * np.cos(0.8), s * np.sin(0.8), 38 + np.cos(2 * w * t))      # beating in a plane at 46 degrees
    assert classify(t, X, L).confidence < 0.1                              # in- or off-plane: undecided
    c = classify(t, X, L, symmetry="axisymmetric")
    assert c.label == "in-plane beating" and c.confidence > 0.9


def test_the_asymmetric_beating_born_from_P1s_symmetry_breaking_is_P2():
    # a real orbit (kappa0 = 5pi/8, f = 305.9): its 8 lies along x and encloses nearly half a whirl's area,
    # which the rules for a straight filament take for whirling or in-plane beating
    import json
    import os
    from conftest import DATA
    with open(os.path.join(DATA, "p2_kappa0_5pi8_tip.json")) as fh:
        d = json.load(fh)
    tip = np.array(d["tip"] * 5)
    times = np.arange(len(tip)) * d["T"] / 100
    c = classify(times, tip, L, symmetry="none")
    assert c.label == "P2" and c.confidence >= 0.5, (c.label, c.features)
    assert c.periods[0] == pytest.approx(d["T"], rel=1e-3)
    assert classify(times, tip, L, symmetry="mirror").label != "P2"
    # P1 there, mirror-symmetric with a figure 8 too: still P1
    p1 = np.array(d["p1_tip"] * 5)
    assert classify(np.arange(len(p1)) * d["p1_T"] / 100, p1, L, symmetry="none").label == "P1"
    circle = path(12 * np.cos(w * t), 6 * np.sin(w * t), 39.0)          # a tilted whirl does not cross itself
    assert classify(t, circle, L, symmetry="none").label == "whirling"


def test_beating_across_a_curved_rest_plane_is_P1():
    X = path(-1.0 + 0.1 * np.sin(2 * w * t), 12 * np.sin(w * t), 38 + np.cos(2 * w * t))   # 0.023 L to one side
    assert classify(t, X, L, symmetry="mirror").label == "off-plane beating"
    assert classify(t, X, L, symmetry="none").label == "P1"


def test_a_slow_spiral_onto_a_whirl_does_not_settle_as_an_orbit_of_three_turns():
    """A whirl (radius 20 a, 10 turns / tau) with a side band at 2/3 of its frequency (a modulation of 120
    deg a turn; at (pi/4, 1, 126.3) the classifier read such a spiral onto the tilted whirl as an orbit of
    three turns, then two, then eight) returns after three turns, not after one (8 % of the spread):
    classified, as there, as P2 with a period of three turns, 0.3 tau, whose best return at a fraction of
    it is one turn. Decaying at 0.03 / tau, that return closes by 6 % between windows 2 tau apart, and two
    such windows do not settle; undamped (a true orbit of three turns) they do."""
    def windows(decay):
        out = []
        for t0 in (0.0, 2.0):
            t = np.arange(t0, t0 + 4.0 + 1e-9, 2e-3)
            side = 2.0 * np.exp(-decay * t)
            x = 20 * np.cos(2 * np.pi * 10 * t) + side * np.cos(2 * np.pi * 20 / 3 * t)
            y = 20 * np.sin(2 * np.pi * 10 * t) + side * np.sin(2 * np.pi * 20 / 3 * t)
            out.append(classify(t, np.column_stack([x, y, 30 + 0 * t]), 44.0, symmetry="none"))
        return out
    a, b = windows(0.03)
    assert a.label == b.label == "P2" and abs(a.periods[0] - 0.3) < 1e-3     # self-crossing, asymmetric
    assert a.features["subperiod_turns"] == 3 and 0.05 < a.features["subperiod_error"] < 0.15
    assert 0.92 < b.features["subperiod_error"] / a.features["subperiod_error"] < 0.96
    s = SettleSettings()
    assert not agree(a, b, s)
    assert agree(*windows(0.0), s)
