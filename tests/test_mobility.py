"""Grand mobility against the reference data, closed forms, and its own structure."""
import json
import os

import numpy as np
import pytest

import fila_petsc
from fila_petsc.model import mobility_ref
from conftest import DATA

REF = json.load(open(os.path.join(DATA, "rpy_wall_reference.json")))
IMPLS = [fila_petsc.grand_mobility, mobility_ref.grand_mobility]


@pytest.mark.parametrize("impl", IMPLS, ids=["compiled", "reference"])
@pytest.mark.parametrize("case", ["pair_nonoverlapping", "pair_overlapping_as_requested",
                                  "pair_overlapping_scaled_eta0.7_a2"])
def test_reference_pairs(impl, case):
    c = REF[case]
    M = impl(c["positions"], a=c["a"], eta=c["eta"], model="rpy-wall")
    R = np.array(c["M_12x12"])
    assert np.max(np.abs(M - R)) <= 1e-14 * np.max(np.abs(R))


@pytest.mark.parametrize("impl", IMPLS, ids=["compiled", "reference"])
def test_self_mobility_against_height(impl):
    s = REF["self_mobility_vs_height"]
    x, y = s["x_y_used"]
    for e in s["entries"]:
        M = impl([[x, y, e["h"]]], a=s["a"], eta=s["eta"])
        assert np.allclose(M, np.array(e["M6x6_[U;W]x[F;T]"]), rtol=1e-13, atol=1e-16)
        # and the closed forms quoted with the data (Swan & Brady self terms)
        h = e["h"]
        assert M[0, 0] == pytest.approx((1 - 9 / (16 * h) + 1 / (8 * h**3) - 1 / (16 * h**5)) / (6 * np.pi))
        assert M[2, 2] == pytest.approx((1 - 9 / (8 * h) + 1 / (2 * h**3) - 1 / (8 * h**5)) / (6 * np.pi))
        assert M[3, 3] == pytest.approx((1 - 5 / (16 * h**3)) / (8 * np.pi))
        assert M[5, 5] == pytest.approx((1 - 1 / (8 * h**3)) / (8 * np.pi))
        assert M[4, 0] == pytest.approx(1 / (64 * np.pi * h**4))     # W_y = +F_x c: rolling sense


def random_chain(rng, n, overlap_ok=False):
    """Random walk of spheres above the wall, steps of 2.2 a (or 1.5 a for overlapping)."""
    step = 1.5 if overlap_ok else 2.2
    x = [np.array([0.0, 0.0, 1.6])]
    while len(x) < n:
        d = rng.standard_normal(3)
        c = x[-1] + step * d / np.linalg.norm(d)
        if c[2] > 1.2 and all(np.linalg.norm(c - p) >= (1.4 if overlap_ok else 2.05) for p in x):
            x.append(c)
    return np.array(x)


@pytest.mark.parametrize("model", mobility_ref.MODELS)
def test_symmetric_positive_definite(model):
    rng = np.random.default_rng(3)
    for _ in range(5):
        M = fila_petsc.grand_mobility(random_chain(rng, 12), model=model)
        assert np.max(np.abs(M - M.T)) <= 1e-15 * np.max(np.abs(M))
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("model", mobility_ref.MODELS)
def test_compiled_equals_reference(model):
    rng = np.random.default_rng(4)
    for overlap in (False, True):
        x = random_chain(rng, 15, overlap_ok=overlap)
        A = fila_petsc.grand_mobility(x, a=1.3 if not overlap else 1.0, eta=0.8, model=model)
        B = mobility_ref.grand_mobility(x, a=1.3 if not overlap else 1.0, eta=0.8, model=model)
        assert np.max(np.abs(A - B)) <= 1e-14 * np.max(np.abs(B))


def test_wall_correction_vanishes_far_from_wall():
    x = np.array([[0.0, 0.0, 1e9], [3.0, 1.0, 1e9 + 2.0]])   # corrections ~ a/h
    assert np.allclose(fila_petsc.grand_mobility(x), fila_petsc.grand_mobility(x, model="rpy"),
                       rtol=0, atol=1e-10)


def test_bad_input():
    with pytest.raises(ValueError, match="allowed"):
        fila_petsc.grand_mobility([[0, 0, 2.0]], model="stokeslet")
    with pytest.raises(ValueError, match="> 0"):
        fila_petsc.grand_mobility([[0, 0, 2.0]], a=0.0)
