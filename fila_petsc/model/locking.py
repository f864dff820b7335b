"""The phase locking of an array's states: how lags are named, the lags and relative-phase directions of
an array's orbit, and the lags of a trajectory as they develop.

Phases are in periods. Filament m of a state with lags phi leads filament 0 by phi_m: its state at time t
is (to the coupling's size) filament 0's at t + phi_m T, each in its own frame (model/array.py). A
metachronal wave of wavenumber k on M filaments has phi_m = k m / M."""
import numpy as np

from .array import turn

WAVE = "wave:"


def parse_phases(text, M):
    """The M lags (periods, in [0, 1)) that `text` names: M comma-separated numbers, or `wave:k` (an integer
    k, phi_m = k m / M). Raises ValueError naming the forms allowed."""
    text = text.strip()
    if text.startswith(WAVE):
        try:
            k = int(text[len(WAVE):])
        except ValueError:
            raise ValueError(f"{text!r}: allowed wave:k with an integer k") from None
        return tuple(float(np.mod(k * m / M, 1.0)) for m in range(M))
    try:
        phases = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{text!r}: allowed {M} comma-separated numbers (periods) or wave:k") from None
    if len(phases) != M or not all(np.isfinite(phases)):
        raise ValueError(f"{text!r}: {len(phases)} values: allowed {M} finite numbers (periods), one per filament, "
                         "or wave:k")
    return tuple(float(np.mod(x, 1.0)) for x in phases)


def own_tips(array, states):
    """Each filament's tip in its own frame over the states (K, M, N, 4): (K, M, 3)."""
    return np.array([[array.single.tip(x) for x in s] for s in states])


# the reflection y -> -y must raise a path's best correlation by this share to count: a path nearly in its
# rest plane (a planar beat nudged off it by the coupling) is its own reflection, whatever its small y
REFLECTED_GAIN = 0.01


def phase_lags(array, states):
    """Each filament's lead on filament 0 (periods, in [0, 1)) over one period of an array's orbit, and
    whether it runs filament 0's path reflected: `states` (K + 1, M, N, 4) at equal times, the last the
    first's return (tip_lags of their own-frame tips)."""
    return tip_lags(own_tips(array, states[:-1]))


