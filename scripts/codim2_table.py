"""The codimension-two points of curves of fila continue -cont_codim2, one row each, with the curve's
range and its points' time-step error estimates (the largest).

    python scripts/codim2_table.py CURVE.h5 [CURVE2.h5 ...]
"""
import re
import sys

import h5py
import numpy as np

from fila_petsc.io.branch_file import read_branch


def order_of(options):
    """The map's BDF order from a file's options text (2 unless -orbit_order was given)."""
    m = re.search(r"^-orbit_order\s+(\d+)", options, re.M)
    return int(m.group(1)) if m else 2


def main(paths):
    print("| curve | kind | resolution | points | range | codimension-two point | fit errors | time-step error |")
    print("|---|---|---|---|---|---|---|---|")
    for path in paths:
        meta, params, pts, special = read_branch(path)
        with h5py.File(path, "r") as fh:
            options = fh.attrs["options"]
            errors = [fh["points"][k].attrs.get("crossing_error_estimate", np.nan) for k in fh["points"]]
        resolution = "steady" if meta["family"] == "steady" else (
            f"{meta['orbit_steps']} steps, BDF{order_of(options)}")
        a, b = meta["param"], meta["param2"]
        span = (f"{a} {min(p.lam for p in pts):.5g}–{max(p.lam for p in pts):.5g}, "
                f"{b} {min(p.lam2 for p in pts):.5g}–{max(p.lam2 for p in pts):.5g}")
        rows = [f"{sp['type']}: {b} = {float(sp['lam2']):.6f}, {a} = {float(sp['lam']):.4f}" for sp in special] or ["–"]
        fits = [f"{float(sp['lam_fit_error']):.1g}, {float(sp['lam2_fit_error']):.1g}" for sp in special] or ["–"]
        steps = [f"{float(sp['time_step_error']):.2g} in {sp['time_step_error_param']}" if "time_step_error" in sp
                 else "–" for sp in special] or [f"{np.nanmax(errors):.2g} (largest)" if np.isfinite(errors).any()
                                                 else "–"]
        for row, fit, step in zip(rows, fits, steps):
            print(f"| {path} | {meta['kind']} | {resolution} | {len(pts)} | {span} | {row} | {fit} | {step} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(sys.argv[1:])
