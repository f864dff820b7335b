"""Which state a trajectory has settled into, from the path of its tip.

The classifier looks at the tip position X(t) (lab frame, in a) over the last part of a run. Criteria, in
the order they are applied (thresholds are the CRITERIA defaults, lengths relative to the filament
length L):

1. steady: the tip moves by less than `steady_spread` L over the window.
2. periodic: the shortest period T to which X recurs, searched near the latest recurrence of X,
   near 1, 2, 3 times the periods of the strongest spectral lines, and their divisors: X(t) and
   X(t - T) agree to
   `recurrence_tol` of the tip's spread over the whole window after the first period.
   The best return at a fraction T/m of the period is reported too (`subperiod_turns` m,
   `subperiod_error`): a slow spiral onto an orbit of period p passes for an orbit of m turns of p,
   which only the trend of that error across windows tells apart (settle.agree).
   The shape of one period of the (x, y) projection then decides, with centred second moments
   s1 >= s2 along the principal axes (angle phi from x), the signed enclosed area A, the number of
   self-crossings and the mean position c:
   - whirling: the path goes round, |A| / (2 pi s1 s2) > `area_ratio` (1 for an ellipse traversed at
     a speed close to uniform; 0 for a line or a figure 8). Elliptical, tilted or P4-like whirls are all
     whirling; `ellipticity` 1 - s2/s1 and `axis_angle` phi are reported.
   - otherwise a beating state. Along x (|cos phi| > cos 45 deg): in-plane beating. Without a
     preferred plane (kappa0 = 0, beta = 1) any thin path is in-plane beating.
   - Along y, with the mirror symmetry of the rest plane half a period later (x(t + T/2) = x(t),
     y(t + T/2) = -y(t), to `mirror_tol` of the spread): P1, the bent-over beating on one side (whose
     tip traces a symmetric figure 8 at large f, so a figure 8 alone does not make P2) -- unless the
     model has the x -> -x mirror (kappa0 = 0) and the path is thin (s2/s1 < `thin`) and centred
     (|c_x| < `side_offset` L): off-plane beating.
   - Along y without that symmetry and with a self-crossing: P2. Anything else periodic: other.
   - Before these, with a curved rest state (kappa0 != 0): a path that crosses itself, is not thin
     (s2/s1 >= `thin`) and lacks the mirror symmetry is P2 whatever its axis and enclosed area: the
     asymmetric beating born from P1's symmetry breaking (kappa0 = 5pi/8, f > 298.6) traces its 8
     along x and encloses up to half a whirl's area; a whirl does not cross itself, in-plane beating is
     thin, P1 is symmetric.
3. quasi-periodic: no recurrence, but the spectrum of the tip signal is a few sharp lines: the
   `n_lines` strongest peaks (at 3 or more cycles per window) carry more than `line_power` of the
   (Hann-windowed, mean-removed) power,
   two of them are not harmonics of one frequency, and the two halves of the window agree in mean and
   spread to `drift` of the spread (a bounded, stationary signal). Periods: 1/f1 of the strongest line
   and 1/|f1 - f2| with f2 the strongest line independent of it (f1 and f2 - f1 generate the same
   frequencies as f1 and f2; for a modulated whirl this is the modulation period).
4. other: none of these (a transient still evolving, chaos).

Each result has a confidence in [0, 1]: for every threshold that decided the label, how far the
measured value is from it on a log scale (a factor of 3 counts as certain; for the area ratio, a
bounded share, on a linear scale where 0.3 counts as certain), and the smallest of these.
"""
from dataclasses import dataclass, field

import numpy as np

from ..states.recurrence import estimate_period

LABELS = ("steady", "whirling", "in-plane beating", "off-plane beating", "P1", "P2", "quasi-periodic", "other")

CRITERIA = {"steady_spread": 1e-3, "recurrence_tol": 0.03, "area_ratio": 0.5, "thin": 0.2,
            "side_offset": 0.05, "mirror_tol": 0.05, "n_lines": 8, "line_power": 0.9, "harmonic_tol": 0.02,
            "drift": 0.15}


@dataclass
class Classification:
    label: str
    confidence: float
    periods: list = field(default_factory=list)       # tau
    features: dict = field(default_factory=dict)

    def as_dict(self):
        return {"label": self.label, "confidence": self.confidence, "periods": list(self.periods),
                "features": dict(self.features)}


def share_margin(value, threshold, span=0.3):
    """The same for a ratio in [0, 1], on a linear scale: `span` away from the threshold counts as certain."""
    return float(min(1.0, abs(value - threshold) / span))


