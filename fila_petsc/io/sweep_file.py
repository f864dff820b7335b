"""The phase map of a sweep: one row per grid point, written atomically (tmp + rename) by rank 0.

Each point's own file (PATH.points/pNNNNN.h5, a fila trajectory file of its last classification window)
is the durable record; the map is rebuilt from them at the end of every run. Layout: docs/hdf5_layout.md.
"""
import datetime
import json

import h5py
import numpy as np

from .hdf5 import checksummed, versions
from .storage import write_whole

FORMAT = "fila_petsc/phase_map/1"
COLUMNS = {"kappa0": "rad", "beta": "-", "f": "K_B/L^2", "confidence": "-", "period": "tau",
           "period2": "tau (quasi-periodic: the second period; else nan)", "t_end": "tau", "settled": "-",
           "spread": "L (largest tip range over the window)", "wall_s": "s", "steps": "-", "tau": "code time",
           "level": "- (0: a grid point; k: added by the k-th level of -sweep_refine)",
           "dt": "tau (the finest time step the point ran)",
           "dt_resolved": "- (1: the last two time steps settled into the same state; 0: they did not; "
                          "nan: not checked: steady, unsettled, or -sweep_dt_halvings 0)",
           "seed": "- (the start's seed: -ivp_seed, + 1, ... over -sweep_starts)",
           "spacing": "a (an array's closest bases; nan: one filament)"}


def write_map(path, rows, swept, options_text, settings, complete):
    """rows: dicts with the COLUMNS keys plus 'label' and 'point_file'; swept: names of the grid axes;
    complete: every grid point is in rows (a stopped run writes the map of its finished points)."""
    write_whole(path, lambda fh: _map_file(fh, rows, swept, options_text, settings, complete))


def _map_file(fh, rows, swept, options_text, settings, complete):
    fh.attrs["format"] = FORMAT
    fh.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    fh.attrs["options"] = options_text
    fh.attrs["versions"] = json.dumps(versions())
    fh.attrs["settings"] = json.dumps(settings)
    fh.attrs["swept"] = json.dumps(swept)
    fh.attrs["complete"] = bool(complete)
    fh.attrs["units"] = json.dumps(COLUMNS)
    for name in COLUMNS:
        column = np.array([r[name] for r in rows], dtype=float)
        fh.create_dataset(name, data=column, **checksummed(column))
    for name, width in (("label", 48), ("point_file", 256)):
        column = np.array([r[name] for r in rows], dtype=f"S{width}")
        fh.create_dataset(name, data=column, **checksummed(column))


def read_map(path):
    """(rows as a dict of arrays, attrs) of a phase-map file."""
    with h5py.File(path, "r") as fh:
        if fh.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a fila phase map (format {fh.attrs.get('format')!r})")
        # maps written before -sweep_refine have no level column (all their points are grid points),
        # before the time-step check no dt columns
        n = len(fh["f"])
        data = {name: fh[name][()] if name in fh else np.zeros(n) if name == "level" else np.full(n, np.nan)
                for name in COLUMNS}
        data["label"] = np.array([s.decode() for s in fh["label"][()]])
        data["point_file"] = np.array([s.decode() for s in fh["point_file"][()]])
        attrs = {k: (json.loads(fh.attrs[k]) if k in ("settings", "swept", "units", "versions") else fh.attrs[k])
                 for k in fh.attrs}
    return data, attrs
