"""Quasi-periodic states: the two frequencies of a torus from a tip signal, and the evidence for them.

A trajectory on a 2-torus has a tip spectrum of lines at n1 f1 + n2 f2 only. The strongest line is f1;
the second frequency is the strongest line f2 that is not a harmonic of it, reduced to the modulation
fm in (0, f1/2]: f2 mod f1 or f1 minus that (f1 with either generates the same lines, and 2 pi fm / f1
is then the angle, up to sign, of the Floquet multiplier pair with which a torus is born from a
periodic orbit of frequency f1). Every other line is then fitted
by small integers; the share of the signal's power the fitted lines carry, and their residuals against
the spectrum's resolution, say how well two frequencies describe it. A periodic orbit of long period
would instead have fm / f1 = p/q: its section (the tip each time it crosses the half-plane of azimuth 0
in the sense of its rotation) is then q points repeated, a torus's section a closed curve filled
with points. So is a periodic signal whose strongest line is a harmonic (planar beating's height beats
at twice its frequency): it reads as fm/f1 = 1/2 with 2 section points, periodic, not a torus.
"""
import numpy as np

from .classify import independent_pair, refined_peak, spectral_peaks, tip_spectrum


def torus_frequencies(t, tip, lines=16, max_order=6, harmonic_tol=0.02):
    """The two frequencies of a quasi-periodic tip signal and how well they explain its spectrum:
    {"f1", "fm" [1/tau], "lines": [{"f", "share", "n1", "n2", "residual"}], "explained" (share of the
    power in the five bins around each line fitted to within two bins, each bin counted once),
    "resolution" [1/tau]}, or None if the spectrum has no second, independent line."""
    freqs, power = tip_spectrum(t, tip)
    peaks = [(k, refined_peak(freqs, power, k)) for k in spectral_peaks(power, lines, floor=1e-6)]
    pair = independent_pair([f for _, f in peaks], harmonic_tol)
    if pair is None:
        return None
    f1 = pair[0]
    fm = pair[1] % f1
    fm = min(fm, f1 - fm)
    resolution = 1.0 / (t[-1] - t[0])
    total = power.sum()
    fitted, explained = [], np.zeros(len(power), dtype=bool)
    for k, f in peaks:
        n1, n2 = min(((a, b) for a in range(max_order + 1) for b in range(-max_order, max_order + 1)),
                     key=lambda ab: (abs(ab[0] * f1 + ab[1] * fm - f), abs(ab[0]) + abs(ab[1])))
        residual = abs(n1 * f1 + n2 * fm - f)
        fitted.append({"f": f, "share": float(power[k - 2:k + 3].sum() / total), "n1": n1, "n2": n2,
                       "residual": residual})
        if residual <= 2 * resolution:
            explained[k - 2:k + 3] = True
    return {"f1": f1, "fm": fm, "lines": fitted, "explained": float(power[explained].sum() / total),
            "resolution": resolution}


def rotation_sense(t, tip):
    """The share of the time the tip turns counterclockwise about z (seen from above), in [0, 1]."""
    vx, vy = np.gradient(tip[:, 0], t), np.gradient(tip[:, 1], t)
    return float(np.mean(tip[:, 0] * vy - tip[:, 1] * vx > 0))


def tip_section(t, tip):
    """A Poincare section of the tip path: (t, u, v, what u and v are). A whirling state (turning one
    way about z over 95 % of the time or more) is cut where its azimuth passes 0 in its sense of turning,
    u the tip's radius and v its height; any other (a beating) where y rises through its mean, u = x and
    v = z. Crossings are interpolated linearly between samples."""
    sense = rotation_sense(t, tip)
    if sense >= 0.95 or sense <= 0.05:
        x, y = tip[:, 0], (1.0 if sense >= 0.95 else -1.0) * tip[:, 1]
        k = np.nonzero((y[:-1] < 0) & (y[1:] >= 0) & (x[:-1] > 0))[0]
        u, axes = np.hypot(tip[:, 0], tip[:, 1]), ("radius", "height")
    else:
        y = tip[:, 1] - tip[:, 1].mean()
        k = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
        u, axes = tip[:, 0], ("x", "z")
    s = -y[k] / (y[k + 1] - y[k])

    def at(a):
        return a[k] + s * (a[k + 1] - a[k])
    return at(t), at(u), at(tip[:, 2]), axes


def section_spacing(r, z, tol=0.01):
    """How the section points lie: (the largest gap between their angles about their centre [rad], how
    many are distinct: farther than `tol` of the spread from every earlier one). A torus fills a closed
    curve: small gaps and hundreds of distinct points; a periodic orbit of q periods per section repeats
    its q points (to the integration's and the crossing's interpolation error, well under 1 %)."""
    angles = np.sort(np.arctan2(z - z.mean(), r - r.mean()))
    gap = float(np.max(np.diff(np.concatenate([angles, [angles[0] + 2 * np.pi]]))))
    P = np.column_stack([r, z])
    scale = tol * max(np.ptp(P, axis=0).max(), 1e-300)
    kept = []
    for point in P:
        if not kept or np.min(np.linalg.norm(np.array(kept) - point, axis=1)) > scale:
            kept.append(point)
    return gap, len(kept)
