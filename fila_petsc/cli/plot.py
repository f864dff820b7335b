"""`fila plot`: pictures of result files.

  fila plot [trajectory] IVP.h5 [-o PNG]          snapshots (two views, over the tip's last return) and
                                                 the tip path
  fila plot spectrum SPECTRUM.h5 [-o PNG]        eigenvalues (real and imaginary parts) against the
                                                 swept parameter of a sweep (-fil_f a:b:step, ...)
  fila plot bifurcation BRANCH.h5[=NAME] [BRANCH2.h5[=NAME] ...] [-o PNG]
                                                 mean bending energy against the parameter, stable solid,
                                                 unstable dashed, special points marked, one colour per
                                                 branch; and the leading eigenvalue or Floquet exponent
  fila plot phase MAP.h5 [-o PNG]                the phase map of fila sweep: one colour per state over the
                                                 grid (f across), hollow where unsettled at the time cap
                                                 or not resolved in the time step
  fila plot curve CURVE.h5[=NAME] [CURVE2.h5[=NAME] ...] [MAP.h5] [-o PNG]
                                                 curves of fila continue -cont_codim2 in the plane of their
                                                 two parameters (f across), codimension-two points marked
                                                 with their values; over a phase map of fila sweep if given
  fila plot frequency BRANCH.h5 [BRANCH2.h5 ...] [-o PNG]
                                                 frequency 1/T of periodic branches against their parameter
  fila plot mu IVP.h5 [IVP2.h5 ...] [-o PNG]     the off-plane component of the material vector mu over
                                                 time: max over segments of |mu - (mu . y) y|, zero
                                                 while the filament stays in its (x, z) rest plane
  fila plot lags ARRAY_IVP.h5 [-o PNG]           an array's phase lags over time: each filament's lead on
                                                 filament 0 (periods) each time filament 0's tip crosses
                                                 its section, and filament 0's period (locking as it happens)
  fila plot animation IVP.h5 [-o MP4|GIF]        the last period (or last quarter) from two views: MP4
                                                 (H.264) if ffmpeg is installed, else a GIF, said on stderr
  fila plot shapes STEADY.h5 [-o PNG]            the centrelines of a sweep of steady states in the
                                                 (x, z) and (y, z) views, coloured by the swept parameter
  fila plot eigenvector SPECTRUM.h5 [-k K] [-c C] [-point P] [-o PNG]
                                                 eigenvector K of point P drawn as the real combinations
                                                 c (x1 + x2)/2 and c (x1 - x2)/2i of the conjugate pair,
                                                 applied to the steady state as orientation increments

Every input is checked before anything is drawn: a missing, unreadable or foreign file, a file of another
kind, or an index out of range ends with one line on stderr,
  fila plot KIND: FILE: what is wrong (what is expected or allowed)
and status 2 (1 when the figure cannot be written, and for a steady branch given to `frequency`).
"""
import json
import os
import subprocess
import sys

import numpy as np

from ..io.hdf5 import FileReadError, read_array_layout, read_attrs, read_layout, read_points, read_trajectory
from ..model.array import ArrayLayout
from ..model.locking import lag_history


WHATS = ("trajectory", "eigenvector", "spectrum", "bifurcation", "phase", "frequency", "mu", "animation", "shapes",
         "curve", "lags")
MULTI = ("bifurcation", "frequency", "mu", "curve")
NAMED = ("bifurcation", "curve")          # FILE.h5=NAME: the name in the legend
TRAJECTORY, POINTS, BRANCH, PHASE_MAP = ("fila_petsc/trajectory/1", "fila_petsc/points/1", "fila_petsc/branch/1",
                                         "fila_petsc/phase_map/1")
KINDS = {TRAJECTORY: "trajectory file of fila ivp, sweep or bisect", POINTS: "points file of fila steady, "
         "spectrum or orbit", BRANCH: "branch file of fila continue", PHASE_MAP: "phase map of fila sweep"}
INPUT = {"trajectory": TRAJECTORY, "mu": TRAJECTORY, "animation": TRAJECTORY, "lags": TRAJECTORY, "eigenvector": POINTS,
         "spectrum": POINTS, "shapes": POINTS, "bifurcation": BRANCH, "frequency": BRANCH, "phase": PHASE_MAP,
         "curve": (BRANCH, PHASE_MAP)}
STATE_COLOURS = {"steady": "0.55", "whirling": "tab:blue", "in-plane beating": "tab:orange",
                 "off-plane beating": "tab:green", "P1": "tab:red", "P2": "tab:purple",
                 "quasi-periodic": "tab:cyan", "other": "black", "failed": "magenta"}


