"""The multipliers' error estimates of `fila orbit -accuracy`: each multiplier followed between levels by
its vector within its symmetry block, estimated from its own differences, and never below the round-off
of the products of its block."""
import numpy as np

from fila_petsc.states.resolution import MULTIPLIER_ROUNDOFF, match_multipliers, multiplier_estimates, roundoff_floors
from fila_petsc.spectra.floquet import symmetry_blocks


def unit(n, k, tilt=0.0, other=None):
    v = np.zeros(n, dtype=complex)
    v[k] = 1.0
    if other is not None:
        v[other] = tilt
    return v / np.linalg.norm(v)


def spectrum(values, vectors, blocks):
    return np.array(values, dtype=complex), np.array(vectors).T, np.array(blocks)


def test_multipliers_that_pass_each_other_are_matched_by_their_vectors():
    # two multipliers 0.50 and 0.52 that move by +0.015 and -0.01: the nearest in value would pair each
    # with the other's coarse value (changes 0.005 and 0.0); their vectors pair them right
    coarse = spectrum([0.52, 0.50], [unit(6, 0), unit(6, 3)], ["whole"] * 2)
    fine = spectrum([0.515, 0.51], [unit(6, 3, 0.01, 1), unit(6, 0, 0.01, 2)], ["whole"] * 2)
    assert list(match_multipliers(fine, coarse)) == [1, 0]
    errors, _ = multiplier_estimates([coarse, fine], order=5, segments=1)
    assert np.allclose(errors, [0.015, 0.01])


def test_a_multiplier_converging_at_the_order_gets_its_richardson_estimate():
    # mu(n) = mu* + C n^-5 at n = 100, 200, 400: the estimate of the finest is its error, each multiplier
    # on its own (the second converges at another rate, and with a complex pair beside it)
    n = np.array([100, 200, 400])
    big = 3.2e9 * (1 + 5e3 * n ** -5.0)
    pair = (0.3 + 0.4j) + 2e3 * n ** -5.0
    levels = [spectrum([big[i], pair[i], np.conj(pair[i])], [unit(9, 0), unit(9, 4, 0.5j, 5), unit(9, 4, -0.5j, 5)],
                       ["whole"] * 3) for i in range(3)]
    errors, floors = multiplier_estimates(levels, order=5, segments=1)
    true = np.array([3.2e9 * 5e3, 2e3, 2e3]) * 400 ** -5.0
    assert np.allclose(errors[:1], true[:1], rtol=1e-6)
    # the pair's true error (6e-10) is below its floor: 2e-14 of the block's largest, 3.2e9
    assert np.allclose(floors, MULTIPLIER_ROUNDOFF * 3.2e9) and np.allclose(errors[1:], floors[1:])


def test_round_off_is_that_of_each_symmetry_block():
    # a planar orbit of the 3D model: the in-plane block (rotations about y, every third component) keeps
    # its own round-off floor beside an off-plane multiplier of 3.2e9; the multiplier of modulus 1e-6 at
    # the off-plane block's floor is estimated at the floor, not refined for
    n = 9
    blocks = symmetry_blocks(np.array([unit(n, 0), unit(n, 1), unit(n, 4), unit(n, 2)]).T, three_d=True)
    assert list(blocks) == ["off_plane", "in_plane", "in_plane", "off_plane"]
    assert list(symmetry_blocks(np.array([unit(n, 0, 0.1, 1), unit(n, 4)]).T, three_d=True)) == ["whole"] * 2
    vectors = [unit(n, 0), unit(n, 1), unit(n, 4), unit(n, 2)]
    coarse = spectrum([3.2e9 + 6e3, 1.0 - 1e-9, 0.154 + 1e-10, 2e-6], vectors, blocks)
    fine = spectrum([3.2e9, 1.0, 0.154, -1e-6], vectors, blocks)
    errors, floors = multiplier_estimates([coarse, fine], order=5, segments=1)
    assert np.allclose(floors, MULTIPLIER_ROUNDOFF * np.array([3.2e9, 1.0, 1.0, 3.2e9]), rtol=1e-6)
    assert np.allclose(errors, [6e3, 1e-9, 1e-10, MULTIPLIER_ROUNDOFF * 3.2e9], rtol=1e-6)


def test_a_multiplier_whose_block_has_no_coarse_counterpart_has_no_estimate():
    coarse = spectrum([0.5], [unit(3, 1)], ["in_plane"])
    fine = spectrum([0.5, 0.4], [unit(3, 1), unit(3, 0)], ["in_plane", "off_plane"])
    errors, _ = multiplier_estimates([coarse, fine], order=5, segments=1)
    assert errors[0] < 1e-12 and np.isinf(errors[1])


def test_in_segments_the_floor_is_that_of_the_roots():
    # M = 8 segments of a block growing 3.2e9-fold: each segment's products carry 3.2e9^(1/8) ~ 15.3, and a
    # multiplier of modulus 1 is known to 8 x 15.3 x the round-off, far below single shooting's floor
    mu, blocks = np.array([3.2e9, 1.0]), np.array(["whole", "whole"])
    floors = roundoff_floors(mu, blocks, 8)
    assert np.isclose(floors[1], MULTIPLIER_ROUNDOFF * 8 * 3.2e9 ** 0.125)
    assert np.isclose(floors[0], MULTIPLIER_ROUNDOFF * 8 * 3.2e9) and np.allclose(roundoff_floors(mu, blocks, 1),
                                                                                   MULTIPLIER_ROUNDOFF * 3.2e9)
