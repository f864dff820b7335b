"""One HDF5 file per branch (format fila_petsc/branch/1), written point by point.

The run writes PATH.partial and flushes after every point; a finished branch is renamed to PATH. A rerun
with the same PATH resumes from the points in PATH.partial. Layout: docs/hdf5_layout.md.
"""
import datetime
import json
import os

import h5py
import numpy as np

from .hdf5 import StateFileError, checksummed, open_partial, verify, versions
from .identity import dumps

FORMAT = "fila_petsc/branch/1"
# the attributes of a special point's time-step error estimate (continuation/branches.py crossing_error)
ESTIMATE_KEYS = ("lam_error", "lam_coarser")
CURVE_KEYS = ("lam2", "critical_re", "critical_im", "free", "slope", "crossing", "crossing_error_estimate",
              "fold_step", "n_unstable_other", "spectrum_resolved")


def _pairs(z):
    z = np.asarray(z, dtype=complex)
    return np.stack([z.real, z.imag], -1) if len(z) else np.zeros((0, 2))


class BranchWriter:
    def __init__(self, path, meta, params, options_text, tau, identity, exempt=()):
        """identity: the run's fingerprint (io/identity.py); a resume refuses PATH.partial made with
        another one outside `exempt`. The attribute `points_done` is written after each point's data:
        a point or special point beyond it (a kill while writing) is dropped on resume."""
        self.path, self.partial = path, path + ".partial"
        if os.path.exists(self.partial):
            self.fh = self._open_partial(identity, exempt)
            return
        self.fh = fh = h5py.File(self.partial, "w")
        fh.attrs.update({"format": FORMAT, "options": options_text, "tau": tau, "complete": False,
                         "created": datetime.datetime.now(datetime.timezone.utc).isoformat(),
                         "versions": json.dumps(versions()), "meta": json.dumps(meta),
                         "fingerprint": dumps(identity), "points_done": 0,
                         "units": json.dumps({"lam": meta["param"] + (" [K_B/L^2]" if meta["param"] == "f"
                                                                     else " [rad]" if meta["param"] == "kappa0"
                                                                     else " [-]"),
                                              "T": "tau", "eigenvalues": "1/tau (steady) or multipliers",
                                              "mean_bending_energy": "K_B/L", "tip": "a"})})
        g = fh.create_group("params")
        for k, v in params.as_dict().items():
            g.attrs[k] = v
        fh.create_group("points")
        fh.create_group("special")
        fh.flush()

    def _open_partial(self, identity, exempt):
        fh = open_partial(self.partial, FORMAT, identity, exempt)
        try:
            verify(fh, path=self.partial)              # what the resume keeps, through its checksums
            fh.attrs["fingerprint"] = dumps(identity)
            done = int(fh.attrs["points_done"])
            for k in sorted(fh["points"]):
                if int(k) >= done:
                    del fh["points"][k]
            for k in sorted(fh["special"]):
                if int(fh["special"][k].attrs.get("after_point", done + 1)) > done:
                    del fh["special"][k]
            fh.flush()
        except BaseException:
            fh.close()
            raise
        return fh

    @property
    def resumed_points(self):
        return [self._read(self.fh["points"][k]) for k in sorted(self.fh["points"])]

    @property
    def special_count(self):
        return len(self.fh["special"])

    @staticmethod
    def _read(g):
        a = dict(g.attrs)
        point = {"q": g["q"][()], "T": None if np.isnan(a["T"]) else float(a["T"]), "lam": float(a["lam"]),
                 "ds": float(a["ds"]), "newton": int(a["newton"]), "n_unstable": int(a["n_unstable"]),
                 "eigenvalues": g["eigenvalues"][()] @ np.array([1, 1j])}
        point.update(_stations(g))
        if "trivial_multipliers" in a:
            point["trivial"] = [int(k) for k in a["trivial_multipliers"]]
        # a curve point of fila continue -cont_codim2: the second parameter, the critical value, how found
        point.update({k: a[k].item() for k in CURVE_KEYS if k in a})
        if "vector" in g:
            point["vector"] = g["vector"][()]
        return point

    def add_point(self, point, values, measures, vector=None):
        """vector: a curve point's critical eigenvector (fila continue -cont_codim2), or None."""
        k = len(self.fh["points"])
        g = self.fh["points"].create_group(f"{k:06d}")
        g.create_dataset("q", data=point["q"], **checksummed(point["q"]))
        if vector is not None:
            g.create_dataset("vector", data=vector, **checksummed(vector))
        if "stations" in point:                  # multiple shooting: the orbit is its stations
            g.create_dataset("stations", data=point["stations"], **checksummed(point["stations"]))
        g.create_dataset("eigenvalues", data=_pairs(values), **checksummed(_pairs(values)))
        g.attrs.update({"lam": point["lam"], "T": np.nan if point["T"] is None else point["T"],
                        "ds": point.get("ds", 0.0), "newton": point.get("newton", 0),
                        "n_unstable": point["n_unstable"], "stable": point["n_unstable"] == 0, **measures})
        self.fh.attrs["points_done"] = k + 1
        self.fh.flush()

    def add_special(self, kind, point, values, vector, n_before, n_after, lam_bracket, estimate=None):
        """`estimate`: the located parameter's time-step error estimate (PeriodicBranch.crossing_error),
        stored as attributes, or None."""
        k = len(self.fh["special"])
        g = self.fh["special"].create_group(f"{k:06d}")
        g.create_dataset("q", data=point["q"], **checksummed(point["q"]))
        if "stations" in point:
            g.create_dataset("stations", data=point["stations"], **checksummed(point["stations"]))
        g.create_dataset("eigenvalues", data=_pairs(values), **checksummed(_pairs(values)))
        g.create_dataset("vector", data=vector, **checksummed(vector))
        g.attrs.update({"type": kind, "lam": point["lam"], "T": np.nan if point["T"] is None else point["T"],
                        "n_before": n_before, "n_after": n_after, "lam_bracket": lam_bracket,
                        "lam_state": point.get("lam_state", point["lam"]), "after_point": len(self.fh["points"])})
        if "trivial" in point:               # which eigenvalues the symmetries pin to 1 (indices)
            g.attrs["trivial_multipliers"] = np.asarray(point["trivial"], dtype=int)
        g.attrs.update(estimate or {})
        self.fh.flush()

    def retype_special(self, k, kind, estimate=None):
        """Special point k is a `kind`; its error estimate attributes replaced by `estimate`."""
        attrs = self.fh["special"][f"{k:06d}"].attrs
        attrs["type"] = kind
        for key in [key for key in attrs if key.startswith(ESTIMATE_KEYS)]:
            del attrs[key]
        attrs.update(estimate or {})
        self.fh.flush()

    def finish(self, reason):
        self.fh.attrs["complete"] = True
        self.fh.attrs["end_reason"] = reason
        self.fh.close()
        with h5py.File(self.partial, "r") as fh:     # read back through its checksums before it takes the name
            verify(fh, path=self.partial)
        os.replace(self.partial, self.path)

    def close(self):
        if self.fh.id.valid:
            self.fh.close()

    def discard(self):
        """A branch that never had a point leaves nothing behind."""
        had_points = len(self.fh["points"]) > 0
        self.close()
        if not had_points:
            os.remove(self.partial)