class PlotError(ValueError):
    """An input (or output) a figure cannot be made of: 'FILE: what is wrong (expected)', and an exit status."""

    def __init__(self, path, problem, expected="", status=2):
        super().__init__(f"{path}: {problem}" + (f" ({expected})" if expected else ""))
        self.status = status


def stability_runs(stable):
    """(slice, line style, first) for each run of a branch's segments between points: solid where both
    ends are stable, dashed where not; the slices overlap at the joins, so the line is unbroken."""
    seg = stable[:-1] & stable[1:]
    start = 0
    for k in range(1, len(seg) + 1):
        if k == len(seg) or seg[k] != seg[start]:
            yield slice(start, k + 1), "-" if seg[start] else "--", start == 0
            start = k

def one_line(err):
    return " ".join(str(err).split())


def expected(formats):
    return "expected " + " or ".join(f"a {KINDS[f]}, format {f}" for f in formats)


def open_checked(path, formats):
    """(the format, the attributes) of a result file that exists, is HDF5 and has one of formats; else
    PlotError."""
    if not os.path.exists(path):
        raise PlotError(path, "no such file", expected(formats))
    if os.path.isdir(path):
        raise PlotError(path, "is a directory", expected(formats))
    if not os.access(path, os.R_OK):
        raise PlotError(path, "not readable (permission denied)", expected(formats))
    try:
        attrs = read_attrs(path)
    except FileReadError as err:
        raise PlotError(path, err.problem, expected(formats)) from None
    fmt = str(attrs.get("format", ""))
    if fmt not in formats:
        found = (f"is a {KINDS[fmt]}, format {fmt}" if fmt in KINDS else f"has format {fmt!r}" if fmt
                 else "has no format attribute: not a fila result file")
        raise PlotError(path, found, expected(formats))
    return fmt, attrs


def _need(layout, path, names, what):
    for name in names:
        if name not in layout:
            raise PlotError(path, f"has no {name}", f"expected a complete {what}")


def _members(layout, group):
    """The names of the members of `group` in a read_layout listing, sorted."""
    prefix = group + "/"
    return sorted(name[len(prefix):] for name in layout if name.startswith(prefix) and "/" not in name[len(prefix):])


def check_input(kind, path, k=0, point=0):
    """Raise PlotError unless path is an input that plot `kind` can draw (-k K and -point P for eigenvector).
    Returns the swept parameter of a branch file, else None."""
    fmt, attrs = open_checked(path, INPUT[kind] if isinstance(INPUT[kind], tuple) else (INPUT[kind],))
    what = KINDS[fmt]
    layout = read_layout(path)
    if fmt == TRAJECTORY:
        _need(layout, path, ["params", "trajectory/t", "trajectory/centres", "trajectory/tip", "trajectory/q"], what)
        if layout["trajectory/t"][0] == 0:
            raise PlotError(path, "the trajectory has no frames", "expected at least one output frame")
        if kind == "lags" and read_array_layout(path) is None:
            raise PlotError(path, "one filament's trajectory", "expected an array's (fila ivp -array_*)")
    elif fmt == PHASE_MAP:
        _need(layout, path, ["label", "f", "settled"], what)
    elif fmt == BRANCH:
        _need(layout, path, ["params", "points", "special"], what)
        if "meta" not in attrs:
            raise PlotError(path, "has no meta attribute", f"expected a complete {what}")
        n = len(_members(layout, "points"))
        if n < 2:
            raise PlotError(path, f"the branch has {n} point{'s' * (n != 1)}", "at least 2 are needed to draw it")
        meta = json.loads(attrs["meta"])
        if (meta["branch"] == "codim2") != (kind == "curve"):
            raise PlotError(path, "is a curve of fila continue -cont_codim2" if kind != "curve" else
                            f"is a {meta['branch']} branch", "expected a curve: fila plot curve" if kind != "curve"
                            else "fila plot curve draws curves of -cont_codim2; a branch: fila plot bifurcation")
        return meta["param"] if kind != "curve" else "/".join(sorted((meta["param"], meta["param2"])))
    elif kind == "eigenvector":
        _need(layout, path, ["points"], what)
        n = len(_members(layout, "points"))
        if not 0 <= point < n:
            raise PlotError(path, f"-point {point} is out of range: the file has {n} point{'s' * (n != 1)}",
                            f"allowed 0..{n - 1}" if n else "no point to draw")
        g = f"points/{point:06d}"
        if f"{g}/eigenvectors" not in layout or f"{g}/q" not in layout:
            raise PlotError(path, f"point {point} has no eigenvectors",
                            "expected a converged point of fila spectrum")
        nev = min(layout[f"{g}/eigenvectors"][0], layout[f"{g}/eigenvalues"][0])
        if not 0 <= k < nev:
            raise PlotError(path, f"-k {k} is out of range: the file has {nev} eigenvectors"
                            + (f" at point {point}" if n > 1 else ""), f"allowed 0..{nev - 1}")
    elif kind == "spectrum":
        _need(layout, path, ["points"], what)
        n = sum(f"points/{name}/eigenvalues" in layout for name in _members(layout, "points"))
        if n < 2:
            raise PlotError(path, f"{n} converged point{'s' * (n != 1)} with eigenvalues",
                            "a spectrum plot needs a sweep of at least two; one point: fila plot eigenvector")
    elif kind == "shapes":
        _need(layout, path, ["points"], what)
        if not any(f"points/{name}/q" in layout for name in _members(layout, "points")):
            raise PlotError(path, "no converged steady states", "expected a file of fila steady")
    return None


