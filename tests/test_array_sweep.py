"""Which locked state an array's IVP reaches (attractors/array_state.py, drivers/sweep.py with a layout)
and `fila sweep -array_*`: the names of exact lags, the classification of shifted copies of one
filament's whirl, a co-rotating pair reaching the locking its Floquet multipliers say is stable."""
import json

import h5py
import numpy as np
import pytest

import fila_petsc as fp
from fila_petsc.attractors.array_state import classify_array, lock_name
from fila_petsc.attractors.settle import SettleSettings
from fila_petsc.drivers.sweep import settle_point
from fila_petsc.model.array import ArrayLayout, turn
from fila_petsc.model.params import FilamentParams
from fila_petsc.states.guess import last_quarter_period

from conftest import run_fila

P = FilamentParams(N=10, f=40)      # whirling, L = 22 a
L = P.N * P.dL


def test_the_lags_of_a_wave_k_are_named_wave_k():
    """Lags k m / M exactly are wave k on a ring of 8, for every k (0: in phase); a pair half a period
    apart is anti-phase; lags off by less than the tolerance keep their name; a line's constant lead of
    k/M is its wave k too, and a lead that is not k/M on a ring, or lags that are not one lead, are
    locked."""
    for k in range(8):
        lags = np.mod(k * np.arange(8) / 8, 1.0)
        assert lock_name(lags, ring=True, tol=0.01) == ("in phase" if k == 0 else f"wave {k}")
        jittered = np.mod(lags + 0.004 * (-1.0) ** np.arange(8) * (np.arange(8) > 0), 1.0)
        assert lock_name(jittered, ring=True, tol=0.01) == lock_name(lags, ring=True, tol=0.01)
    assert lock_name([0.0, 0.5], ring=False, tol=0.01) == "anti-phase"
    assert lock_name([0.0, 0.998], ring=False, tol=0.01) == "in phase"
    assert lock_name([0.0, 0.2, 0.4], ring=False, tol=0.01) == "locked"
    assert lock_name([0.0, 0.2, 0.4], ring=True, tol=0.01) == "locked"
    assert lock_name([0.0, 1 / 3, 2 / 3], ring=False, tol=0.01) == "wave 1"
    assert lock_name([0.0, 0.5, 0.25], ring=True, tol=0.01) == "locked"


@pytest.fixture(scope="module")
def whirl_path():
    """One filament's whirling tip path, frames 0.005 tau apart, and its period [tau]."""
    trajectory = fp.ivp(P, t_final=12, init="upright", output_dt=0.005)
    late = trajectory.t >= 6.0
    t, tip = trajectory.t[late], trajectory.tip[late]
    return t, tip, last_quarter_period(t, tip)


def lab_tips(layout, own):
    return np.stack([np.append(layout.bases[m], 0.0) + own[:, m] @ turn(psi).T for m, psi in enumerate(layout.angles)],
                    axis=1)


def test_shifted_copies_of_one_whirl_on_a_ring_are_its_wave(whirl_path):
    """Three copies of one whirl on a ring, filament m ahead by m T/3 (to a frame), filament 2 reflected
    (the other sense): whirling, wave 1, with lags m/3 and filament 2 mirrored; copies one of which runs
    at another speed drift."""
    t, tip, period = whirl_path
    shift = int(round(period / 3 / 0.005))
    n = len(t) - 2 * shift
    own = np.stack([tip[:n], tip[shift:shift + n], tip[2 * shift:2 * shift + n] * [1.0, -1.0, 1.0]], axis=1)
    layout = ArrayLayout.ring(3, 20.0)
    c = classify_array(layout, t[:n], lab_tips(layout, own), L)
    assert c.label == "whirling, wave 1, mirrored 2" and c.locking == "wave 1"
    assert c.features["mirrored"] == [False, False, True]
    np.testing.assert_allclose(c.features["lags"], [0.0, 1 / 3, 2 / 3], atol=0.01)
    assert c.features["lag_drift"] < 0.005 and c.periods[0] == pytest.approx(period, rel=1e-3)
    # filament 1 3 % faster: its lead grows by 0.03 periods a period
    faster = np.stack([np.interp(t[0] + (t[:n] - t[0]) * 1.03, t, tip[:, i]) for i in range(3)], axis=-1)
    own[:, 1] = faster
    c = classify_array(layout, t[:n], lab_tips(layout, own), L)
    assert c.locking == "drifting" and c.label == "whirling, drifting, mirrored 2" and c.features["lag_drift"] > 0.02