class BranchFollower:
    """The writer of a rank that runs a branch alongside its writing rank (fila continue
    -cont_ranks_per_branch): it writes nothing and keeps the counts the branch reads."""

    def __init__(self, resumed_points, special_count):
        self.resumed_points, self.special_count = resumed_points, special_count

    def add_point(self, point, values, measures, vector=None):
        pass

    def add_special(self, kind, point, values, vector, n_before, n_after, lam_bracket, estimate=None):
        self.special_count += 1

    def retype_special(self, k, kind, estimate=None):
        pass

    def finish(self, reason):
        pass

    def close(self):
        pass

    def discard(self):
        pass


def stored_fingerprint(path):
    """A finished branch file's fingerprint, after its data is read through its checksums (a rerun that
    skips it keeps it: ChecksumError if its bytes changed on disk)."""
    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise StateFileError(f"{path} is unreadable ({err}): remove it and rerun to compute it again") from None
    with fh:
        verify(fh, path=path)
        return fh.attrs.get("fingerprint")


def _stations(g):
    """The stored stations of a multiple-shooting orbit, if any."""
    return {"stations": g["stations"][()]} if "stations" in g else {}


def read_branch(path):
    """Points and special points of a branch file (complete or partial)."""
    with h5py.File(path, "r") as fh:
        meta = json.loads(fh.attrs["meta"])
        pts = []
        for k in sorted(fh["points"]):
            g = fh["points"][k]
            pts.append({**{a: g.attrs[a] for a in g.attrs}, "q": g["q"][()],
                        "eigenvalues": g["eigenvalues"][()] @ np.array([1, 1j]), **_stations(g)})
        special = []
        for k in sorted(fh["special"]):
            g = fh["special"][k]
            special.append({**{a: (v.decode() if isinstance(v, bytes) else v) for a, v in g.attrs.items()},
                            "q": g["q"][()], "vector": g["vector"][()],
                            "eigenvalues": g["eigenvalues"][()] @ np.array([1, 1j]), **_stations(g)})
        params = dict(fh["params"].attrs)
    return meta, params, pts, special