def last_period_frames(t, tip, n):
    """Up to n frame indices over the last period of a trajectory if its end recurs (shortest recurrence),
    else over its last quarter; and that period (tau) or None."""
    from ..attractors.classify import signal_period
    quarter = t >= t[-1] - 0.25 * (t[-1] - t[0])
    period = signal_period(t[quarter], tip[quarter], 0.03)
    first = np.argmax(t >= t[-1] - period) if period else np.argmax(quarter)
    return np.unique(np.linspace(first, len(t) - 1, n).astype(int)), period


def point_params(point):
    """FilamentParams of a point of a points file (read_points)."""
    from ..model.params import FilamentParams
    return FilamentParams(**point["params"])


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")            # files only, no display
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, out):
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=110)
    except (OSError, ValueError) as err:
        raise PlotError(out, f"cannot write the figure: {one_line(err)}", status=1) from None
    finally:
        plt.close(fig)
    return out


def filaments(path, Y, tip):
    """Each filament's centres (frames, N, 3) and tip (frames, 3) with its base point (3,): one for a
    filament's file, M for an array's (its frames carry a filament axis)."""
    layout = read_array_layout(path)
    if layout is None:
        return [(Y, tip, np.zeros(3))]
    return [(Y[:, m], tip[:, m], np.array([x, y, 0.0])) for m, (x, y) in enumerate(layout[0])]


def plot_trajectory(path, out, n_snapshots=12):
    plt = _pyplot()

    params, trajectory = read_trajectory(path, ("t", "centres", "tip"))
    t, Y, tip = trajectory["t"], trajectory["centres"], trajectory["tip"]
    if len(t) == 0:
        raise PlotError(path, "the trajectory has no frames", "expected at least one output frame")
    last = t[-1]
    drawn = filaments(path, Y, tip)
    picks, period = last_period_frames(t, drawn[0][1], n_snapshots)      # an array: its first filament's
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.6))
    cmap = plt.get_cmap("Greys")
    for k, i in enumerate(picks):
        c = cmap(0.3 + 0.7 * k / max(1, len(picks) - 1))      # later times darker
        for Ym, tipm, base in drawn:
            ends = np.vstack([base, Ym[i], tipm[i]])
            ax[0].plot(ends[:, 0], ends[:, 2], color=c, lw=1.5)
            ax[1].plot(ends[:, 1], ends[:, 2], color=c, lw=1.5)
    for a, lab in zip(ax[:2], ["x", "y"]):
        a.axhline(0, color="k", lw=3)
        a.set_xlabel(f"{lab} / a")
        a.set_ylabel("z / a")
        a.set_aspect("equal")
        # the tip's last return: a period for an orbit, a near-return for a quasi-periodic state
        span = f"last return, {period:.4f} tau" if period else f"t in [{t[picks[0]]:.2f}, {last:.2f}] tau"
        a.set_title(f"({lab}, z) view, {span}")
    for _, tipm, _ in drawn:
        sc = ax[2].scatter(tipm[:, 0], tipm[:, 1], c=t, s=3, cmap="viridis")
    ax[2].set_aspect("equal")
    ax[2].set_xlabel("tip x / a")
    ax[2].set_ylabel("tip y / a")
    ax[2].set_title("tip path (top view)")
    fig.colorbar(sc, ax=ax[2], label="t / tau")
    title = ", ".join(f"{k} = {params[k]!s}" for k in ("N", "f", "kappa0", "beta", "frame", "mobility")
                      if k in params)
    fig.suptitle(f"{path}: {title}")
    return _save(plt, fig, out)


