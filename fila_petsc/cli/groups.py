"""The option groups that several commands share, and the settings each builds: `fila sweep` starts
its IVPs with `fila ivp`'s options, `fila torus` steps with `fila continue`'s, `fila bisect` converges
its edge orbit with `fila orbit`'s."""
import dataclasses

import numpy as np

from ..drivers.continuation import BRANCHES, BranchSpec
from ..drivers.ivp import INITS, IVPSettings
from ..drivers.orbit import CHOSEN_ORDER, FLOQUET_METHODS, NEWTON_FLOOR, START_STEPS, OrbitSettings
from ..integrate.bdf import ORDERS
from ..model.array import LAYOUTS, ArrayLayout, FilamentArray
from ..model.params import ParameterError
from ..problems.steady import PARAMS, SPACING
from ..solvers import accuracy as accuracy_module
from ..model.locking import parse_phases
from .options import (ACCURACY_OPTION, DERIVATIVES_OPTION, ORDER_OPTION, PLANAR_SPLIT_OPTION, SYMMETRY_OPTION,
                      Opt, OptionError)

IVP_OPTIONS = [
    Opt("ivp_t_final", float, 30.0, "tau", "> 0", "simulated time"),
    Opt("ivp_dt", float, 1e-3, "tau", "> 0", "fixed time step"),
    Opt("ivp_seed", int, 1, "-", "integer", "seed of the initial perturbation forces"),
    Opt("ivp_perturb", float, 0.1, "K_B/L^2", ">= 0", "r.m.s. perturbation force per segment component"),
    Opt("ivp_perturb_time", float, 0.01, "tau", ">= 0", "duration of the perturbation forces"),
    Opt("ivp_init", str, "upright", "-", " | ".join(INITS),
        "initial state: upright, rest arc, steady state (SNES, continued from the rest arc), or a file", INITS),
    Opt("ivp_init_file", str, "", "path", "fila HDF5 file or .npy (N, 4)", "initial state file (last frame)"),
    Opt("ivp_output_dt", float, 0.05, "tau", "> 0", "interval between stored frames"),
    Opt("ivp_order", int, 2, "-", " | ".join(map(str, ORDERS)),
        "order of the fixed-step BDF formula; above 2 the first IVP_START_STEPS steps are extrapolated "
        "backward Euler (the fast transients of a rough start)", ORDERS),
    Opt("ivp_tol", float, 1e-10, "a, rad", "> 0", "Broyden tolerance |R|_inf of each step"),
    Opt("ivp_maxit", int, 50, "-", ">= 1", "Broyden iterations per step"),
    Opt("ivp_resume", bool, False, "-", "true | false", "continue from PATH.partial of a killed run"),
]
ARRAY_OPTIONS = [
    Opt("array_layout", str, "", "-", "line | ring | grid | file, or unset (one filament)",
        "an array of filaments coupled through the fluid (docs/arrays.md): where they stand", ("",) + LAYOUTS),
    Opt("array_count", int, 2, "-", ">= 1", "filaments (line, ring, grid: rows x columns)"),
    Opt("array_spacing", float, 22.0, "a", "> 0", "distance between neighbouring bases (line; grid along x)"),
    Opt("array_spacing_y", float, 0.0, "a", ">= 0", "grid: distance between rows (0: -array_spacing)"),
    Opt("array_rows", int, 1, "-", ">= 1", "grid: rows (dividing -array_count)"),
    Opt("array_direction", float, 0.0, "rad", "finite", "line: its direction on the wall, from x"),
    Opt("array_radius", float, 44.0, "a", "> 0", "ring: its radius"),
    Opt("array_angle", float, 0.0, "rad", "finite",
        "every filament turned by this about the wall normal (ring: besides its polar angle)"),
    Opt("array_file", str, "", "path", "text file, a row x y psi per filament",
        "file layout: bases [a] and angles [rad]"),
    Opt("array_cutoff", float, 0.0, "a", ">= 0",
        "couple only filaments whose bases are at most this far apart (0: every pair, the full model)"),
]
ARRAY_PHASE_OPTION = Opt("array_phase", str, "", "periods", "M comma-separated numbers, or wave:k (integer k)",
                         "an array's orbit from one filament's guess: each filament's lead on filament 0 (wave:k: k m / M "
                         "for filament m, a metachronal wave); unset: in phase, or an array's file its own state")
