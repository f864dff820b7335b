"""Start guesses (q0, T0) of periodic orbits from fila files: an IVP trajectory (its last frame, the
period by recurrence), an orbit, or a periodic branch (its point nearest a parameter value)."""
import h5py
import numpy as np

from ..io.branch_file import read_branch
from ..io.hdf5 import StateFileError, read_state
from .recurrence import estimate_period


def initial_guess(path, N, T_option, params=None):
    """(q0, T0) from an orbit file (its state and period), a periodic branch file (its point nearest
    `params` in the branch's parameter, else its last) or an IVP file (last frame, recurrence)."""
    try:
        with h5py.File(path, "r") as fh:
            is_branch = "meta" in fh.attrs and "points" in fh
    except OSError as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err})") from None
    if is_branch:
        return nearest_branch_orbit(path, params)
    try:
        with h5py.File(path, "r") as fh:
            if fh.attrs.get("command") == "orbit":
                g = fh["points/000000"]
                return read_state(path, N), T_option or float(g.attrs["period"])
            t, tip = fh["trajectory/t"][()], fh["trajectory/tip"][()]
    except (OSError, KeyError) as err:
        raise StateFileError(f"{path}: not a fila IVP, orbit or branch file ({err})") from None
    q0 = read_state(path, N)
    if T_option:
        return q0, T_option
    last = t >= t[-1] - 0.25 * (t[-1] - t[0])
    T0 = estimate_period(t[last], tip[last])
    if T0 is None:
        raise StateFileError(f"{path}: the last quarter of the trajectory does not recur; "
                             "run the IVP longer or give -orbit_T")
    return q0, T0


def nearest_branch_orbit(path, params):
    meta, _, pts, _ = read_branch(path)
    if meta["branch"] != "periodic" or not pts:
        raise StateFileError(f"{path}: a start orbit needs a periodic branch with points (this one is "
                             f"{meta['branch']}, {len(pts)} points)")
    k = -1 if params is None else int(np.argmin([abs(p["lam"] - getattr(params, meta["param"])) for p in pts]))
    return pts[k]["q"], float(pts[k]["T"])
