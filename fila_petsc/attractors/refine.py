"""Where a phase map needs more points: the cells of a grid whose computed points disagree.

Points live on an integer lattice, one coordinate per swept axis: a coarse grid point (i, j, ...) sits
at (i, j, ...) * 2^depth, so that the points of every refinement level up to `depth` have integer
coordinates, and a point keeps its place (and its file) when a later run refines deeper. Level l adds
the points of spacing 2^(depth-l). A cell of level l is a box of side s = 2^(depth-l+1) whose 2^d
corners are computed; it is mixed when the computed points in it (corners, and points that a
neighbour's refinement put on its faces) carry more than one label. Refining a mixed cell computes
every lattice point of c + {0, s/2, s}^d it lacks: the midpoints of its edges (bisection along the
grid's lines), of its faces and its centre (across the cell). Within a level this is repeated until no
cell of side s is mixed, so a boundary that enters an unrefined neighbour through a new face point is
followed there too. A window that lies inside one cell whose points all agree is not seen.
"""
import itertools


def mixed_cells(labels, side):
    """Lower corners of the cells of `side` (lattice units) whose corners are all in `labels`
    ({coords: label}) and whose points there, on the lattice of spacing side/2, carry more than
    one label ("failed" is one: where the integrator gives up is a boundary worth seeing too)."""
    if not labels:
        return []
    d = len(next(iter(labels)))
    corners = list(itertools.product((0, side), repeat=d))
    box = list(itertools.product((0, side // 2, side), repeat=d))
    out = []
    for c in sorted(labels):
        if any(x % side for x in c):
            continue
        if not all(tuple(a + b for a, b in zip(c, o)) in labels for o in corners):
            continue
        seen = {labels.get(tuple(a + b for a, b in zip(c, o))) for o in box}
        if len(seen - {None}) > 1:
            out.append(c)
    return out


def cell_points(corner, side):
    """Every lattice point of corner + {0, side/2, side}^d."""
    return [tuple(a + b for a, b in zip(corner, o)) for o in itertools.product((0, side // 2, side), repeat=len(corner))]


def new_points(labels, level, depth):
    """The points level `level` (1..depth) still needs given the computed ones (`labels`): those of
    the mixed cells of side 2^(depth-level+1) that are not in `labels`, in lattice order."""
    side = 2 ** (depth - level + 1)
    need = {p for c in mixed_cells(labels, side) for p in cell_points(c, side)}
    return sorted(need - set(labels))


def point_level(coords, depth):
    """The level that first has this point (0: the coarse grid)."""
    level = 0
    while any(x % 2 ** (depth - level) for x in coords):
        level += 1
    return level


def axis_value(values, c, depth):
    """The parameter at lattice coordinate c of an axis whose coarse values are `values`: linear
    between neighbouring coarse values (exactly the coarse value on the coarse grid)."""
    i, r = divmod(c, 2 ** depth)
    if r == 0:
        return values[i]
    return values[i] + (r / 2 ** depth) * (values[i + 1] - values[i])


def uniform_count(shape, depth):
    """Points of the uniform grid with the finest spacing of `depth` levels over a coarse grid of `shape`."""
    n = 1
    for m in shape:
        n *= (m - 1) * 2 ** depth + 1
    return n