ARRAY_MIRRORED_OPTION = Opt("array_mirrored", str, "", "-", "comma-separated filament numbers 0..M-1",
                            "an array's orbit from one filament's guess: these filaments' guesses reflected (y -> -y "
                            "in their frames: whirling the other way)")
CONT_OPTIONS = [
    Opt("cont_param", str, "f", "-", " | ".join(PARAMS) + f" | {SPACING} (an array's periodic branch)",
        f"continuation parameter; {SPACING}: the distance of an array's closest bases [a], the layout stretched "
        "about its centre", PARAMS + (SPACING,)),
    Opt("cont_end", float, float("nan"), "parameter's", "finite, != start", "where the branch ends (required)"),
    Opt("cont_bound", float, float("nan"), "parameter's", "finite (unset: the start)",
        "the range's other end: a branch may run away from -cont_end first (subcritical) and turn later"),
    Opt("cont_branch", str, "steady", "-", " | ".join(BRANCHES), "steady states or periodic orbits", BRANCHES),
    Opt("cont_init_file", str, "", "path", "fila state/orbit/IVP/branch file",
        "start state (steady: default the branch from the rest arc; periodic: required)"),
    Opt("cont_special", str, "", "-", "K >= 0; with -cont_codim2 also K1,K2,... (a curve each)",
        "with a branch file: start at its special point K (Hopf: the orbit; branch point: the other branch); "
        "with -cont_codim2 follow it in two parameters"),
    Opt("cont_codim2", str, "", "-", "kappa0 | beta | f, not -cont_param (unset: branches)",
        "follow the special point -cont_special of the branch file -cont_init_file in this second parameter "
        "and -cont_param: its curve, toward -cont_end in this parameter (docs/continuation.md)",
        ("",) + PARAMS),
    Opt("cont_hopf_mode", str, "standing", "-", "standing | rotating",
        "orbit guess Re(v), or Re(v) + Im(R_z(90) v): the rotating wave (whirling) of the isotropic case",
        ("standing", "rotating")),
    Opt("cont_switch_side", int, 1, "-", "1 | -1", "at a branch point (-cont_special): which way along the null vector"),
    Opt("cont_ds", float, 0.05, "arclength", "> 0", "first step (in (state [rad], parameter / scale))"),
    Opt("cont_ds_min", float, 1e-4, "arclength", "> 0", "smallest step before the branch is ended"),
    Opt("cont_ds_max", float, 0.5, "arclength", ">= cont_ds", "largest step"),
    Opt("cont_param_scale", float, 0.0, "parameter's", ">= 0",
        "parameter scale in the arclength (0: 10 for f and spacing, 1 else)"),
    Opt("cont_max_points", int, 200, "-", ">= 2", "points on a branch"),
    Opt("cont_nev", int, 6, "-", ">= 2", "eigenvalues or multipliers per point (doubled while all are unstable)"),
    Opt("cont_detect", bool, True, "-", "true | false", "detect, classify and locate bifurcations"),
    Opt("cont_locate_tol", float, 1e-3, "parameter's", "> 0", "bracket width of a located bifurcation"),
    Opt("orbit_steps", int, 200, "-", ">= 10", "BDF2 steps per period (periodic branches)"),
    Opt("orbit_segments", int, 0, "-", ">= 0",
        "shooting segments of periodic branches (dividing -orbit_steps): 0 (default) the fewest over which the "
        "start's estimated growth per segment stays below 100 (at a Hopf point from the steady eigenvalues: "
        "exp(max Re lambda T); at a branch point 1, which switching needs), chosen again at every point from its "
        "largest multiplier; 1 single, M > 1 multiple shooting"),
    Opt("cont_ranks_per_branch", int, 1, "-", ">= 1",
        "ranks that run one periodic branch together, its segments' integrations spread over them (the "
        "same branch as on one rank); it must divide the ranks, and -orbit_segments be at least as many"),
    ORDER_OPTION,
    DERIVATIVES_OPTION,
    PLANAR_SPLIT_OPTION,
    SYMMETRY_OPTION,
    Opt("cont_corrector_fd", str, "forward", "-", "forward | central",
        "with -orbit_derivatives differences, the periodic corrector's products: forward (one time-T map) "
        "or central differences (two)", ("forward", "central")),
    ACCURACY_OPTION,
]
ORBIT_OPTIONS = [
    Opt("orbit_init_file", str, "", "path", "fila IVP, edge, orbit or periodic branch file",
        "initial guess: the last frame of an IVP (period by recurrence over its last quarter), an edge "
        "trajectory where it returns most closely after a refinement (its first return the period), an orbit, "
        "or the point of a branch nearest the -fil_* value of its parameter"),
    Opt("orbit_init_time", float, -1.0, "tau", ">= 0 within the trajectory, or -1 (the last frame; for "
        "an edge trajectory, its closest return)",
        "start from the trajectory's frame nearest this time, the period guess its first return after it"),
    Opt("orbit_T", float, 0.0, "tau", "> 0 (0: from the file)", "period guess"),
    Opt("orbit_steps", int, 0, "-", ">= 10, or 0",
        "steps per period of the time-T map; 0: chosen from -accuracy, doubled from "
        f"{START_STEPS} until the estimated errors meet it; n > 0: fixed, and the time-step error then not "
        "controlled"),
    Opt("orbit_segments", int, 1, "-", ">= 0",
        "shooting segments (dividing -orbit_steps): 1 single shooting; M > 1 multiple shooting, whose "
        "perturbations grow over T/M only (orbits too unstable for one); 0: the fewest over which the "
        "guess's estimated growth per segment stays below 100"),
    Opt("orbit_max_it", int, 25, "-", ">= 1", "Newton steps"),
    Opt("orbit_max_steps", int, 6400, "-", ">= 10", "the most steps per period that -orbit_steps 0 may choose"),
    Opt("accuracy", float, 1e-6, "-", accuracy_module.RANGE_TEXT,
        "with -orbit_steps 0: the relative error of the period, the mean bending energy and every multiplier "
        "(relative to max(1, |mu|)) that the steps are chosen for, each estimated and reported; Newton stops "
        f"at |R|_inf <= max(A/100, {NEWTON_FLOOR:g} (N/20)^2) rad either way"),
    Opt("orbit_order", int, 0, "-", " | ".join(map(str, (0,) + ORDERS)),
        f"order of the time-T map's fixed-step BDF formula; 0: {CHOSEN_ORDER} when the steps are chosen, "
        "else 2", (0,) + ORDERS),
    DERIVATIVES_OPTION,
    PLANAR_SPLIT_OPTION,
    SYMMETRY_OPTION,
    Opt("floquet_method", str, "slepc", "-", " | ".join(FLOQUET_METHODS),
        "Floquet multipliers by SLEPc on the shell monodromy, the dense path, both, or none", FLOQUET_METHODS),
    Opt("floquet_fd_step", float, 1e-4, "rad", "(0, 0.01]", "central-difference step of monodromy products (-orbit_derivatives differences)"),
    Opt("eps_nev", int, 6, "-", ">= 1", "number of multipliers (SLEPc's own option)"),
]
ORBIT_SOLVER_PREFIXES = ("orbit_snes_", "orbit_ksp_", "orbit_pc_", "eps_", "st_", "bv_", "ds_", "rg_")


