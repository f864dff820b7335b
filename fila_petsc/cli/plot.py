"""`fila plot [trajectory] FILE [-o PNG]`: snapshots from two views and the tip path of an IVP file."""
import json
import sys

import h5py
import numpy as np

from ..states.recurrence import estimate_period

WHATS = ("trajectory",)


def plot_trajectory(path, out, n_snapshots=12):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with h5py.File(path, "r") as fh:
        tr = fh["trajectory"]
        t, Y, tip = tr["t"][()], tr["centres"][()], tr["tip"][()]
        params = dict(fh["params"].attrs)
    if len(t) == 0:
        raise ValueError(f"{path}: the trajectory has no frames")
    last = t[-1]
    quarter = t >= last - 0.25 * (last - t[0])
    period = estimate_period(t[quarter], tip[quarter])
    # snapshots over the last period if the end recurs, else over the last quarter of the run
    window = t >= last - period if period else quarter
    picks = np.unique(np.linspace(np.argmax(window), len(t) - 1, n_snapshots).astype(int))
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.6))
    cmap = plt.get_cmap("Greys")
    for k, i in enumerate(picks):
        c = cmap(0.3 + 0.7 * k / max(1, len(picks) - 1))      # later times darker
        ends = np.vstack([[0, 0, 0], Y[i], tip[i]])
        ax[0].plot(ends[:, 0], ends[:, 2], color=c, lw=1.5)
        ax[1].plot(ends[:, 1], ends[:, 2], color=c, lw=1.5)
    for a, lab in zip(ax[:2], ["x", "y"]):
        a.axhline(0, color="k", lw=3)
        a.set_xlabel(f"{lab} / a")
        a.set_ylabel("z / a")
        a.set_aspect("equal")
        span = f"one period T = {period:.4f} tau" if period else f"t in [{t[picks[0]]:.2f}, {last:.2f}] tau"
        a.set_title(f"({lab}, z) view, {span}")
    sc = ax[2].scatter(tip[:, 0], tip[:, 1], c=t, s=3, cmap="viridis")
    ax[2].set_aspect("equal")
    ax[2].set_xlabel("tip x / a")
    ax[2].set_ylabel("tip y / a")
    ax[2].set_title("tip path (top view)")
    fig.colorbar(sc, ax=ax[2], label="t / tau")
    title = ", ".join(f"{k} = {params[k]!s}" for k in ("N", "f", "kappa0", "beta", "frame", "mobility")
                      if k in params)
    fig.suptitle(f"{path}: {title}")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(args):
    args = list(args)
    out = None
    if "-o" in args:
        i = args.index("-o")
        if i + 1 >= len(args):
            print("fila plot: -o needs a path", file=sys.stderr)
            return 2
        out = args[i + 1]
        del args[i:i + 2]
    if args and args[0] in WHATS:
        args = args[1:]
    if len(args) != 1:
        print("usage: fila plot [trajectory] FILE [-o PNG]", file=sys.stderr)
        return 2
    path = args[0]
    try:
        with h5py.File(path, "r") as fh:
            fmt = fh.attrs.get("format", "")
    except OSError as err:
        print(f"fila plot: cannot open {path}: {err}", file=sys.stderr)
        return 1
    if "trajectory" not in str(fmt):
        print(f"fila plot: {path} is not a fila trajectory file (format {fmt!r})", file=sys.stderr)
        return 1
    out = out or path.rsplit(".", 1)[0] + ".png"
    plot_trajectory(path, out)
    print(json.dumps({"figure": out}))
    return 0