def plot_eigenvector(path, out, k=0, c=5.0, point=0):
    plt = _pyplot()
    from ..model.filament import Filament

    chosen = read_points(path)[1][point]
    params = point_params(chosen)
    q, lam, V = (chosen["data"][name] for name in ("q", "eigenvalues", "eigenvectors"))
    fil = Filament(params)
    x = V[k] / np.linalg.norm(V[k])
    shapes = {"steady state": q, f"+c Re x (c = {c:g})": fil.perturb(q, c * x.real),
              f"+c Im x (c = {c:g})": fil.perturb(q, c * x.imag)}
    fig, ax = plt.subplots(1, 2, figsize=(9, 4.6))
    for (label, s), style in zip(shapes.items(), ["k-", "C0-", "C3--"]):
        Y = np.vstack([[0, 0, 0], fil.positions(s), fil.tip(s)])
        ax[0].plot(Y[:, 0], Y[:, 2], style, label=label)
        ax[1].plot(Y[:, 1], Y[:, 2], style)
    for a, lab in zip(ax, ["x", "y"]):
        a.axhline(0, color="k", lw=3)
        a.set_aspect("equal")
        a.set_xlabel(f"{lab} / a")
        a.set_ylabel("z / a")
    ax[0].legend(fontsize=8)
    fig.suptitle(f"{path}: eigenvalue {k} = {lam[k, 0]:+.4f} {lam[k, 1]:+.4f}i (1/tau); f = {params.f:g}, "
                 f"kappa0 = {params.kappa0:.4g}, beta = {params.beta:g}")
    return _save(plt, fig, out)


def plot_spectrum(path, out):
    plt = _pyplot()

    rows = [({k: pt["params"][k] for k in ("f", "kappa0", "beta")}, pt["data"]["eigenvalues"])
            for pt in read_points(path)[1] if "eigenvalues" in pt["data"]]
    if len(rows) < 2:
        raise PlotError(path, f"{len(rows)} converged point{'s' * (len(rows) != 1)} with eigenvalues",
                        "a spectrum plot needs a sweep of at least two; one point: fila plot eigenvector")
    swept = [k for k in ("f", "kappa0", "beta") if len({r[0][k] for r in rows}) > 1] or ["f"]
    x = np.array([r[0][swept[0]] for r in rows])
    nev = min(len(r[1]) for r in rows)
    lam = np.array([r[1][:nev] for r in rows])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for k in range(nev):
        ax[0].plot(x, lam[:, k, 0], ".", ms=4, label=f"#{k + 1}")
        ax[1].plot(x, np.abs(lam[:, k, 1]), ".", ms=4)
    ax[0].axhline(0, color="k", lw=0.8)
    ax[0].set_ylabel("Re lambda  [1/tau]")
    ax[1].set_ylabel("|Im lambda|  [1/tau]")
    for a in ax:
        a.set_xlabel(swept[0] + (" [K_B/L^2]" if swept[0] == "f" else ""))
    ax[0].legend(fontsize=8)
    fixed = {k: rows[0][0][k] for k in ("f", "kappa0", "beta") if k != swept[0]}
    fig.suptitle(f"{path}: rightmost steady eigenvalues, " + ", ".join(f"{k} = {v:.4g}" for k, v in fixed.items()))
    return _save(plt, fig, out)