def orbit_settings(v):
    """The OrbitSettings of the -orbit_* and -floquet_* options."""
    return OrbitSettings(steps=v["orbit_steps"], segments=v["orbit_segments"], max_it=v["orbit_max_it"],
                         max_steps=v["orbit_max_steps"], accuracy=v["accuracy"], order=v["orbit_order"],
                         derivatives=v["orbit_derivatives"], planar=v["orbit_planar"], symmetry=v["orbit_symmetry"],
                         floquet_method=v["floquet_method"], floquet_fd_step=v["floquet_fd_step"], nev=v["eps_nev"])


def branch_spec(v):
    """The BranchSpec of fila continue's -cont_*, -orbit_* and -array_* options."""
    return BranchSpec(kind=v["cont_branch"], param=v["cont_param"], accuracy=v["accuracy"], nev=v["cont_nev"],
                      orbit_steps=v["orbit_steps"], segments=v["orbit_segments"], order=v["orbit_order"],
                      derivatives=v["orbit_derivatives"], symmetry=v["orbit_symmetry"],
                      corrector_fd=v["cont_corrector_fd"], planar=v["orbit_planar"],
                      layout=array_layout(v) if "array_layout" in v else None)


def ivp_settings(v):
    """The IVPSettings of the -ivp_* options."""
    return IVPSettings(t_final=v["ivp_t_final"], dt=v["ivp_dt"], output_dt=v["ivp_output_dt"], order=v["ivp_order"],
                       tol=v["ivp_tol"], maxit=v["ivp_maxit"], seed=v["ivp_seed"], perturb=v["ivp_perturb"],
                       perturb_time=v["ivp_perturb_time"], init=v["ivp_init"], init_file=v["ivp_init_file"])