def margin(value, threshold):
    """Confidence that `value` lies on its side of `threshold`: |log(value/threshold)| / log 3, clipped."""
    value = max(abs(value), 1e-300)
    return float(min(1.0, abs(np.log(value / threshold)) / np.log(3.0)))


def recurrence_error(t, X, T):
    """max |X(t) - X(t - T)| over the window after its first period, relative to the spread of X."""
    later = t >= t[0] + T
    if later.sum() < 3:
        return np.inf
    back = np.column_stack([np.interp(t[later] - T, t, X[:, j]) for j in range(X.shape[1])])
    spread = np.ptp(X, axis=0).max()
    return float(np.linalg.norm(X[later] - back, axis=1).max() / spread)


def refined_period(t, X, T, tol, width=0.02, points=41):
    """The period near T (within +-width, relative) of least recurrence error, and that error; the
    golden-section refinement runs only where the coarse scan comes near tol."""
    trial = T * (1 + np.linspace(-width, width, points))
    errors = [recurrence_error(t, X, Tm) for Tm in trial]
    k = int(np.argmin(errors))
    if errors[k] > 3 * tol:
        return trial[k], errors[k]
    lo, hi = trial[max(k - 1, 0)], trial[min(k + 1, len(trial) - 1)]
    for _ in range(30):
        a, b = hi - 0.618 * (hi - lo), lo + 0.618 * (hi - lo)
        if recurrence_error(t, X, a) < recurrence_error(t, X, b):
            hi = b
        else:
            lo = a
    T = 0.5 * (lo + hi)
    return T, recurrence_error(t, X, T)


def best_period(t, X, T_recurrence, line_periods, tol, largest_divisor=12):
    """The shortest period to which X recurs within tol: tried in increasing order among the divisors
    T/m of the latest recurrence (which returns a multiple of the period when the samples are coarse)
    and 1, 2, 3 times the periods of the strongest spectral lines (the strongest may be a harmonic)."""
    candidates = [T_recurrence / m for m in range(1, largest_divisor + 1)] if T_recurrence else []
    candidates += [k * T for T in line_periods for k in (1, 2, 3)]
    for T in sorted(c for c in candidates if 4 * (t[1] - t[0]) < c < 0.5 * (t[-1] - t[0])):
        Tm, err = refined_period(t, X, T, tol)
        if err < tol:
            return Tm
    return None


def subperiod(t, X, T, largest_divisor=12):
    """(m, the recurrence error at T/m) of least error over m = 2 .. largest_divisor: how nearly a path of
    period T is m turns of a shorter one. A slow spiral onto an orbit of period p returns within the
    recurrence tolerance after the m turns of p that close its modulation's phase, T = m p to the spiral's
    own drift (3e-4 relative at (pi/4, 1, 126.3), which adds 1e-3 to an error of 3-6 %: T/m needs no
    refinement); then this error, about the spiral's amplitude, falls from one window to the next
    (settle.agree), while for a true orbit of m turns it stays. (0, inf) where no T/m is longer than
    four samples."""
    errors = [(m, recurrence_error(t, X, T / m)) for m in range(2, largest_divisor + 1) if T / m > 4 * (t[1] - t[0])]
    return min(errors, key=lambda e: e[1], default=(0, np.inf))


def signal_period(t, X, tol, line_periods=()):
    """The period of the end of a signal: the shortest recurrence within tol (best_period) from the latest
    return of X, or that return itself if none is shorter; None if X does not recur."""
    T_rec = estimate_period(t, X)
    return best_period(t, X, T_rec, line_periods, tol) or T_rec


def self_crossings(P):
    """Number of proper crossings between non-adjacent segments of the closed polyline P (n, 2)."""
    A, B = P, np.roll(P, -1, axis=0)
    n = len(P)
    count = 0
    for i in range(n):
        d1 = B[i] - A[i]
        j = np.arange(i + 2, n if i > 0 else n - 1)
        if len(j) == 0:
            continue
        d2 = B[j] - A[j]
        denom = d1[0] * d2[:, 1] - d1[1] * d2[:, 0]
        ok = np.abs(denom) > 1e-300
        r = A[j] - A[i]
        s = np.where(ok, (r[:, 0] * d2[:, 1] - r[:, 1] * d2[:, 0]) / np.where(ok, denom, 1), -1)
        u = np.where(ok, (r[:, 0] * d1[1] - r[:, 1] * d1[0]) / np.where(ok, denom, 1), -1)
        count += int(np.sum(ok & (s > 0) & (s < 1) & (u > 0) & (u < 1)))
    return count


