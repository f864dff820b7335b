"""Period of a trajectory's last part by recurrence: the latest return of the signal to its final value."""
import numpy as np


def estimate_period(t, X, rel_threshold=0.05):
    """Period (in the units of t) of the signal X (n, d) near its end, or None if it does not recur.

    Distances d_k = |X_k - X_end| are scanned backwards; after the signal has moved away by more than
    its spread, the first local minimum below rel_threshold * spread is a return, refined to the closest
    point of the piecewise-linear signal.
    """
    X = np.asarray(X, dtype=float).reshape(len(t), -1)
    if len(t) < 5 or np.ptp(X) == 0:
        return None
    # embed with the (rescaled) time derivative: a value alone can recur at other phases
    dX = np.gradient(X, t, axis=0)
    dX *= np.ptp(X) / max(np.ptp(dX), 1e-300)
    X = np.hstack([X, dX])[:-1]         # the last point has a one-sided derivative: end one earlier
    t = t[:-1]
    d = np.linalg.norm(X - X[-1], axis=1)
    spread = np.ptp(X, axis=0).max()
    left = False
    for k in range(len(d) - 2, 0, -1):
        if d[k] > 0.5 * spread:
            left = True
        if left and d[k] <= d[k - 1] and d[k] <= d[k + 1] and d[k] < rel_threshold * spread:
            best = (np.inf, t[k])
            for i in (k - 1, k):         # closest point to X_end on the two chords around k
                seg = X[i + 1] - X[i]
                s = np.clip((X[-1] - X[i]) @ seg / max(seg @ seg, 1e-300), 0.0, 1.0)
                dist = np.linalg.norm(X[i] + s * seg - X[-1])
                if dist < best[0]:
                    best = (dist, t[i] + s * (t[i + 1] - t[i]))
            return float(t[-1] - best[1])
    return None