def plot_bifurcation(paths, out):
    plt = _pyplot()
    from ..continuation.branch import reclassify
    from ..io.branch_file import read_branch
    from ..spectra.floquet import split_trivial

    fig, ax = plt.subplots(1, 2, figsize=(12, 4.6))
    markers = {"hopf": "o", "fold": "s", "branch point": "^", "torus": "D", "period doubling": "v",
               "symmetry breaking": "<"}
    for c, item in enumerate(paths):
        path, _, name = item.partition("=")          # BRANCH.h5=name: the state's name in the legend
        meta, params, pts, special = read_branch(path)
        lam = np.array([p.lam for p in pts])
        E = np.array([p.measures["mean_bending_energy"] for p in pts])
        stable = np.array([p.n_unstable == 0 for p in pts])
        periodic = meta["branch"] == "periodic"
        lead = []
        for p in pts:
            z = p.eigenvalues
            if periodic:          # the largest multiplier besides the trivial one(s)
                z = split_trivial(z, int(p.measures.get("n_trivial", 1)), p.trivial)[1]
                resolved = p.spectrum_resolved in (None, True)      # None: not recorded
                lead.append(np.log(np.max(np.abs(z))) / p.T if len(z) and resolved else np.nan)
            else:
                lead.append(np.max(z.real))
        color = f"C{c}"
        kind = meta["branch"] + (f" ({meta['hopf_mode']} wave from Hopf)" if periodic and meta.get("special", -1) >= 0
                                 else "")
        label = f"{name or kind}: " + ", ".join(f"{k} = {params[k]:.4g}" for k in ("f", "kappa0", "beta")
                                                 if k != meta["param"] and (k != "f" or meta["param"] == "spacing"))
        if np.isnan(lead).any():
            label += " (unresolved multipliers omitted)"
        for sl, style, first in stability_runs(stable):
            ax[0].plot(lam[sl], E[sl], style, color=color, label=label if first else None)
            ax[1].plot(lam[sl], np.array(lead)[sl], style, color=color)
        for sp in special:
            i = min(int(sp["after_point"]), len(pts) - 1)
            sp_type = reclassify(meta, pts, sp)
            ax[0].plot(sp["lam"], E[i], markers.get(sp_type, "x"), color="k", ms=7, mfc="none")
            ax[0].annotate(sp_type, (sp["lam"], E[i]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    name = meta["param"]
    unit = {"f": " [K_B/L^2]", "kappa0": " [rad]", "beta": "", "spacing": " [a] (an array's closest bases)"}[name]
    ax[0].set_xlabel(name + unit)
    ax[0].set_ylabel("mean bending energy [K_B/L]")
    ax[1].set_xlabel(name + unit)
    ax[1].set_ylabel("leading eigenvalue Re / Floquet exponent [1/tau]")
    ax[1].axhline(0, color="k", lw=0.8)
    ax[0].legend(fontsize=7)
    fig.suptitle("stable solid, unstable dashed; special points marked")
    return _save(plt, fig, out)


def plot_phase(path, out):
    from ..io.sweep_file import read_map
    plt = _pyplot()
    data, attrs = read_map(path)
    others = [k for k in attrs["swept"] if k != "f"]
    ykey = others[0] if others else ("kappa0" if np.ptp(data["kappa0"]) > 0 else "beta")
    units = {"kappa0": "kappa0 [rad]", "beta": "beta", "f": "f [K_B/L^2]"}
    fig, ax = plt.subplots(figsize=(8, 4.8))
    draw_map(ax, data, "f", ykey)
    ax.set_xlabel(units["f"])
    ax.set_ylabel(units.get(ykey, ykey))
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    title = ("state reached from the perturbed upright filament\n(hollow: unsettled at the time cap or not "
             "resolved in the time step)")
    ax.set_title(title + ("" if attrs.get("complete", True) else "; INCOMPLETE map"), fontsize=9)
    return _save(plt, fig, out)


def plot_curve(paths, out):
    """Curves of special points in (f, the other parameter), codimension-two points marked with their
    values and error estimates; phase maps among the inputs drawn underneath, faint."""
    from ..io.branch_file import read_branch
    from ..io.sweep_file import read_map
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.5, 5))
    curves, maps = [], []
    for item in paths:
        path, _, name = item.partition("=")
        if read_attrs(path)["format"] == PHASE_MAP:
            maps.append(path)
        else:
            curves.append((path, name))
    if not curves:
        raise PlotError(paths[0], "no curve among the inputs", "expected at least one curve of fila continue -cont_codim2")
    meta = read_branch(curves[0][0])[0]
    # f across when it is one of the two parameters, else the first
    across = "f" if "f" in (meta["param"], meta["param2"]) else meta["param"]
    other = meta["param2"] if meta["param"] == across else meta["param"]
    units = {"kappa0": "kappa0 [rad]", "beta": "beta", "f": "f [K_B/L^2]"}
    for path in maps:
        draw_map(ax, read_map(path)[0], across, other, size=40.0, alpha=0.35)
    for c, (path, name) in enumerate(curves):
        meta, _, pts, special = read_branch(path)
        xy = {meta["param"]: np.array([p.lam for p in pts]), meta["param2"]: np.array([p.lam2 for p in pts])}
        ax.plot(xy[across], xy[other], color=f"C{c}", lw=2,
                label=name or f"{meta['kind']} curve ({os.path.basename(path)})")
        for sp in special:
            at = {meta["param"]: float(sp["lam"]), meta["param2"]: float(sp["lam2"])}
            ax.plot(at[across], at[other], "*", color=f"C{c}", mec="k", ms=12)
            ax.annotate(f"{sp['type']}: {other} = {at[other]:.5g}, {across} = {at[across]:.5g}", (at[across], at[other]),
                        textcoords="offset points", xytext=(8, 6 + 11 * c), fontsize=7, color=f"C{c}")
    ax.set_xlabel(units[across])
    ax.set_ylabel(units[other])
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax.set_title("special points followed in two parameters (fila continue -cont_codim2)", fontsize=9)
    return _save(plt, fig, out)


