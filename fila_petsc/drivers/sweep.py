"""Which state an IVP settles into at one parameter point, in one call: the point of `fila sweep`.

    point = settle_point(FilamentParams(f=40), SettleSettings())
    point.classification.label, point.classification.periods, point.summary["dt"]

The IVP starts from the perturbed start (drivers/ivp.py) and runs until two consecutive windows agree on
its state (attractors/settle.py); a step that does not converge is retried from the start at half the
step, and a settled periodic or quasi-periodic state is continued at halved steps until two steps agree
on it (attractors/settle.check_time_step), so that a state of the fixed step is not taken for the
model's.

An array's point (`layout`, model/array.py) starts, with start="random", from one filament's settled
state replicated at random lags and senses (seeded): filament m at phi_m T along that state's flow,
phi_m uniform in [0, 1) (filament 0 at 0), and reflected (the other sense of whirling) with probability
1/2; a steady one filament's start gives every filament the perturbed start instead, as start="upright"
does always (each filament its own perturbation forces, as `fila ivp -array_*`). Its classification is
the filaments' state and their locking (attractors/array_state.py)."""
import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..attractors.classify import Classification
from ..attractors.settle import SettleSettings, check_time_step, settle
from ..integrate.bdf import StepFailure
from ..integrate.forcing import perturbation_forces
from ..io.hdf5 import versions
from ..model.array import FilamentArray
from ..model.filament import Filament
from ..model.tau import relaxation_time
from .ivp import initial_state
from .orbit import array_guess

ARRAY_STARTS = ("random", "upright")

__all__ = ["SettleSettings", "SettledPoint", "settle_point"]


@dataclass
class SettledPoint:
    """Where the IVP of one point went: its classification (label, confidence, periods in tau), the
    frames (t tau, q, tip, centres, curvature energy) of its last window, and `summary` (what a sweep's
    point file stores: the settling record, the time steps run and checked, retries, settings, units)."""
    params: object
    classification: Classification
    frames: list = field(repr=False)
    summary: dict = field(repr=False)


def settle_point(params, settings=SettleSettings(), init="upright", init_file="", seed=1, perturb=0.1,
                 perturb_time=0.01, dt_halvings=3, dt_tol=0.05, retries=2, stop=None, layout=None, start="random"):
    """The settled state of the model `params` from the start `init` (drivers/ivp.initial_state) with
    perturbation forces (seed, r.m.s. perturb in K_B/L^2 over perturb_time tau); retries times at half the
    step where a step fails (then labelled "failed" with the reasons); its time step checked over up to
    dt_halvings halvings (periods to dt_tol). With an ArrayLayout of M >= 2, the array's, from `start`
    (ARRAY_STARTS, as the module says). Returns a SettledPoint, or None when `stop()` said so."""
    stop = stop or (lambda: False)
    tau = relaxation_time(params)
    s = settings
    wall0 = time.perf_counter()
    array = layout is not None and layout.M > 1
    fil = FilamentArray(params, layout) if array else Filament(params)
    start_record = {}
    if array:
        q0, start_record = array_start(params, layout, settings, init, init_file, seed, perturb, perturb_time, start,
                                       stop)
        if q0 is None:
            return None
    else:
        q0 = initial_state(fil, init, init_file)
    forces = (perturbation_forces(params, seed, perturb, layout.M if array else None)
              if start_record.get("lags") is None else None)
    failures = []
    for _ in range(retries + 1):
        try:
            c, info, frames = settle(fil, tau, q0, s, forces, perturb_time, stop=stop)
            break
        except StepFailure as err:
            failures.append(f"dt = {s.dt:g} tau: {err}")
            s = dataclasses.replace(s, dt=s.dt / 2, sample_dt=max(s.sample_dt, s.dt / 2))
    else:
        c, info, frames = None, None, None
    if stop():
        return None
    checks = []
    if c is not None:
        checked = check_time_step(fil, tau, (c, info, frames), s, dt_halvings, dt_tol, stop=stop)
        if checked is None:
            return None
        c, info, frames, checks = checked
        s = dataclasses.replace(s, dt=checks[-1]["dt"])
    else:
        c = Classification("failed", 0.0, [], {"spread": float("nan")})
        info = {"t_end": 0.0, "settled": False, "steps": 0, "broyden_iterations": 0, "time_step_resolved": None}
        frames = [(0.0, q0, fil.tip(q0), fil.positions(q0), fil.curvature_energy(q0))]
    summary = {"command": "sweep", "classification": c.as_dict(), "tau": tau, "wall_s": time.perf_counter() - wall0,
               **info, "dt": s.dt, "time_step_checks": checks, "retries": failures,
               **({"array_start": start_record} if array else {}),
               "settings": dataclasses.asdict(s), "params": params.as_dict(), "versions": versions(),
               "units": {"t_end": "tau", "periods": "tau", "wall_s": "s", "spread": "L", "tau": "code time",
                         "dt": "tau (the finest step run)", "time_step_checks": "dt, periods and duration in tau",
                         **({"lags": "periods (filament m's lead on filament 0)", "lag_drift": "periods over the window"}
                            if array else {})}}
    return SettledPoint(params=params, classification=c, frames=frames, summary=summary)


def array_start(params, layout, settings, init, init_file, seed, perturb, perturb_time, start, stop):
    """(q0 (M, N, 4), record) of an array's point from `start` (the module): the record says how it
    started (the one filament's state, lags [periods] and reflected filaments, or None where every
    filament got the perturbed start); q0 None when `stop()` said so."""
    if start not in ARRAY_STARTS:
        raise ValueError(f"array start {start!r}: allowed {', '.join(ARRAY_STARTS)}")
    perturbed = initial_state(FilamentArray(params, layout), init, init_file)
    if start == "upright":
        return perturbed, {"start": start, "lags": None}
    one = settle_point(params, settings, init, init_file, seed, perturb, perturb_time, dt_halvings=0, stop=stop)
    if one is None:
        return None, {}
    c = one.classification
    record = {"start": start, "filament_label": c.label, "filament_periods": list(c.periods), "lags": None}
    if c.label in ("steady", "failed") or not c.periods:
        return perturbed, record
    rng = np.random.default_rng(seed)
    lags = np.concatenate([[0.0], rng.random(layout.M - 1)])
    mirrored = [m for m in range(1, layout.M) if rng.random() < 0.5]
    q, _ = array_guess(params, layout, one.frames[-1][1], c.periods[0], lags, mirrored)
    record.update(lags=lags.tolist(), mirrored=mirrored)
    return q, record
