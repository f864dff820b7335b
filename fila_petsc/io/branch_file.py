"""One HDF5 file per branch (format fila_petsc/branch/1), written point by point.

The run writes PATH.partial and flushes after every point; a finished branch is renamed to PATH. A rerun
with the same PATH resumes from the points in PATH.partial. Layout: docs/hdf5_layout.md. A point's group
holds a Point (problems/point.py): its arrays as datasets, the rest as attributes (point_attributes); a
curve's (fila continue -cont_codim2) a CurvePoint.
"""
import datetime
import json
import os

import h5py
import numpy as np

from ..problems.point import CurvePoint, Point
from .hdf5 import PartialWriter, checksummed, open_partial, plain, unopenable, verify, versions, write_array_layout
from .identity import dumps

FORMAT = "fila_petsc/branch/1"
# the attributes of a special point's time-step error estimate (continuation/branches.py crossing_error)
ESTIMATE_KEYS = ("lam_error", "lam_coarser")
# a curve point's attributes that are fields of its CurvePoint of the same name (its critical value is
# stored as critical_re, critical_im)
CURVE_FIELDS = ("lam2", "free", "slope", "crossing", "crossing_tolerance", "crossing_error_estimate",
                "crossing_error_asymptotic", "crossing_error_note", "fold_fit_error", "fold_step", "n_unstable_other")


def _pairs(z):
    z = np.asarray(z, dtype=complex)
    return np.stack([z.real, z.imag], -1) if len(z) else np.zeros((0, 2))


class BranchWriter(PartialWriter):
    def __init__(self, path, meta, params, options_text, tau, identity, exempt=(), fence=None, layout=None):
        """identity: the run's fingerprint (io/identity.py); a resume refuses PATH.partial made with
        another one outside `exempt`. The attribute `points_done` is written after each point's data:
        a point or special point beyond it (a kill while writing) is dropped on resume. fence: called
        before every write, raising ClaimLost once the job's claim of PATH is no longer its own. layout:
        an array's (its states (M, N, 4)), stored as /array."""
        self.path, self.partial = path, path + ".partial"
        self.fh = None
        if os.path.exists(self.partial):
            self.fence = fence or (lambda: None)
            self.fh, private = open_partial(self.partial, FORMAT, identity, exempt)
            self._start(private, lambda: self._resume(identity), resumed=True)
        else:
            private = self._create(fence)
            self._start(private, lambda: self._header(meta, params, options_text, tau, identity, layout))

    def _header(self, meta, params, options_text, tau, identity, layout):
        fh = self.fh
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
        if layout is not None:
            write_array_layout(fh, layout)
        fh.create_group("points")
        fh.create_group("special")

    def _resume(self, identity):
        """The resumed copy: the points and special points beyond `points_done` dropped, what it keeps
        read through its checksums."""
        fh = self.fh
        done = int(fh.attrs["points_done"])
        for k in sorted(fh["points"]):
            if int(k) >= done:
                del fh["points"][k]
        for k in sorted(fh["special"]):
            if int(fh["special"][k].attrs.get("after_point", done + 1)) > done:
                del fh["special"][k]
        verify(fh, path=self.partial)
        fh.attrs["fingerprint"] = dumps(identity)

    @property
    def resumed_points(self):
        return [_point(self.fh["points"][k]) for k in sorted(self.fh["points"])]

    @property
    def special_count(self):
        return len(self.fh["special"])

    def add_point(self, point):
        """The Point `point` with its spectrum (`eigenvalues`) and what continuation attached to it; a
        CurvePoint with its critical vector."""
        with self.writing(keep=True) as fh:
            k = len(fh["points"])
            g = fh["points"].create_group(f"{k:06d}")
            g.create_dataset("q", data=point.q, **checksummed(point.q))
            if isinstance(point, CurvePoint) and point.vector is not None:
                g.create_dataset("vector", data=point.vector, **checksummed(point.vector))
            if point.stations is not None:           # multiple shooting: the orbit is its stations
                g.create_dataset("stations", data=point.stations, **checksummed(point.stations))
            values = _pairs(point.eigenvalues)
            g.create_dataset("eigenvalues", data=values, **checksummed(values))
            g.attrs.update(point_attributes(point))
            fh.attrs["points_done"] = k + 1

    def add_special(self, kind, state, lam, values, vector, n_before, n_after, lam_bracket, estimate=None):
        """A special point of type `kind` located at the parameter value `lam`, stored with `state` (a
        Point: the state found there, at its own parameter value, stored as lam_state), its spectrum
        `values` and critical `vector`; `estimate`: the located parameter's time-step error estimate
        (PeriodicBranch.crossing_error), stored as attributes, or None."""
        with self.writing(keep=True) as fh:
            k = len(fh["special"])
            g = fh["special"].create_group(f"{k:06d}")
            g.create_dataset("q", data=state.q, **checksummed(state.q))
            if state.stations is not None:
                g.create_dataset("stations", data=state.stations, **checksummed(state.stations))
            g.create_dataset("eigenvalues", data=_pairs(values), **checksummed(_pairs(values)))
            g.create_dataset("vector", data=vector, **checksummed(vector))
            g.attrs.update({"type": kind, "lam": lam, "T": np.nan if state.T is None else state.T,
                            "n_before": n_before, "n_after": n_after, "lam_bracket": lam_bracket,
                            "lam_state": state.lam, "after_point": len(fh["points"])})
            if state.trivial is not None:        # which eigenvalues the symmetries pin to 1 (indices)
                g.attrs["trivial_multipliers"] = np.asarray(state.trivial, dtype=int)
            g.attrs.update(estimate or {})

    def retype_special(self, k, kind, estimate=None):
        """Special point k is a `kind`; its error estimate attributes replaced by `estimate`."""
        with self.writing(keep=True) as fh:
            attrs = fh["special"][f"{k:06d}"].attrs
            attrs["type"] = kind
            for key in [key for key in attrs if key.startswith(ESTIMATE_KEYS)]:
                del attrs[key]
            attrs.update(estimate or {})

    def finish(self, reason):
        with self.writing() as fh:
            fh.attrs["complete"] = True
            fh.attrs["end_reason"] = reason
        self._rename_into_place()

    def discard(self):
        """A branch that never had a point leaves nothing behind (if its file is still this job's)."""
        had_points = len(self.fh["points"]) > 0
        self.close()
        if not had_points:
            self.fence()
            os.remove(self.partial)