def draw_map(ax, data, xkey, ykey, size=60.0, alpha=1.0):
    """The points of a phase map (read_map) in (xkey, ykey), one colour per state, hollow where
    unsettled or not resolved in the time step, those -sweep_refine added smaller at each level."""
    sizes = size * 0.45 ** data["level"]
    for label, colour in STATE_COLOURS.items():
        sel = data["label"] == label
        if not sel.any():
            continue
        settled = sel & (data["settled"] > 0) & (data["dt_resolved"] != 0)
        ax.scatter(data[xkey][settled], data[ykey][settled], s=sizes[settled], c=colour, marker="s", alpha=alpha,
                   linewidths=0, label=f"{label} ({sel.sum()})")
        loose = sel & ~settled
        if loose.any():
            ax.scatter(data[xkey][loose], data[ykey][loose], s=sizes[loose], facecolors="none", edgecolors=colour,
                       marker="s", alpha=alpha)


def plot_shapes(path, out):
    plt = _pyplot()
    from ..model.filament import Filament
    shapes = []
    for pt in read_points(path)[1]:
        if "q" not in pt["data"]:
            continue
        p = point_params(pt)
        fil = Filament(p)
        shapes.append((p, np.vstack([[0, 0, 0], fil.positions(pt["data"]["q"]), fil.tip(pt["data"]["q"])])))
    if not shapes:
        raise PlotError(path, "no converged steady states", "expected a file of fila steady")
    swept = [k for k in ("f", "kappa0", "beta") if len({getattr(p, k) for p, _ in shapes}) > 1] or ["f"]
    values = np.array([getattr(p, swept[0]) for p, _ in shapes])
    norm = plt.Normalize(values.min(), values.max())
    cmap = plt.get_cmap("viridis")
    views = ["x", "y"] if any(np.abs(Y[:, 1]).max() > 0 for _, Y in shapes) else ["x"]   # planar: one view
    fig, ax = plt.subplots(1, len(views), figsize=(4.5 * len(views) + 1, 4.6), squeeze=False)
    ax = ax[0]
    for (p, Y), val in zip(shapes, values):
        for a, lab in zip(ax, views):
            a.plot(Y[:, "xy".index(lab)], Y[:, 2], color=cmap(norm(val)))
    for a, lab in zip(ax, views):
        a.axhline(0, color="k", lw=3)
        a.set_aspect("equal")
        a.set_xlabel(f"{lab} / a")
        a.set_ylabel("z / a")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax[-1], label=swept[0] + {"f": " [K_B/L^2]", "kappa0": " [rad]", "beta": ""}[swept[0]])
    fixed = {k: getattr(shapes[0][0], k) for k in ("f", "kappa0", "beta") if k != swept[0]}
    fig.suptitle("steady states, " + ", ".join(f"{k} = {v:.4g}" for k, v in fixed.items()))
    return _save(plt, fig, out)


def plot_frequency(paths, out):
    plt = _pyplot()
    from ..io.branch_file import read_branch
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for c, path in enumerate(paths):
        meta, params, pts, _ = read_branch(path)
        if meta["branch"] != "periodic":
            raise PlotError(path, "is a steady branch", "frequencies need a periodic branch", status=1)
        lam = np.array([p.lam for p in pts])
        omega = np.array([1 / p.T for p in pts])
        stable = np.array([p.n_unstable == 0 for p in pts])
        fixed = ", ".join(f"{k} = {params[k]:.4g}" for k in ("kappa0", "beta") if k != meta["param"])
        # a planar model's multipliers are those of in-plane perturbations only
        fixed += "; planar model: dots stable in the plane only" if params.get("planar") else ""
        ax.plot(lam, omega, "-", color=f"C{c}", lw=0.8, label=f"{os.path.basename(path)}: {fixed}")
        ax.plot(lam[stable], omega[stable], ".", color=f"C{c}", ms=4)
    ax.set_xlabel(meta["param"] + {"f": " [K_B/L^2]", "kappa0": " [rad]", "beta": ""}[meta["param"]])
    ax.set_ylabel("frequency 1/T [1/tau]")
    ax.set_title("periodic branches (dots: stable points)", fontsize=9)
    ax.legend(fontsize=7)
    return _save(plt, fig, out)