def tip_lags(tips):
    """(lags (M,), mirrored (M,)) of own-frame tip paths (K, M, 3) sampled at K equal times over a period.
    The lead of filament m is the shift s that maximises the correlation C(s) = sum_t tip_m(t) . tip_0(t + s)
    of their paths, or of filament m's path reflected (y -> -y, the mirror of its rest plane: a whirl of
    the other sense) with filament 0's where that correlates better by REFLECTED_GAIN; C is the
    trigonometric polynomial of their Fourier series (spectrally accurate in the sampling for smooth
    paths), its best sample refined by Newton's method on C'(s) = 0."""
    tips = tips - tips.mean(axis=0)
    K, M = tips.shape[:2]
    reference = np.fft.rfft(tips[:, 0], axis=0)                        # (K // 2 + 1, 3)
    k = np.arange(len(reference))
    # a real signal's correlation from its half spectrum: the terms 0 < k < K/2 stand for their conjugates too
    weight = np.where((k == 0) | ((K % 2 == 0) & (k == K // 2)), 1.0, 2.0)
    samples = np.exp(2j * np.pi * np.outer(np.arange(K) / K, k))
    lags, mirrored = [], []
    for m in range(M):
        options = []
        for reflect in (False, True):
            path = tips[:, m] * ([1.0, -1.0, 1.0] if reflect else 1.0)
            c = weight * np.sum(np.conj(np.fft.rfft(path, axis=0)) * reference, axis=-1)
            values = np.real(samples @ c)
            options.append((values.max(), reflect, c, int(np.argmax(values))))
        gain = options[1][0] - options[0][0]
        _, reflect, c, j = options[1] if gain > REFLECTED_GAIN * abs(options[0][0]) else options[0]
        lags.append(_correlation_peak(c, k, j / K))
        mirrored.append(reflect)
    return np.array(lags), np.array(mirrored)


def _correlation_peak(c, k, s):
    """The maximum of Re sum_k c_k exp(2 pi i k s) nearest s, by Newton's method, in [0, 1)."""
    for _ in range(20):
        e = c * np.exp(2j * np.pi * k * s)
        slope, curvature = np.real(np.sum(2j * np.pi * k * e)), np.real(np.sum(-(2 * np.pi * k) ** 2 * e))
        if not curvature < 0:
            break
        s -= slope / curvature
        if abs(slope / curvature) < 1e-15:
            break
    return float(np.mod(s, 1.0))


def phase_shares(array, q, vectors):
    """The share (0..1) of each column of `vectors` (increments of every filament at the state q, M ndof)
    that lies in the filaments' relative time shifts: the span of each filament's own flow F_m with the
    array's flow F (the time shift of the whole orbit, a unit multiplier's) taken out."""
    F = np.reshape(array.rhs(q), (array.M, -1))
    units = F / np.linalg.norm(F, axis=1, keepdims=True)
    V = np.reshape(vectors, (array.M, F.shape[1], -1))
    own = np.einsum("mi,mik->mk", units, V)                  # each filament's own time shift in each column
    total = np.einsum("mi,mik->k", F, V) / np.linalg.norm(F)
    relative = np.maximum(np.sum(np.abs(own) ** 2, axis=0) - np.abs(total) ** 2, 0.0)
    return np.sqrt(relative / np.sum(np.abs(V) ** 2, axis=(0, 1)))


def lag_history(layout, t, tips):
    """The phase lags of an array's trajectory as they develop: at each time filament 0's tip crosses its
    section, each filament's lead on it (periods, in [0, 1)), the time since that filament's own latest
    crossing over filament 0's latest period. The section: the own-frame tip coordinate that varies most
    over filament 0's path, crossed upward through its midrange over the last quarter; a filament that
    circles the other way about the wall normal over the last quarter (a whirl of the other sense) is
    taken reflected (y -> -y), as phase_lags does. t (K,) [tau], tips (K, M, 3) in the lab; returns
    (times (J,) [tau], lags (J, M)), empty before two crossings."""
    t = np.asarray(t, dtype=float)
    own = own_frame_tips(layout, tips)
    late = t >= t[-1] - 0.25 * (t[-1] - t[0])
    own[:, reflected(t, own), 1] *= -1.0
    axis = int(np.argmax(np.ptp(own[late, 0], axis=0)))
    # the midrange: unlike the mean over the window, the same for every phase of a path it holds whole
    signal = own[:, :, axis] - 0.5 * (own[late, :, axis].max(axis=0) + own[late, :, axis].min(axis=0))
    crossings = [_upward(t, signal[:, m]) for m in range(layout.M)]
    times, lags = [], []
    for k in range(1, len(crossings[0])):
        now, period = crossings[0][k], crossings[0][k] - crossings[0][k - 1]
        latest = [c[c <= now] for c in crossings]
        if all(len(c) for c in latest):
            times.append(now)
            lags.append([float(np.mod((now - c[-1]) / period, 1.0)) for c in latest])
    return np.array(times), np.reshape(lags, (-1, layout.M))


def own_frame_tips(layout, tips):
    """Lab tips (K, M, 3) [a] as each filament's own-frame tip (its base at the origin, its angle undone)."""
    return np.stack([(np.asarray(tips, dtype=float)[:, m] - [x, y, 0.0]) @ turn(psi)
                     for m, ((x, y), psi) in enumerate(zip(layout.bases, layout.angles))], axis=1)


def reflected(t, own):
    """Which filaments circle the other way about the wall normal from filament 0 over the last quarter
    of `own` (own-frame tips (K, M, 3) at times t): a whirl of the other sense, run as filament 0's path
    reflected (y -> -y). A path that sweeps no area (a planar beat) is never reflected."""
    t = np.asarray(t, dtype=float)
    sense = np.sign(_swept_area(own[t >= t[-1] - 0.25 * (t[-1] - t[0])]))
    return sense * sense[0] < 0


def _swept_area(path):
    """The area each filament's own-frame tip sweeps about the wall normal along `path` (K, M, 3), signed
    (positive counterclockwise seen from above), zero where it is below a thousandth of the largest."""
    x, y = path[..., 0] - path[..., 0].mean(axis=0), path[..., 1] - path[..., 1].mean(axis=0)
    area = 0.5 * np.sum(x[:-1] * y[1:] - x[1:] * y[:-1], axis=0)
    return np.where(np.abs(area) > 1e-3 * np.max(np.abs(area)), area, 0.0)


def _upward(t, x):
    """The times at which x crosses 0 upward: the root in each bracket of the cubic through the four
    samples around it (linear at the ends). From frames 0.05 tau apart (a whirl's period over 8.7) the
    periods between crossings scatter by 1.6e-3 of the period linearly interpolated, by 1.7e-4 so
    (tests/test_array_orbits.py)."""
    times = []
    for k in np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]:
        linear = t[k] + (t[k + 1] - t[k]) * (-x[k]) / (x[k + 1] - x[k])
        if k == 0 or k + 2 >= len(x):
            times.append(linear)
            continue
        window = slice(k - 1, k + 3)
        roots = np.roots(np.polyfit(t[window] - t[k], x[window], 3))
        inside = [r.real for r in roots if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= t[k + 1] - t[k] + 1e-12]
        times.append(t[k] + inside[0] if len(inside) == 1 else linear)
    return np.array(times)
