"""Phase-map refinement (attractors/refine.py) on labels known in closed form: every grid edge that a
boundary crosses is bisected down to the finest spacing, and far fewer points are computed than the
uniform grid of that spacing has."""
import itertools

import numpy as np

from fila_petsc.attractors import refine


def refine_with(label_of, shape, depth):
    """Run the refinement on a grid of `shape` coarse points with the labelling function of lattice
    coordinates scaled to [0, 1]; returns {coords: label}."""
    scale = [(m - 1) * 2 ** depth for m in shape]
    at = lambda c: label_of(*(x / s for x, s in zip(c, scale)))
    labels = {c: at(c) for c in itertools.product(*(range(0, s + 1, 2 ** depth) for s in scale))}
    for level in range(1, depth + 1):
        while True:
            todo = refine.new_points(labels, level, depth)
            if not todo:
                break
            labels.update({c: at(c) for c in todo})
    return labels


def crossed_edges_resolved(labels, label_of_fine, scale):
    """How many edges of the finest lattice (spacing 1) join points the exact labels tell apart and
    lack a computed end: 0 when the boundary is bracketed to the finest spacing everywhere."""
    missing = 0
    for c in itertools.product(*(range(s + 1) for s in scale)):
        for axis in range(len(c)):
            d = list(c)
            d[axis] += 1
            d = tuple(d)
            if d[axis] > scale[axis]:
                continue
            if label_of_fine(c) != label_of_fine(d) and not (c in labels and d in labels):
                missing += 1
    return missing


def test_a_circle_is_resolved_to_the_finest_spacing_with_few_points():
    inside = lambda x, y: "A" if (x - 0.45) ** 2 + (y - 0.5) ** 2 < 0.3 ** 2 else "B"
    shape, depth = (7, 13), 3
    labels = refine_with(inside, shape, depth)
    scale = [(m - 1) * 2 ** depth for m in shape]
    exact = lambda c: inside(*(x / s for x, s in zip(c, scale)))
    assert all(labels[c] == exact(c) for c in labels)
    assert crossed_edges_resolved(labels, exact, scale) == 0
    uniform = refine.uniform_count(shape, depth)
    assert uniform == 49 * 97 and len(labels) < uniform / 5, len(labels)


def test_a_window_that_one_cell_hides_is_not_seen_and_a_1d_boundary_is_bisected():
    window = lambda x: "W" if 0.51 < x < 0.52 else "S"        # inside one coarse cell of 11 points
    labels = refine_with(window, (11,), 4)
    assert set(labels.values()) == {"S"} and len(labels) == 11
    step = lambda x: "S" if x < 0.3527 else "W"
    labels = refine_with(step, (13,), 3)
    lo = max(c for (c,), label in labels.items() if label == "S")
    hi = min(c for (c,), label in labels.items() if label == "W")
    assert hi - lo == 1 and lo / 96 < 0.3527 < hi / 96
    assert len(labels) == 13 + 3                              # one bisection per level


def test_a_boundary_entering_an_unrefined_neighbour_through_a_face_point_is_followed():
    # two cells side by side, x in [0, 2], y in [0, 1]: the left one is mixed at its corners, the right
    # one's corners all agree, but a tongue of "A" crosses their shared edge at its midpoint and ends
    # inside the right cell at x = 1.4: only that face point shows it
    tongue = lambda u, y: "A" if (2 * u < 1.4 and 0.3 < y < 0.7) or (2 * u < 0.2 and y > 0.8) else "B"
    labels = refine_with(tongue, (3, 2), 1)
    assert labels[(2, 1)] == "A" and labels[(3, 1)] == "B"        # the tongue's end bracketed in the right cell
    assert crossed_edges_resolved(labels, lambda c: tongue(c[0] / 4, c[1] / 2), [4, 2]) == 0


def test_levels_values_and_failed_points():
    assert refine.point_level((8, 16), 3) == 0 and refine.point_level((4, 8), 3) == 1
    assert refine.point_level((1, 8), 3) == 3
    values = [0.0, 25.0, 50.0]
    assert refine.axis_value(values, 8, 3) == 25.0 and refine.axis_value(values, 12, 3) == 37.5
    assert refine.axis_value(values, 3, 2) == 18.75
    labels = {(0,): "S", (4,): "S", (8,): "S"}
    assert refine.new_points(labels, 1, 2) == []
    labels[(4,)] = "failed"                                      # where the integrator fails is bounded too
    assert refine.new_points(labels, 1, 2) == [(2,), (6,)]
    assert np.isclose(refine.uniform_count((7, 13), 2), 25 * 49)