def material_mu(q):
    """The material vector mu = R(q) e_y of each segment (N, 3), q scalar first."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=-1)


def plot_mu(paths, out):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for c, path in enumerate(paths):
        params, trajectory = read_trajectory(path, ("t", "q"))
        t, q = trajectory["t"], trajectory["q"]
        mu = material_mu(q)
        off = np.hypot(mu[..., 0], mu[..., 2]).max(axis=1)          # accurate where 1 - mu_y^2 is not
        ax.semilogy(t, np.maximum(off, 1e-16), color=f"C{c}",
                    label=f"{params['frame']} frame, f = {params['f']:g}, kappa0 = {params['kappa0']:.4g}")
    ax.set_xlabel("t [tau]")
    ax.set_ylabel("max over segments of |mu - (mu.y) y|")
    ax.set_title("off-plane component of mu", fontsize=9)
    ax.legend(fontsize=8)
    return _save(plt, fig, out)


def plot_lags(path, out):
    plt = _pyplot()
    layout = ArrayLayout(*read_array_layout(path))
    params, trajectory = read_trajectory(path, ("t", "tip"))
    times, lags = lag_history(layout, trajectory["t"], trajectory["tip"])
    if len(times) < 2:
        raise PlotError(path, f"filament 0's tip crosses its section {len(times) + 1} time(s)",
                        "expected a trajectory of at least three periods")
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for m in range(1, layout.M):
        # a lag near 0 is also one near 1: drawn in (-1/2, 1/2] so that in-phase locking is one line
        ax.plot(times, np.mod(lags[:, m] + 0.5, 1.0) - 0.5, ".-", ms=3, color=f"C{(m - 1) % 10}", label=f"filament {m}")
    ax.set_ylim(-0.5, 0.5)
    ax.set_ylabel("lead on filament 0 [periods]")
    ax.legend(fontsize=8, ncol=min(4, layout.M - 1))
    ax.set_title(f"{layout.M} filaments, f = {params['f']:g}, kappa0 = {params['kappa0']:.4g}, beta = "
                 f"{params['beta']:.4g}", fontsize=9)
    bx.plot(times[1:], np.diff(times), "k.-", ms=3)
    bx.set_xlabel("t [tau]")
    bx.set_ylabel("filament 0's period [tau]")
    return _save(plt, fig, out)


def animate(path, out, frames=60):
    plt = _pyplot()
    from matplotlib import animation
    params, trajectory = read_trajectory(path, ("t", "centres", "tip"))
    t, Y, tip = trajectory["t"], trajectory["centres"], trajectory["tip"]
    drawn = filaments(path, Y, tip)
    picks, _ = last_period_frames(t, drawn[0][1], frames)
    # each frame: every filament's polyline, one after another (NaN rows break the line between them)
    pts = [np.vstack([np.vstack([base, Ym[i], tipm[i], np.full(3, np.nan)]) for Ym, tipm, base in drawn])
           for i in picks]
    lim = max(np.nanmax(np.abs(np.concatenate(pts)[:, :2])), 1.0) * 1.1
    top = np.nanmax(np.concatenate(pts)[:, 2]) * 1.05
    fig, ax = plt.subplots(1, 2, figsize=(8, 4.4) if len(drawn) == 1 else (12, 4.4))
    lines = [a.plot([], [], "k-o", ms=2, lw=1.5)[0] for a in ax]
    for a, lab in zip(ax, ["x", "y"]):
        a.set_xlim(-lim, lim)
        a.set_ylim(-1, top)
        a.set_aspect("equal")
        a.axhline(0, color="k", lw=3)
        a.set_xlabel(f"{lab} / a")
        a.set_ylabel("z / a")
    title = fig.suptitle("")

    def draw(k):
        for line, j in zip(lines, (0, 1)):
            line.set_data(pts[k][:, j], pts[k][:, 2])
        title.set_text(f"f = {params['f']:g}, kappa0 = {params['kappa0']:.4g}, beta = {params['beta']:g}; "
                       f"t = {t[picks[k]]:.3f} tau")
        return lines

    anim = animation.FuncAnimation(fig, draw, frames=len(pts), blit=False)
    try:
        if out.endswith(".mp4"):
            if not animation.writers.is_available("ffmpeg"):
                gif = out[:-4] + ".gif"            # no ffmpeg here: GIF instead, and say so
                print(f"fila plot animation: no ffmpeg ({plt.rcParams['animation.ffmpeg_path']!r} not found): "
                      f"writing the GIF {gif} instead of {out} (MP4 needs ffmpeg: apt-get install ffmpeg)",
                      file=sys.stderr)
                out = gif
            else:
                anim.save(out, writer=animation.FFMpegWriter(fps=20))
        if out.endswith(".gif"):
            anim.save(out, writer=animation.PillowWriter(fps=20))
    except (OSError, ValueError, subprocess.CalledProcessError) as err:
        raise PlotError(out, f"cannot write the animation: {one_line(err)}", status=1) from None
    finally:
        plt.close(fig)
    return out


def _take(args, flag, cast, default):
    if flag not in args:
        return default
    i = args.index(flag)
    if i + 1 >= len(args):
        raise ValueError(f"{flag} needs a value")
    try:
        value = cast(args[i + 1])
    except ValueError:
        raise ValueError(f"{flag} needs {'an integer' if cast is int else 'a number'}, not {args[i + 1]!r}") from None
    del args[i:i + 2]
    return value


def _check_output(out, what):
    """The figure's file name (a name without extension gets matplotlib's .png); PlotError (status 2) for an -o
    whose extension cannot be written or whose directory does not exist."""
    ext = os.path.splitext(out)[1].lower().lstrip(".")
    if what == "animation":
        allowed = ["mp4", "gif"]
    else:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        allowed = sorted(FigureCanvasAgg.get_supported_filetypes())
    if not ext and what != "animation":
        out, ext = out + ".png", "png"           # what savefig writes then
    if ext not in allowed:
        raise PlotError(out, f"cannot write .{ext} files" if ext else "no extension",
                        "allowed -o extensions: " + ", ".join(allowed))
    if os.path.dirname(out) and not os.path.isdir(os.path.dirname(out)):
        raise PlotError(out, "no such directory for the figure", "expected -o in an existing directory")
    return out


def figure(what, args, out, k=0, c=5.0, point=0):
    """Check every input, then draw; returns the figure's file name. PlotError on bad input."""
    paths = [a.partition("=")[0] for a in args] if what in NAMED else list(args)
    if what is None:                            # one file: its format decides
        fmt, _ = open_checked(paths[0], (TRAJECTORY, POINTS))
        what = "trajectory" if fmt == TRAJECTORY else "eigenvector"
    params = [check_input(what, path, k, point) for path in paths]
    if what in ("bifurcation", "frequency", "curve") and len(set(p for p in params if p)) > 1:
        i = next(i for i, p in enumerate(params) if p != params[0])
        raise PlotError(paths[i], f"a branch in {params[i]}, {paths[0]} one in {params[0]}",
                        "expected branches in the same parameter")
    out = out or paths[0].rsplit(".", 1)[0] + {
        "trajectory": ".png", "spectrum": "_spectrum.png", "shapes": "_shapes.png", "phase": "_phase.png",
        "animation": ".mp4", "bifurcation": "_bifurcation.png", "frequency": "_frequency.png",
        "mu": "_mu.png", "curve": "_curve.png", "lags": "_lags.png"}.get(what, f"_eig{k}.png")
    out = _check_output(out, what)
    if what in MULTI:
        return {"bifurcation": plot_bifurcation, "frequency": plot_frequency, "mu": plot_mu,
                "curve": plot_curve}[what](args, out)
    path = paths[0]
    if what == "eigenvector":
        return plot_eigenvector(path, out, k, c, point)
    return {"trajectory": plot_trajectory, "spectrum": plot_spectrum, "shapes": plot_shapes, "phase": plot_phase,
            "animation": animate, "lags": plot_lags}[what](path, out)


def main(args):
    args = list(args)
    try:
        out = _take(args, "-o", str, None)
        k = _take(args, "-k", int, 0)
        c = _take(args, "-c", float, 5.0)
        point = _take(args, "-point", int, 0)
    except ValueError as err:
        print(f"fila plot: {err}", file=sys.stderr)
        return 2
    what = args.pop(0) if args and args[0] in WHATS else None
    if not args or (what not in MULTI and len(args) != 1):
        print(__doc__, file=sys.stderr)
        return 2
    where = f"fila plot {what}" if what else "fila plot"
    try:
        out = figure(what, args, out, k, c, point)
    except PlotError as err:
        print(f"{where}: {one_line(err)}", file=sys.stderr)
        return err.status
    except (OSError, KeyError, ValueError) as err:      # the last resort: what the checks did not foresee
        files = " ".join(a.partition("=")[0] if what in NAMED else a for a in args)
        print(f"{where}: {files}: cannot be read: {type(err).__name__}: {one_line(err)} "
              f"(expected {'complete, undamaged result files' if len(args) > 1 else 'a complete, undamaged result file'})",
              file=sys.stderr)
        return 2
    print(json.dumps({"figure": out}))
    return 0