def array_count(layout):
    """The filaments of an array's layout, or None for one filament (no layout, or one of one)."""
    return None if layout is None or layout.M == 1 else layout.M


def array_phases(v, layout):
    """The phase lags -array_phase gives (periods, one per filament), or None where it is unset."""
    if not v["array_phase"]:
        return None
    if layout is None:
        raise OptionError(f"-array_phase {v['array_phase']} needs an array (-array_layout)")
    try:
        return parse_phases(v["array_phase"], layout.M)
    except ValueError as err:
        raise OptionError(f"-array_phase {err}") from None


def array_mirrored(v, layout):
    """The filaments -array_mirrored reflects (a tuple of numbers; () where it is unset)."""
    if not v["array_mirrored"]:
        return ()
    if layout is None:
        raise OptionError(f"-array_mirrored {v['array_mirrored']} needs an array (-array_layout)")
    try:
        mirrored = tuple(int(x) for x in v["array_mirrored"].split(","))
    except ValueError:
        mirrored = (-1,)
    if any(not 0 <= m < layout.M for m in mirrored):
        raise OptionError(f"-array_mirrored {v['array_mirrored']}: allowed comma-separated filament numbers "
                          f"0..{layout.M - 1}")
    return mirrored


def array_layout(v, params=None):
    """The ArrayLayout the -array_* options describe, or None (one filament); OptionError naming the
    option for a layout that cannot be (with `params`, also one the model refuses: bases too close, the
    planar model)."""
    kind, M = v["array_layout"], v["array_count"]
    used = {"": (), "line": ("array_count", "array_spacing", "array_direction", "array_angle", "array_cutoff"),
            "ring": ("array_count", "array_radius", "array_angle", "array_cutoff"),
            "grid": ("array_count", "array_spacing", "array_spacing_y", "array_rows", "array_angle", "array_cutoff"),
            "file": ("array_file", "array_cutoff")}[kind]
    for o in ARRAY_OPTIONS[1:]:
        if o.name not in used and v[o.name] != o.default:
            raise OptionError(f"-{o.name} {v[o.name]} is not used by " + (f"-array_layout {kind}" if kind else
                              "one filament (give -array_layout)"))
    if not kind:
        return None
    if kind == "line":
        layout = ArrayLayout.line(M, v["array_spacing"], v["array_direction"], v["array_angle"])
    elif kind == "ring":
        layout = ArrayLayout.ring(M, v["array_radius"], v["array_angle"])
    elif kind == "grid":
        if M % v["array_rows"]:
            raise OptionError(f"-array_rows {v['array_rows']} does not divide -array_count {M}: allowed a divisor")
        layout = ArrayLayout.grid(v["array_rows"], M // v["array_rows"], v["array_spacing"],
                                  v["array_spacing_y"] or v["array_spacing"], v["array_angle"])
    else:
        layout = layout_file(v["array_file"])
    if v["array_cutoff"]:
        layout = dataclasses.replace(layout, cutoff=v["array_cutoff"])
    if params is not None:
        try:
            FilamentArray(params, layout)
        except ParameterError as err:          # the option that set the bases, or the model's
            named = {"line": "-array_spacing", "ring": "-array_radius", "grid": "-array_spacing, -array_spacing_y",
                     "file": "-array_file"}[kind] if "apart" in str(err) else f"-array_layout {kind}"
            raise OptionError(f"{named}: {err}") from None
    return layout


def layout_file(path):
    """An ArrayLayout from a text file of rows `x y psi` (a, a, rad; '#' comments)."""
    if not path:
        raise OptionError("-array_layout file needs -array_file PATH")
    try:
        rows = np.loadtxt(path, ndmin=2, comments="#")
    except (OSError, ValueError) as err:
        raise OptionError(f"-array_file {path}: not a text file of rows x y psi ({err})") from None
    if rows.shape[1] != 3 or len(rows) < 1:
        raise OptionError(f"-array_file {path}: {rows.shape[1]} columns: allowed 3 (x y psi) per filament")
    try:
        return ArrayLayout(rows[:, :2], rows[:, 2])
    except ParameterError as err:
        raise OptionError(f"-array_file {path}: {err}") from None
