"""Order 4 from the BDF2 map by Richardson extrapolation over three step sizes.

With fixed steps the BDF2 map's error has an expansion in the step, e(h) = a h^2 + b h^3 + O(h^4) (the
backward-Euler start included; measured on whirling over a period: the differences fall 4-fold per
halving, then 10-fold once h^2 is removed, then 15-fold once h^3 is), so the maps with n, 2n and 4n
steps combine, with the weights (1, -12, 32)/21, to an O(h^4) map that is as smooth in its start as
each of them. The combination is taken in the chart at the finest map, Phi = Phi_4n (+) s with
s = sum_k c_k (Phi_k (-) Phi_4n) over the two coarser maps: the chart's curvature adds O(h^4) only.
It costs 7n steps; ORDERS[2] is the plain map."""
import numpy as np

from .bdf2 import BDF2Integrator, flow_map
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

    def apply(self, dw0, ddt=0.0):
        dy = [f.apply(dw0, ddt / k) for k, f in self.levels]
        if len(dy) == 1:
            return dy[0]
        ds = np.zeros(self.fil.ndof)
        for c, rk, dyk in zip(self.weights, self.r, dy[:-1]):
            ds += c * difference_tangent(self.fil, rk, dyk, dy[-1])
        return perturb_tangent(self.fil, self.s, ds, dy[-1])


class ExtrapolatedIntegrator:
    """The BDF2Integrator's interface at the given order: the levels integrate side by side with dt/k (k
    steps each per step of dt) and the state after each step is their combination. The extrapolation is
    global, over the whole trajectory, as for the map: each level is a fixed-step BDF2 run from the same
    start, forced alike. `lte` is the size of the combination's correction to the finest level (rad), an
    estimate of that level's error, not of the extrapolated state's."""

    def __init__(self, fil, dt, order, **solver):
        self.fil, self.order, self.dt = fil, order, float(dt)
        self.levels = [(k, BDF2Integrator(fil, dt / k, **solver)) for k, _ in ORDERS[order]]

    def start(self, q0, t0=0.0):
        for _, integ in self.levels:
            integ.start(q0, t0)
        self.n, self.lte, self.lte_max, self.lte_sum = 0, 0.0, 0.0, 0.0
        self._combine()

    def _combine(self):
        self.q, _, s = combine(self.fil, [integ.q for _, integ in self.levels], self.order)
        self.Y = self.fil.positions(self.q)
        return float(np.max(np.abs(s))) if len(s) else 0.0

    @property
    def t(self):
        return self.levels[0][1].t

    @property
    def iters(self):
        return self.levels[-1][1].iters

    @property
    def total_iters(self):
        return sum(integ.total_iters for _, integ in self.levels)

    @property
    def jacobians(self):
        return sum(integ.jacobians for _, integ in self.levels)

    def step(self, extra_force=None):
        for k, integ in self.levels:
            for _ in range(k):
                integ.step(extra_force)
        self.n += 1
        self.lte = self._combine()
        self.lte_max = max(self.lte_max, self.lte)
        self.lte_sum += self.lte
        return self.q

    def state(self):
        """Every level's state (prefixed level<k>_) and the step count: restoring it continues bit for bit."""
        out = {"n": self.n, "t": self.t, "lte_max": self.lte_max, "lte_sum": self.lte_sum}
        for k, integ in self.levels:
            out.update({f"level{k}_{key}": value for key, value in integ.state().items()})
        return out

    def restore(self, state):
        for k, integ in self.levels:
            prefix = f"level{k}_"
            integ.restore({key[len(prefix):]: value for key, value in state.items() if key.startswith(prefix)})
        self.n, self.lte_max, self.lte_sum = int(state["n"]), float(state["lte_max"]), float(state["lte_sum"])
        self.lte = 0.0
        self._combine()
