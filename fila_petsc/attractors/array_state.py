"""Which state an array's trajectory has settled into: its filaments' state and how they are locked.

The filaments' state is filament 0's, classified from its tip path in its own frame (classify.py). The
locking is read from the lags as they develop over the window (model/locking.lag_history: filament m's
lead on filament 0 in periods, at each of filament 0's section crossings; a filament circling the other
way runs filament 0's path reflected, and is `mirrored`):
- drifting: some lag moves by more than `lag_drift` periods over the window (not locked, or not yet);
- in phase: every lag within `lag_tol` of 0;
- anti-phase (a pair) or wave k: every neighbour's lead on the one before it (in the layout's order, and
  for a ring the first's on the last) within `lag_tol` of k/M, the metachronal wave of wavenumber k
  (a pair half a period apart is its wave 1);
- locked: other fixed lags.
A filament state without a phase (steady) has no locking. Lags are in periods, in [0, 1)."""
from dataclasses import dataclass, field

import numpy as np

from ..model.locking import lag_history, own_frame_tips, reflected
from .classify import Classification, classify

LOCKING = {"lag_tol": 0.05, "lag_drift": 0.02}     # periods


def circular(x):
    """Signed distance of lags x (periods) from the nearest integer, in [-1/2, 1/2)."""
    return np.mod(np.asarray(x, dtype=float) + 0.5, 1.0) - 0.5


def lock_name(lags, ring, tol):
    """The name of fixed lags (M,) (periods, filament 0's 0): in phase, anti-phase, wave k or locked, as
    the module says; `ring`: the last filament neighbours the first."""
    lags = np.asarray(lags, dtype=float)
    M = len(lags)
    if np.all(np.abs(circular(lags)) <= tol):
        return "in phase"
    leads = np.diff(np.append(lags, 1.0 + lags[0]) if ring else lags)
    for k in range(1, M):
        if np.all(np.abs(circular(leads - k / M)) <= tol):
            return "anti-phase" if M == 2 else f"wave {k}"
    return "locked"


@dataclass
class ArrayClassification:
    """An array's state: `label` "filament state, locking" and ", mirrored m,..." naming the filaments
    that run filament 0's path reflected (the filament state alone where it has no phase), the filament
    state's confidence and periods [tau], and `features`: the filament's, with `lags` (the last,
    periods), `mirrored`, `lag_drift` (the largest change of a lag over the window, periods; lags and
    drift None where the window holds fewer than two of filament 0's section crossings after its first)
    and `locking`."""
    label: str
    confidence: float
    filament: Classification
    periods: list = field(default_factory=list)
    features: dict = field(default_factory=dict)

    @property
    def locking(self):
        return self.features.get("locking")

    def as_dict(self):
        return {"label": self.label, "confidence": self.confidence, "periods": list(self.periods),
                "features": dict(self.features), "filament": self.filament.as_dict()}


def classify_array(layout, t, tips, L, criteria=None, symmetry="mirror", locking=None):
    """The ArrayClassification of lab tips (K, M, 3) [a] at times t (K,) [tau] of the array `layout`;
    L the filament length; criteria and symmetry as classify's; locking: LOCKING's thresholds overridden."""
    lock = {**LOCKING, **(locking or {})}
    t = np.asarray(t, dtype=float)
    own = own_frame_tips(layout, tips)
    single = classify(t, own[:, 0], L, criteria, symmetry)
    features = dict(single.features)
    if single.label == "steady":
        return ArrayClassification(single.label, single.confidence, single, single.periods, features)
    _, lags = lag_history(layout, t, tips)
    if len(lags) < 2:                     # fewer than two crossings of filament 0's section in the window
        name, drift, last = "drifting", None, [None] * layout.M
    else:
        moved = circular(lags - lags[-1])
        drift, last = float(np.max(np.ptp(moved, axis=0))), lags[-1]
        ring = layout.M > 2 and layout.ring_symmetric()
        name = "drifting" if drift > lock["lag_drift"] else lock_name(last, ring, lock["lag_tol"])
    mirrored = [bool(x) for x in reflected(t, own)]
    features.update(lags=[None if x is None else float(x) for x in last], mirrored=mirrored, lag_drift=drift,
                    locking=name)
    label = f"{single.label}, {name}" + (", mirrored " + ",".join(str(m) for m, r in enumerate(mirrored) if r)
                                         if any(mirrored) else "")
    return ArrayClassification(label, single.confidence, single, single.periods, features)


def agree_locking(a, b, tol):
    """Two consecutive windows' ArrayClassifications lock the same way: the same fixed lags to `tol`
    (periods); drifting never settles."""
    if a.locking != b.locking:
        return False
    if a.locking is None:
        return True
    if a.locking == "drifting":
        return False
    return bool(np.all(np.abs(circular(np.subtract(a.features["lags"], b.features["lags"]))) <= tol))
