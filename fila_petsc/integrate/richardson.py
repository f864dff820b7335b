"""Order 4 from the BDF2 map by Richardson extrapolation over three step sizes.

With fixed steps the BDF2 map's error has an expansion in the step, e(h) = a h^2 + b h^3 + O(h^4) (the
backward-Euler start included; measured on whirling over a period: the differences fall 4-fold per
halving, then 10-fold once h^2 is removed, then 15-fold once h^3 is), so the maps with n, 2n and 4n
steps combine, with the weights (1, -12, 32)/21, to an O(h^4) map that is as smooth in its start as
each of them. The combination is taken in the chart at the finest map, Phi = Phi_4n (+) s with
s = sum_k c_k (Phi_k (-) Phi_4n) over the two coarser maps: the chart's curvature adds O(h^4) only.
It costs 7n steps; ORDERS[2] is the plain map."""
import numpy as np

from .bdf2 import flow_map
from .tangent import RecordedFlow, difference_tangent, perturb_tangent

# order -> ((step multiple, weight), ...): the finest level last
ORDERS = {2: ((1, 1.0),), 4: ((1, 1 / 21), (2, -12 / 21), (4, 32 / 21))}


def combine(fil, ends, order):
    """The extrapolated state from the levels' end states (coarsest first), with the chart offsets
    r_k = end_k (-) end_finest of the coarser levels and s = sum_k c_k r_k."""
    finest = ends[-1]
    if len(ends) == 1:                      # order 2: the map itself
        return finest, [], np.zeros(fil.ndof)
    r = [fil.difference(e, finest) for e in ends[:-1]]
    s = np.zeros(fil.ndof)
    for (_, c), rk in zip(ORDERS[order][:-1], r):
        s += c * rk
    return fil.perturb(finest, s), r, s


def extrapolated_map(fil, q0, duration, steps, order, tol):
    """The time-`duration` map (code units) of the given order, `steps` steps at the coarsest level."""
    ends = [flow_map(fil, q0, duration, k * steps, tol=tol) for k, _ in ORDERS[order]]
    return combine(fil, ends, order)[0]


class ExtrapolatedFlow:
    """RecordedFlow of the given order: the levels' recorded flows from q0 with dt/k and k steps each
    (k the level's multiple); .q the extrapolated end, .apply(dw0, ddt) its derivative (lab rotations)."""

    def __init__(self, fil, q0, dt, steps, order, **solver):
        self.fil = fil
        self.weights = [c for _, c in ORDERS[order]]
        self.levels = [(k, RecordedFlow(fil, q0, dt / k, k * steps, **solver)) for k, _ in ORDERS[order]]
        self.q, self.r, self.s = combine(fil, [f.q for _, f in self.levels], order)

    @property
    def products(self):
        return sum(f.products for _, f in self.levels)

    def apply(self, dw0, ddt=0.0):
        dy = [f.apply(dw0, ddt / k) for k, f in self.levels]
        if len(dy) == 1:
            return dy[0]
        ds = np.zeros(self.fil.ndof)
        for c, rk, dyk in zip(self.weights, self.r, dy[:-1]):
            ds += c * difference_tangent(self.fil, rk, dyk, dy[-1])
        return perturb_tangent(self.fil, self.s, ds, dy[-1])