def period_shape(t, xy, T, L, samples=256):
    """Shape features of the last period of the (x, y) tip path, resampled to exactly one period."""
    ts = t[-1] - T + T * np.arange(samples) / samples
    P = np.column_stack([np.interp(ts, t, xy[:, 0]), np.interp(ts, t, xy[:, 1])])
    c = P.mean(axis=0)
    R = P - c
    evals, evecs = np.linalg.eigh(R.T @ R / len(R))
    s2, s1 = np.sqrt(np.maximum(evals, 0.0))
    axis = evecs[:, 1]
    closed = np.vstack([P, P[:1]])
    area = 0.5 * np.sum(closed[:-1, 0] * closed[1:, 1] - closed[1:, 0] * closed[:-1, 1])
    return {"centre_x": float(c[0] / L), "centre_y": float(c[1] / L), "s1": float(s1 / L), "s2": float(s2 / L),
            "thinness": float(s2 / max(s1, 1e-300)), "axis_angle": float(np.degrees(np.arctan2(axis[1], axis[0]))),
            # a path thinner than 1 % of its length is a line, whatever tiny loop it makes (0/0 if planar)
            "area_ratio": float(abs(area) / max(2 * np.pi * s1 * max(s2, 1e-2 * s1), 1e-300)),
            "rotation": int(np.sign(area)), "ellipticity": float(1 - s2 / max(s1, 1e-300)),
            "crossings": self_crossings(P),
            "mirror_error": float(np.abs(np.roll(P, samples // 2, axis=0) * [1, -1] - P).max() / max(np.ptp(P), 1e-300))}


def tip_spectrum(t, X):
    """(frequencies, power) of the signal X (n, d) resampled uniformly over t, mean removed and
    Hann-windowed, the power summed over its columns (no power at frequency 0)."""
    n = len(t)
    ts = np.linspace(t[0], t[-1], n)
    Y = np.column_stack([np.interp(ts, t, X[:, j]) for j in range(X.shape[1])])
    Y = (Y - Y.mean(axis=0)) * np.hanning(n)[:, None]
    power = (np.abs(np.fft.rfft(Y, axis=0)) ** 2).sum(axis=1)
    power[0] = 0.0
    return np.fft.rfftfreq(n, (t[-1] - t[0]) / (n - 1)), power


def spectral_peaks(power, count, floor=0.0):
    """The bins of the `count` strongest local maxima of `power` above floor x its largest, strongest
    first; from bin 3 on, so that a line repeats at least 3 times in the window (drifts are not lines)."""
    peaks = [k for k in range(3, len(power) - 1) if power[k] >= power[k - 1] and power[k] > power[k + 1]
             and power[k] > floor * power.max()]
    peaks.sort(key=lambda k: -power[k])
    return peaks[:count]


def spectral_lines(t, X, crit):
    """The strongest lines of the tip signal's spectrum and the share of power they carry."""
    freqs, power = tip_spectrum(t, X)
    total = power.sum()
    lines = spectral_peaks(power, crit["n_lines"])
    share = sum(power[max(k - 2, 0):k + 3].sum() for k in lines) / total if total > 0 else 0.0
    return [refined_peak(freqs, power, k) for k in lines], float(min(share, 1.0))


def refined_peak(freqs, power, k):
    """Peak frequency from a parabola through the log power of bins k-1, k, k+1."""
    a, b, c = np.log(np.maximum(power[k - 1:k + 2], 1e-300))
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
    return float(freqs[k] + shift * (freqs[1] - freqs[0]))


def stationarity(X):
    """How much the two halves of the window differ: in their mean and in their spread (same unit as X)."""
    h = len(X) // 2
    a, b = X[:h], X[h:]
    return float(max(np.abs(a.mean(axis=0) - b.mean(axis=0)).max(), np.abs(np.ptp(a, axis=0) - np.ptp(b, axis=0)).max()))


def independent_pair(freqs, tol):
    """The first two frequencies (strongest first) whose ratio is not an integer or its inverse."""
    for i, f1 in enumerate(freqs):
        for f2 in freqs[i + 1:]:
            r = max(f1, f2) / min(f1, f2)
            if abs(r - round(r)) > tol * r:
                return f1, f2
    return None


def model_symmetry(p):
    """The symmetry of the model that the classifier may use: "axisymmetric" (kappa0 = 0, beta = 1: no
    preferred vertical plane), "mirror" (kappa0 = 0: x -> -x), or "none" (a curved rest state)."""
    if p.kappa0 == 0:
        return "axisymmetric" if p.isotropic else "mirror"
    return "none"


def classify(t, tip, L, criteria=None, symmetry="mirror"):
    """Classification of the tip path tip (n, 3) [a] sampled at times t (n,) [tau]; L the filament length.

    symmetry (model_symmetry): with "axisymmetric", planar beating in any plane is the same state,
    reported as in-plane beating; with "none" (kappa0 != 0), beating across the rest plane is always
    on one side of it: P1."""
    crit = {**CRITERIA, **(criteria or {})}
    t = np.asarray(t, dtype=float)
    X = np.asarray(tip, dtype=float)
    spread = float(np.ptp(X, axis=0).max() / L)
    features = {"spread": spread, "window": float(t[-1] - t[0]), "mean_height": float(X[:, 2].mean() / L)}
    if spread < crit["steady_spread"]:
        return Classification("steady", margin(spread, crit["steady_spread"]), [], features)
    freqs, share = spectral_lines(t, X, crit)
    T = signal_period(t, X, crit["recurrence_tol"], [1 / f for f in freqs[:3]])
    err = recurrence_error(t, X, T) if T else np.inf
    features["recurrence_error"] = err
    if T and err < crit["recurrence_tol"]:
        shape = period_shape(t, X[:, :2], T, L)
        features.update(shape)
        features["subperiod_turns"], features["subperiod_error"] = subperiod(t, X, T)
        conf = [margin(spread, crit["steady_spread"]), margin(err, crit["recurrence_tol"])]
        from_x = np.degrees(np.arccos(abs(np.cos(np.radians(shape["axis_angle"])))))   # in [0, 90]
        axis_conf = min(1.0, abs(from_x - 45.0) / 30.0)
        if (symmetry == "none" and shape["crossings"] >= 1 and shape["thinness"] >= crit["thin"]
                and shape["mirror_error"] >= crit["mirror_tol"]):
            label = "P2"
            conf += [margin(shape["thinness"], crit["thin"]), margin(shape["mirror_error"], crit["mirror_tol"])]
        elif shape["area_ratio"] > crit["area_ratio"]:
            label = "whirling"
            conf.append(share_margin(shape["area_ratio"], crit["area_ratio"]))
        else:
            conf.append(share_margin(shape["area_ratio"], crit["area_ratio"]))
            if symmetry == "axisymmetric" and shape["thinness"] < crit["thin"]:
                label = "in-plane beating"
                conf.append(margin(shape["thinness"], crit["thin"]))
            elif from_x < 45.0:
                label = "in-plane beating"
                conf.append(axis_conf)
            elif shape["mirror_error"] < crit["mirror_tol"]:
                conf.append(axis_conf)
                conf.append(margin(shape["mirror_error"], crit["mirror_tol"]))
                if symmetry == "none":
                    label = "P1"
                else:
                    centred = shape["thinness"] < crit["thin"] and abs(shape["centre_x"]) < crit["side_offset"]
                    label = "off-plane beating" if centred else "P1"
                    conf.append(max(margin(shape["thinness"], crit["thin"]),
                                    margin(abs(shape["centre_x"]), crit["side_offset"])))
            elif shape["crossings"] >= 1:
                label = "P2"
                conf.append(axis_conf)
                conf.append(margin(shape["mirror_error"], crit["mirror_tol"]))
            else:
                label = "other"
        return Classification(label, min(conf), [float(T)], features)
    drift = stationarity(X) / (spread * L)
    features.update({"line_power": share, "drift": drift})
    pair = independent_pair(freqs, crit["harmonic_tol"])
    if pair and share > crit["line_power"] and drift < crit["drift"]:
        conf = min(margin(1 - share, 1 - crit["line_power"]), margin(err, crit["recurrence_tol"]),
                   margin(drift, crit["drift"]))
        return Classification("quasi-periodic", conf, [1 / pair[0], 1 / abs(pair[0] - pair[1])], features)
    conf = margin(err, crit["recurrence_tol"]) if np.isfinite(err) else 1.0
    if pair and share > crit["line_power"]:
        conf = min(conf, margin(drift, crit["drift"]))
    else:
        conf = min(conf, margin(1 - share, 1 - crit["line_power"]) if pair else 1.0)
    return Classification("other", conf, [float(T)] if T else [], features)