class BranchFollower:
    """The writer of a rank that runs a branch alongside its writing rank (fila continue
    -cont_ranks_per_branch): it writes nothing and keeps the counts the branch reads."""

    def __init__(self, resumed_points, special_count):
        self.resumed_points, self.special_count = resumed_points, special_count

    def add_point(self, point):
        pass

    def add_special(self, kind, state, lam, values, vector, n_before, n_after, lam_bracket, estimate=None):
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
        raise unopenable(path, err, "remove it and rerun to compute it again") from None
    with fh:
        verify(fh, path=path)
        return fh.attrs.get("fingerprint")


def point_attributes(point):
    """The attributes of a point's group (docs/hdf5_layout.md): its parameter value, period (NaN: steady),
    step, Newton steps, unstable count and whether it is stable; a curve point's second parameter,
    critical value and how its relocation found it; the measures; the indices of the trivial
    multipliers and whether the spectrum is resolved, where known."""
    attrs = {"lam": point.lam, "T": np.nan if point.T is None else point.T, "ds": point.ds, "newton": point.newton,
             "n_unstable": point.n_unstable, "stable": point.n_unstable == 0}
    if isinstance(point, CurvePoint):
        attrs.update(critical_re=point.critical.real, critical_im=point.critical.imag)
        attrs.update({k: getattr(point, k) for k in CURVE_FIELDS if getattr(point, k) is not None})
    attrs.update(point.measures)
    if point.trivial is not None:
        attrs["trivial_multipliers"] = np.asarray(point.trivial, dtype=int)
    if point.spectrum_resolved is not None:
        attrs["spectrum_resolved"] = point.spectrum_resolved
    return attrs


def _point(g):
    """The Point of a point's group (a CurvePoint where it has a second parameter): its attributes
    besides the Point's fields are its measures."""
    a = {k: plain(v) for k, v in g.attrs.items()}
    fields = {"q": g["q"][()], "T": None if np.isnan(a["T"]) else float(a["T"]), "lam": float(a["lam"]),
              "stations": g["stations"][()] if "stations" in g else None, "ds": float(a["ds"]),
              "newton": int(a["newton"]), "n_unstable": int(a["n_unstable"]),
              "eigenvalues": g["eigenvalues"][()] @ np.array([1, 1j])}
    for k in ("T", "lam", "ds", "newton", "n_unstable", "stable"):       # stable: n_unstable == 0
        del a[k]
    if "trivial_multipliers" in a:
        fields["trivial"] = [int(k) for k in a.pop("trivial_multipliers")]
    if "spectrum_resolved" in a:
        fields["spectrum_resolved"] = bool(a.pop("spectrum_resolved"))
    if "lam2" not in a:
        return Point(**fields, measures=a)
    fields.update({k: a.pop(k) for k in CURVE_FIELDS if k in a})
    fields["critical"] = complex(a.pop("critical_re"), a.pop("critical_im"))
    fields["vector"] = g["vector"][()] if "vector" in g else None
    return CurvePoint(**fields, measures=a)


def read_branch(path):
    """The branch record `meta`, model parameters, points (Points; a curve's CurvePoints) and special
    points (dicts of their attributes and datasets) of a branch file (complete or partial)."""
    with h5py.File(path, "r") as fh:
        meta = json.loads(fh.attrs["meta"])
        pts = [_point(fh["points"][k]) for k in sorted(fh["points"])]
        special = []
        for k in sorted(fh["special"]):
            g = fh["special"][k]
            special.append({**{a: (v.decode() if isinstance(v, bytes) else v) for a, v in g.attrs.items()},
                            "q": g["q"][()], "vector": g["vector"][()],
                            "eigenvalues": g["eigenvalues"][()] @ np.array([1, 1j]),
                            **({"stations": g["stations"][()]} if "stations" in g else {})})
        params = dict(fh["params"].attrs)
    return meta, params, pts, special