def test_a_steady_array_has_no_locking():
    """Below the critical force the pair stays upright: steady, without lags."""
    layout = ArrayLayout.line(2, 44.0)
    point = settle_point(FilamentParams(N=10, f=20), SettleSettings(t_min=2, t_max=4, window=1, check=1),
                         layout=layout, dt_halvings=0)
    assert point.classification.label == "steady" and point.classification.locking is None
    assert point.summary["array_start"]["filament_label"] == "steady" and point.summary["array_start"]["lags"] is None


@pytest.mark.slow
def test_a_co_rotating_pair_from_random_lags_locks_in_phase():
    """Two whirlers 2L apart started 0.805 periods apart (seed 5, the same sense) lock in phase, the state
    whose relative-phase multiplier is 0.935 (docs/arrays.md), the anti-phase one being a saddle."""
    point = fp.settle(P, t_min=10, t_max=60, layout=ArrayLayout.line(2, 44.0), seed=5, dt_halvings=0)
    start = point.summary["array_start"]
    assert start["lags"][1] == pytest.approx(0.805, abs=1e-3) and start["mirrored"] == []
    c = point.classification
    assert point.summary["settled"] and c.label == "whirling, in phase", (c.label, c.features)
    assert abs(np.mod(c.features["lags"][1] + 0.5, 1.0) - 0.5) < 0.05


def test_cli_array_sweep_runs_its_starts_and_refuses_what_it_cannot_do(tmp_path):
    """fila sweep -array_* over the spacing with -sweep_starts 2: a point file per start, each holding
    its layout and seed, the map's spacing and seed columns, the summary's count of what each grid
    point's starts reached, the same labels from the stored windows classified again; a swept spacing
    of another layout, a spacing that is not > 0, array options without an array, and -sweep_refine
    with several starts refused before any work, naming the option."""
    out = tmp_path / "map.h5"
    args = ["sweep", "-fil_N", 10, "-fil_f", 20, "-array_layout", "line", "-sweep_starts", 2, "-sweep_t_min", 2,
            "-sweep_t_max", 4, "-sweep_window", 1, "-sweep_check", 1, "-quiet"]
    run_fila(*args, "-array_spacing", "22,44", "-o", out, "-summary", tmp_path / "map.json", check=0)
    assert json.load(open(tmp_path / "map.json"))["labels_by_point"] == [
        {"kappa0": 0.0, "beta": 1.0, "f": 20.0, "spacing": d, "labels": {"steady": 2}} for d in (22.0, 44.0)]
    with h5py.File(out, "r") as fh:
        assert [x.decode() for x in fh["label"][()]] == ["steady"] * 4
        assert list(fh["seed"][()]) == [1.0, 2.0, 1.0, 2.0] and list(fh["spacing"][()]) == [22.0, 22.0, 44.0, 44.0]
        assert fh.attrs["swept"] == '["spacing"]'
    for k, d in enumerate((22.0, 22.0, 44.0, 44.0)):
        with h5py.File(tmp_path / "map.h5.points" / f"p{k:05d}.h5", "r") as fh:
            assert fh["trajectory/tip"].shape[1:] == (2, 3) and np.ptp(fh["array/bases"][:, 0]) == d
    run_fila(*args, "-array_spacing", "22,44", "-o", out, "-sweep_reclassify", check=0)
    with h5py.File(out, "r") as fh:
        assert [x.decode() for x in fh["label"][()]] == ["steady"] * 4
    for extra, named in ((["-array_layout", "ring", "-array_spacing", "22,44"], "-array_spacing is used by -array_layout line or grid"),
                         (["-array_spacing", "0,22"], "-array_spacing 0,22: allowed values > 0"),
                         (["-array_spacing", "20,30", "-sweep_refine", 1], "-sweep_refine 1 with -sweep_starts 2")):
        r = run_fila(*args, *extra, "-o", tmp_path / "x.h5", check=2)
        assert named in r.stderr, r.stderr
    r = run_fila("sweep", "-fil_N", 10, "-fil_f", 20, "-sweep_start", "upright", "-o", tmp_path / "x.h5", check=2)
    assert "-sweep_start upright needs an array" in r.stderr
