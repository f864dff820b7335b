"""HDF5 results, written as the run goes and made complete by an atomic rename.

A run writes PATH.partial, flushing after every frame together with a checkpoint of the integrator
state; on success the file is renamed to PATH. A killed run leaves PATH.partial, from which
`-ivp_resume` continues. Layout: docs/hdf5_layout.md.
"""
import datetime
import json
import os
import platform

import h5py
import numpy as np

from .. import __version__

FORMAT = "fila_petsc/trajectory/1"
UNITS = {"t": "tau", "centres": "a", "tip": "a", "q": "unit quaternion, scalar first, body->lab",
         "curvature_energy": "K_B/L", "tau": "code time (a = eta = K_B = 1 unless set)",
         "f": "K_B/L^2", "kappa0": "rad", "dt": "tau", "t_final": "tau"}


def versions():
    out = {"fila_petsc": __version__, "numpy": np.__version__, "h5py": h5py.__version__,
           "python": platform.python_version()}
    try:
        from petsc4py import PETSc
        out["petsc"] = "%d.%d.%d" % PETSc.Sys.getVersion()
    except ImportError:
        pass
    return out


class StateFileError(ValueError):
    pass


def read_state(path, N):
    """A state (N, 4) from a fila HDF5 file (last trajectory frame or /state/q) or a .npy array."""
    try:
        if path.endswith(".npy"):
            q = np.load(path)
        else:
            with h5py.File(path, "r") as fh:
                if "trajectory/q" in fh and len(fh["trajectory/q"]):
                    q = fh["trajectory/q"][-1]
                elif "state/q" in fh:
                    q = fh["state/q"][()]
                else:
                    raise StateFileError(f"{path}: no /trajectory/q or /state/q dataset")
    except StateFileError:
        raise
    except (OSError, ValueError, KeyError) as err:
        raise StateFileError(f"-ivp_init_file {path}: cannot read a state ({err})") from None
    q = np.asarray(q, dtype=float)
    if q.shape != (N, 4) or not np.all(np.isfinite(q)):
        raise StateFileError(f"-ivp_init_file {path}: expected a finite ({N}, 4) quaternion array, "
                             f"got shape {q.shape}")
    norms = np.linalg.norm(q, axis=1)
    if np.any(np.abs(norms - 1) > 1e-6):
        raise StateFileError(f"-ivp_init_file {path}: quaternions are not unit (|q| in "
                             f"[{norms.min():.3g}, {norms.max():.3g}])")
    return q


class TrajectoryWriter:
    """Appends frames to PATH.partial; `finish` renames it to PATH."""

    def __init__(self, path, params, meta, options_text, tau, resume=False):
        self.path = path
        self.partial = path + ".partial"
        self.N = params.N
        if resume:
            self.fh = h5py.File(self.partial, "a")
            stored = dict(self.fh["params"].attrs)
            for k, v in params.as_dict().items():
                sv = stored.get(k)
                sv = sv.decode() if isinstance(sv, bytes) else sv
                if (bool(sv) if isinstance(v, bool) else sv) != v:
                    raise ValueError(f"-ivp_resume: {self.partial} has {k} = {sv!r}, this run {v!r}")
            return
        self.fh = fh = h5py.File(self.partial, "w")
        fh.attrs["format"] = FORMAT
        fh.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        fh.attrs["options"] = options_text
        fh.attrs["tau"] = tau
        fh.attrs["units"] = json.dumps(UNITS)
        fh.attrs["versions"] = json.dumps(versions())
        fh.attrs["complete"] = False
        g = fh.create_group("params")
        for k, v in params.as_dict().items():
            g.attrs[k] = v
        g = fh.create_group("ivp")
        for k, v in meta.items():
            g.attrs[k] = v
        tr = fh.create_group("trajectory")
        N = params.N
        for name, shape in [("t", ()), ("step", ()), ("q", (N, 4)), ("centres", (N, 3)), ("tip", (3,)),
                            ("curvature_energy", ())]:
            tr.create_dataset(name, shape=(0,) + shape, maxshape=(None,) + shape, chunks=(64,) + shape,
                              dtype="i8" if name == "step" else "f8")
            tr[name].attrs["unit"] = UNITS.get(name, "-")

    def checkpoint(self):
        if "checkpoint" not in self.fh:
            return None
        g = self.fh["checkpoint"]
        return {k: g[k][()] for k in g} | dict(g.attrs)

    def append(self, t, step, q, centres, tip, energy, state):
        """One frame and the integrator's checkpoint; one flush."""
        self._write([t], [step], [q], [centres], [tip], [energy])
        self.save_checkpoint(state)

    def extend(self, t, step, q, centres, tip, energy):
        """Many frames at once (arrays with the frame index first); one flush."""
        self._write(t, step, q, centres, tip, energy)
        self.fh.flush()

    def _write(self, t, step, q, centres, tip, energy):
        tr = self.fh["trajectory"]
        n = tr["t"].shape[0]
        for name, value in [("t", t), ("step", step), ("q", q), ("centres", centres), ("tip", tip),
                            ("curvature_energy", energy)]:
            tr[name].resize(n + len(t), axis=0)
            tr[name][n:] = value

    def save_checkpoint(self, state):
        """Overwrite the checkpoint in place (the file does not grow with it) and flush."""
        g = self.fh.require_group("checkpoint")
        for k, v in state.items():
            if isinstance(v, np.ndarray):
                if k not in g:
                    g.create_dataset(k, data=v)
                else:
                    g[k][...] = v
            else:
                g.attrs[k] = v
        self.fh.flush()

    def finish(self, summary):
        if "checkpoint" in self.fh:
            del self.fh["checkpoint"]       # only a partial file needs it
        self.fh.attrs["complete"] = True
        self.fh.attrs["summary"] = json.dumps(summary)
        self.fh.close()
        os.replace(self.partial, self.path)

    def close(self):
        if self.fh:
            self.fh.close()


POINTS_FORMAT = "fila_petsc/points/1"


def write_points(path, command, tau, options_text, points, summary):
    """One file for a list of parameter points (steady states, spectra), written atomically.

    Each point: {"params": FilamentParams, "attrs": {...}, "data": {name: array}}; the first point's
    state is also stored as /state/q so the file can start another run (-..._init_file)."""
    tmp = path + ".tmp"
    with h5py.File(tmp, "w") as fh:
        fh.attrs["format"] = POINTS_FORMAT
        fh.attrs["command"] = command
        fh.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        fh.attrs["options"] = options_text
        fh.attrs["tau"] = tau
        fh.attrs["units"] = json.dumps({"eigenvalues": "1/tau, [re, im]", "q": UNITS["q"],
                                        "residual": "rad/tau", "f": "K_B/L^2", "kappa0": "rad",
                                        "curvature_energy": "K_B/L", "tip": "a"})
        fh.attrs["versions"] = json.dumps(versions())
        fh.attrs["summary"] = json.dumps(summary)
        for k, pt in enumerate(points):
            g = fh.create_group(f"points/{k:06d}")
            for name, value in pt["params"].as_dict().items():
                g.attrs[f"param_{name}"] = value
            for name, value in pt["attrs"].items():
                g.attrs[name] = value
            for name, value in pt["data"].items():
                g.create_dataset(name, data=value)
            if k == 0 and "q" in pt["data"]:
                fh.create_dataset("state/q", data=pt["data"]["q"])
    os.replace(tmp, path)
