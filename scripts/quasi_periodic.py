"""Is a trajectory on a torus? Its two frequencies, the lines they explain, its section and rotation sense
(fila_petsc/attractors/torus.py), from a fila trajectory file (an IVP, a sweep point, an edge trajectory)
over a window of it; a JSON record and a figure (spectrum, section, tip path from above). Given several
files (a state continued in f by IVPs), one record each and a figure of the modulation's angle
360 fm/f1 and the section's extent against f.

  python scripts/quasi_periodic.py results/qp1_f138.h5 -t0 20 -o results/qp1_f138.json -figure results/qp1_f138.png
  python scripts/quasi_periodic.py results/qp1_f1*.h5 -t0 15 -o results/qp1_scan.json -figure results/qp1_scan.png
"""
import argparse
import json

import h5py
import numpy as np

from fila_petsc.attractors.classify import tip_spectrum
from fila_petsc.attractors.torus import rotation_sense, section_spacing, tip_section, torus_frequencies
from fila_petsc.io.hdf5 import versions


def analyse(path, t0, t1):
    with h5py.File(path, "r") as fh:
        t, tip = fh["trajectory/t"][()], fh["trajectory/tip"][()]
        params = {k: (v.decode() if isinstance(v, bytes) else v.item() if hasattr(v, "item") else v)
                  for k, v in fh["params"].attrs.items()}
    inside = (t >= t0) & (t <= (t1 if t1 > 0 else t[-1]))
    t, tip = t[inside], tip[inside]
    torus = torus_frequencies(t, tip)
    _, u, v, axes = tip_section(t, tip)
    gap, distinct = section_spacing(u, v) if len(u) > 2 else (None, len(u))
    record = {"file": path, "window": [float(t[0]), float(t[-1])], "params": params, "torus": torus,
              "counterclockwise_share": rotation_sense(t, tip),
              "section": {"cut": "azimuth 0" if axes[0] == "radius" else "y rising through its mean",
                          "axes": list(axes), "points": len(u), "distinct_at_1_percent": distinct,
                          "largest_angular_gap": gap,
                          "u_range": [float(u.min()), float(u.max())] if len(u) else None,
                          "v_range": [float(v.min()), float(v.max())] if len(u) else None},
              "versions": versions(),
              "units": {"window": "tau", "f1": "1/tau", "fm": "1/tau", "f": "1/tau", "resolution": "1/tau",
                        "residual": "1/tau", "share": "of the tip signal's power", "u_range": "a", "v_range": "a",
                        "largest_angular_gap": "rad"}}
    return record, (t, tip, u, v)


def figure(record, data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t, tip, u, v = data
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    freqs, power = tip_spectrum(t, tip)
    ax[0].semilogy(freqs, power / power.max(), lw=0.8)
    torus = record["torus"]
    if torus:
        for line in torus["lines"][:8]:
            ax[0].annotate(f"({line['n1']},{line['n2']})", (line["f"], line["share"] / max(
                entry["share"] for entry in torus["lines"])), fontsize=7)
        ax[0].set_title(f"f1 = {torus['f1']:.4f}, fm = {torus['fm']:.4f} /tau; {100 * torus['explained']:.1f} % "
                        "of the power", fontsize=9)
    ax[0].set_xlim(0, 4 * (torus["f1"] if torus else freqs[np.argmax(power)]))
    ax[0].set_ylim(1e-8, 2)
    ax[0].set_xlabel("frequency [1/tau]")
    ax[0].set_ylabel("tip power (relative)")
    ax[1].plot(u, v, ".", ms=2)
    sec = record["section"]
    ax[1].set_xlabel(f"tip {sec['axes'][0]} [a]")
    ax[1].set_ylabel(f"tip {sec['axes'][1]} [a]")
    ax[1].set_title(f"section at {sec['cut']}: {sec['points']} crossings, "
                    f"{record['section']['distinct_at_1_percent']} distinct at 1 %", fontsize=9)
    ax[2].plot(tip[:, 0], tip[:, 1], lw=0.3)
    ax[2].set_aspect("equal")
    ax[2].set_xlabel("tip x [a]")
    ax[2].set_ylabel("tip y [a]")
    p = record["params"]
    ax[2].set_title(f"(kappa0, beta, f) = ({p['kappa0']:.4g}, {p['beta']:g}, {p['f']:g}); "
                    f"t = {record['window'][0]:g}-{record['window'][1]:g} tau", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def scan_figure(records, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = sorted((r["params"]["f"], r) for r in records)
    f = [x for x, _ in rows]
    angle = [360 * r["torus"]["fm"] / r["torus"]["f1"] if r["torus"] else np.nan for _, r in rows]
    extent = [r["section"]["u_range"][1] - r["section"]["u_range"][0] if r["section"]["u_range"] else np.nan
              for _, r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(f, angle, "o-")
    ax[0].set_xlabel("f")
    ax[0].set_ylabel("360 fm / f1 [deg]")
    ax[1].plot(f, extent, "o-")
    ax[1].set_xlabel("f")
    ax[1].set_ylabel(f"section extent in tip {rows[0][1]['section']['axes'][0]} [a]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def summary_line(record):
    torus, sec = record["torus"], record["section"]
    return (f"{record['file']}: t = {record['window'][0]:g}-{record['window'][1]:g} tau; " +
            (f"f1 = {torus['f1']:.5f} /tau (T1 = {1 / torus['f1']:.5f} tau), fm = {torus['fm']:.5f} /tau "
             f"(Tm = {1 / torus['fm']:.4f} tau), fm/f1 = {torus['fm'] / torus['f1']:.5f}; lines at n1 f1 + n2 fm "
             f"carry {100 * torus['explained']:.2f} % of the power (resolution {torus['resolution']:.3g} /tau)"
             if torus else "one frequency only") +
            f"; section at {sec['cut']}: {sec['points']} points, {sec['distinct_at_1_percent']} distinct at 1 %; "
            f"counterclockwise {100 * record['counterclockwise_share']:.1f} % of the time")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trajectories", nargs="+")
    ap.add_argument("-t0", type=float, default=0.0, help="window start [tau]")
    ap.add_argument("-t1", type=float, default=-1.0, help="window end [tau] (-1: the trajectory's end)")
    ap.add_argument("-o", help="JSON record (a list of them for several files)")
    ap.add_argument("-figure", help="PNG")
    a = ap.parse_args()
    analysed = [analyse(path, a.t0, a.t1) for path in a.trajectories]
    for record, _ in analysed:
        print(summary_line(record))
    if a.o:
        with open(a.o, "w") as fh:
            json.dump(analysed[0][0] if len(analysed) == 1 else [r for r, _ in analysed], fh, indent=1)
    if a.figure:
        if len(analysed) == 1:
            figure(*analysed[0], a.figure)
        else:
            scan_figure([r for r, _ in analysed], a.figure)


if __name__ == "__main__":
    main()
