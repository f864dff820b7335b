"""Typed options read from the PETSc options database, with -help text and misspelling reports.

Every `fila` option lives in PETSc's database, so `-options_file`, the command line (which overrides
the file) and PETSC_OPTIONS all work as for any PETSc program.
"""
import difflib
import itertools
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from ..integrate.bdf import ORDERS
from ..model.params import BASES, MODELS
from ..model.params import FRAMES, FilamentParams, ParameterError, base_zone
from ..problems.periodic import SYMMETRIES, mirror_allowed
from ..solvers import accuracy as accuracy_module


@dataclass(frozen=True)
class Opt:
    name: str          # without the leading '-'
    kind: type         # int, float, str or bool
    default: object
    unit: str
    allowed: str
    help: str
    choices: tuple = ()


# PETSc's own options that any command accepts.
PETSC_GENERIC = {"options_file", "options_left", "options_view", "log_view", "log_summary", "info",
                 "malloc_debug", "malloc_dump", "log_trace", "on_error_abort", "no_signal_handler",
                 "checkstack", "memory_view", "fp_trap", "options_monitor", "help"}

MODEL_OPTIONS = [
    Opt("fil_N", int, 20, "-", ">= 2", "number of segments"),
    Opt("fil_dL", float, 2.2, "a", ">= 2a", "segment length"),
    Opt("fil_a", float, 1.0, "code length", "> 0", "hydrodynamic radius a"),
    Opt("fil_eta", float, 1.0, "code viscosity", "> 0", "fluid viscosity"),
    Opt("fil_KB", float, 1.0, "code stiffness", "> 0", "bending stiffness K_B"),
    Opt("fil_twist_ratio", float, 1.0, "-", "> 0", "twist stiffness K_T / K_B"),
    Opt("fil_f", float, 0.0, "K_B/L^2", "finite", "follower force at the tip"),
    Opt("fil_kappa0", float, 0.0, "rad", "(-2pi, 2pi)", "intrinsic curvature: total turning angle of the rest arc"),
    Opt("fil_beta", float, 1.0, "-", "> 0", "stiffness ratio for bending about nu (beta > 1 favours (x,z) beating)"),
    Opt("fil_frame", str, "material", "-", " | ".join(FRAMES), "frame in which kappa0 acts", FRAMES),
    Opt("fil_mobility", str, "rpy-wall", "-", " | ".join(MODELS), "hydrodynamic model", MODELS),
    Opt("fil_planar", bool, False, "-", "true | false", "planar model: motion in the (x, z) plane only"),
    Opt("fil_barrier", float, 100.0, "K_B/a^2", ">= 0", "strength of the wall and contact barriers"),
    Opt("fil_zone_length", float, 0.0, "L", "[0, 1]",
        "a zone at the base: the links within this of it take the zone's stiffness and anisotropy"),
    Opt("fil_zone_stiffness", float, 1.0, "-", "> 0", "bending-stiffness factor k in the zone (K_B k there)"),
    Opt("fil_zone_beta", float, 1.0, "-", "> 0", "anisotropy factor in the zone (-fil_beta times it there)"),
    Opt("fil_zone_width", float, 0.0, "L", ">= 0", "0: the zone ends in a step; > 0: smoothly (tanh) over this"),
    Opt("fil_profile_file", str, "", "path", "text file, N - 1 rows k b from the base",
        "per-link stiffness and anisotropy factors (instead of a zone)"),
    Opt("fil_twist_scaled", bool, True, "-", "true | false", "the twist stiffness follows the stiffness profile"),
    Opt("fil_base", str, "clamped", "-", " | ".join(BASES),
        "the joint above segment 1: clamped, a torsional spring in series with it, or pinned", BASES),
    Opt("fil_base_stiffness", float, 1.0, "K_B/L", "> 0", "-fil_base spring: the spring's stiffness about mu"),
    Opt("fil_base_beta", float, 1.0, "-", "> 0", "-fil_base spring: its stiffness about nu over that about mu"),
]
# the options that make the profiles along the filament (FilamentParams.stiffness_profile, beta_profile)
PROFILE_OPTIONS = ("fil_zone_length", "fil_zone_stiffness", "fil_zone_beta", "fil_zone_width", "fil_profile_file")
_PROFILE_DEFAULTS = {o.name: o.default for o in MODEL_OPTIONS if o.name in PROFILE_OPTIONS}

OUTPUT_OPTIONS = [
    Opt("o", str, "", "path", "file path", "HDF5 result file"),
    Opt("summary", str, "", "path", "file path", "small JSON summary"),
    Opt("quiet", bool, False, "-", "true | false", "no progress lines (batch jobs)"),
]

# on the commands whose -o is a trajectory or branch file (ivp, continue)
XDMF_OPTION = Opt("xdmf", bool, False, "-", "true | false",
                  "also write the XDMF sidecar of -o PATH.h5 for ParaView/VisIt (PATH.xdmf, its data in "
                  "PATH.xdmf.h5), as fila export xdmf does")

ACCURACY_OPTION = Opt("accuracy", float, 1e-10, "rad/tau (steady), rad (orbits)", accuracy_module.RANGE_TEXT,
                      "target residual |F|_inf of every state; all tolerances and difference steps follow from "
                      "it (the accuracy rule, below)")

ORDER_OPTION = Opt("orbit_order", int, 2, "-", " | ".join(map(str, ORDERS)),
                   "order of the time-T map's fixed-step BDF formula (its first order - 1 steps extrapolated "
                   "backward Euler)", ORDERS)
SYMMETRY_OPTION = Opt("orbit_symmetry", str, "none", "-", " | ".join(SYMMETRIES),
                      "mirror: the orbit is its own reflection y -> -y half a period later (P1), and is shot over "
                      "half a period onto its reflection, so that it stays exactly symmetric; a symmetry-breaking "
                      "branch point is then a multiplier of S Phi_{T/2} through -1 (3D model, kappa0 != 0 or "
                      "beta != 1; docs/numerics.md); wave (fila orbit -array_layout ring): a wave of wavenumber "
                      "-orbit_wave on a ring, shot over 1/M' of a period onto its filaments moved on, its multipliers "
                      "from the Fourier blocks of its monodromy (docs/arrays.md)", SYMMETRIES)


def symmetry_checks(v, params):
    """-orbit_symmetry mirror: the model allows it and the steps halve; wave: a ring of filaments (an
    OptionError before any work; the wave's steps are checked with its layout, cli/orbit.py)."""
    if v["orbit_symmetry"] == "wave" and v.get("array_layout") != "ring":
        raise OptionError("-orbit_symmetry wave: needs a ring of filaments (fila orbit -array_layout ring)")
    if v["orbit_symmetry"] != "mirror":
        return
    try:
        mirror_allowed(params)
    except ValueError as err:
        raise OptionError(f"-orbit_symmetry mirror: {err}") from None
    steps, segments = v["orbit_steps"], max(v["orbit_segments"], 1)
    if steps and steps % (2 * segments):
        raise OptionError(f"-orbit_symmetry mirror shoots half a period: -orbit_steps {steps} must be a multiple of "
                          f"2 x -orbit_segments ({2 * segments})")


PLANAR_SPLIT_OPTION = Opt("orbit_planar", str, "auto", "-", "auto | false",
                          "auto: a 3D orbit (branch) whose guess lies in the (x, z) plane is solved in the planar "
                          "model, and its off-plane multipliers come from the off-plane block of the 3D "
                          "linearisation, which the reflection y -> -y decouples exactly; false: solved in 3D "
                          "throughout", ("auto", "false"))


DERIVATIVES_OPTION = Opt("orbit_derivatives", str, "tangent", "-", "tangent | differences",
                         "Jacobian and monodromy products of orbits: tangent-linear steps (no difference of a "
                         "flow, so none amplified: unstable orbits, multipliers to ~1e-10) or differences of "
                         "the time-T map (cheaper: about a third of the cost per Newton product; safe where "
                         "single shooting is)", ("tangent", "differences"))


MAX_POINTS = 100_000         # parameter points of one run
MEMORY_FRACTION = 0.5        # of the machine's memory that one state's dense mobility may take
LARGE_N = 200                # above this, the run states its memory and cost before it starts


class OptionError(ValueError):
    """A bad or unknown option; the message names it and what is allowed."""


def _read(db, opt):
    if not db.hasName(opt.name):
        return opt.default
    raw = db.getString(opt.name, "")
    if opt.kind is bool:
        if raw.lower() in ("", "1", "true", "yes", "on"):
            return True
        if raw.lower() in ("0", "false", "no", "off"):
            return False
        raise OptionError(f"-{opt.name} {raw!r}: expected true or false")
    try:
        value = opt.kind(raw)
    except ValueError:
        raise OptionError(f"-{opt.name} {raw!r}: expected {opt.kind.__name__} ({opt.allowed})") from None
    if opt.kind is float and not math.isfinite(value):
        raise OptionError(f"-{opt.name} {raw!r}: expected a finite number ({opt.allowed})")
    if opt.choices and value not in opt.choices:
        raise OptionError(f"-{opt.name} {raw!r} unknown: allowed {opt.allowed}")
    inside = numeric_range(opt.allowed)
    if inside is not None and opt.kind in (int, float) and not inside(value):
        raise OptionError(f"-{opt.name} {value} is out of range: allowed {opt.allowed}")
    return value


_BOUND = r"(-?[0-9.]+(?:e-?[0-9]+)?)"


def numeric_range(allowed):
    """The test of an `allowed` text that is a constant range ('> 0', '>= 10', '(0, 0.01]', '[0, 1]'),
    or one with a single value beside it ('>= 10, or 0'), or None for any other text (choices, ranges
    relative to other options, checked by the command)."""
    m = re.fullmatch(r"(.+), or " + _BOUND, allowed)
    if m:
        inside, b = numeric_range(m.group(1)), float(m.group(2))
        return None if inside is None else (lambda x: x == b or inside(x))
    m = re.fullmatch(r"(>=|>|<=|<) " + _BOUND, allowed)
    if m:
        op, b = m.group(1), float(m.group(2))
        return {">=": lambda x: x >= b, ">": lambda x: x > b, "<=": lambda x: x <= b, "<": lambda x: x < b}[op]
    m = re.fullmatch(r"([\[(])" + _BOUND + ", " + _BOUND + r"([\])])", allowed)
    if m:
        lo, hi = float(m.group(2)), float(m.group(3))
        lo_ok = (lambda x: x >= lo) if m.group(1) == "[" else (lambda x: x > lo)
        hi_ok = (lambda x: x <= hi) if m.group(4) == "]" else (lambda x: x < hi)
        return lambda x: lo_ok(x) and hi_ok(x)
    return None


def parse_sweep(name, raw):
    """Values of a swept option: 'v', 'a:b:step' (inclusive, step > 0 toward b) or 'v1,v2,...'."""
    try:
        if ":" not in raw:
            return [float(x) for x in raw.split(",")]
        a, b, step = (float(x) for x in raw.split(":"))
        if not step > 0:
            raise ValueError
        n = int(np.floor(abs(b - a) / step + 1e-9))
    except (ValueError, OverflowError):
        raise OptionError(f"-{name} {raw!r}: expected a number, a range a:b:step (step > 0) "
                          "or a list v1,v2,...") from None
    if n >= MAX_POINTS:
        raise OptionError(f"-{name} {raw!r} gives {n + 1:.3g} values: at most {MAX_POINTS}")
    return [a + np.sign(b - a) * k * step for k in range(n + 1)]


def read_options(db, specs, sweepable=()):
    """Typed values of `specs`, each checked against its declared range; options named in `sweepable`
    give lists (see parse_sweep; the model checks each value)."""
    out = {}
    for o in specs:
        if o.name in sweepable and db.hasName(o.name):
            out[o.name] = parse_sweep(o.name, db.getString(o.name, ""))
        else:
            out[o.name] = _read(db, o)
    for o in specs:                          # ranges relative to another option: '>= sweep_window'
        m = re.fullmatch(r"(>=|>) ([a-z_0-9]+)", o.allowed)
        if m and m.group(2) in out and o.kind in (int, float):
            op, other = m.groups()
            if not (out[o.name] >= out[other] if op == ">=" else out[o.name] > out[other]):
                raise OptionError(f"-{o.name} {out[o.name]} is out of range: allowed {op} -{other} ({out[other]})")
    return out


def check_unknown(db, specs, solver_prefixes=()):
    """Reject options that no part of this command reads, suggesting the nearest known name."""
    known = {o.name for o in specs} | PETSC_GENERIC
    bad = [n for n in db.getAll() if n not in known and not n.startswith(tuple(solver_prefixes))]
    if bad:
        named = []
        for n in sorted(bad):
            near = difflib.get_close_matches(n, sorted(known), n=1)
            named.append(f"-{n}" + (f" (did you mean -{near[0]}?)" if near else ""))
        where = f"; solver options go under {', '.join('-' + p for p in solver_prefixes)}" if solver_prefixes else ""
        raise OptionError("unknown option(s): " + ", ".join(named) + f"; run with -help for the list{where}")


def check_options_files(argv):
    """Every -options_file F on the command line is a readable text file of PETSc options lines
    ('-name [value]', '# comment', blank or 'alias'): PETSc would otherwise fail with a long dump or
    ignore a binary file."""
    for k, arg in enumerate(argv):
        if arg != "-options_file":
            continue
        if k + 1 >= len(argv):
            raise OptionError("-options_file needs a file path")
        path = argv[k + 1]
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
        except OSError as err:
            raise OptionError(f"-options_file {path}: {err.strerror}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            text = None
        if text is None or "\0" in text:
            raise OptionError(f"-options_file {path}: not a text file of options")
        for n, line in enumerate(text.splitlines(), 1):
            words = line.split("#", 1)[0].split()
            if words and not (words[0].startswith("-") or words[0] == "alias"):
                raise OptionError(f"-options_file {path}, line {n}: {line.strip()[:60]!r} is not an option "
                                  "line (expected '-name [value]' or '# comment')")


def check_size(values):
    """Refuse a parameter grid or a filament so large that the run could not finish on this machine,
    with the estimate, before any memory is spent on it; for a large one that fits, return a line that
    states the estimate (else None)."""
    count = 1
    for k, v in values.items():
        if k.startswith("fil_") and isinstance(v, list):
            count *= len(v)
    if count > MAX_POINTS:
        raise OptionError(f"the swept options give {count:.3g} parameter points: at most {MAX_POINTS} "
                          "(split the grid over several runs)")
    N = values["fil_N"]
    need = 3 * (6 * N) ** 2 * 8            # the grand mobility, its factorisation and one copy
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return
    if need > MEMORY_FRACTION * have:
        raise OptionError(f"-fil_N {N} needs about {need / 2**30:.1f} GiB for the dense mobility of one state "
                          f"(this machine has {have / 2**30:.1f} GiB): allowed N <= "
                          f"{int((MEMORY_FRACTION * have / 24) ** 0.5 / 6)}")
    if N > LARGE_N:
        # the dense mobility solve is O(N^3): the cost of one right-hand side against the default N = 20
        return (f"-fil_N {N}: about {need / 2**30:.2g} GiB, and each right-hand side costs about "
                f"{(N / 20) ** 3:.3g} times that of N = 20 (dense mobility, O(N^3))")
    return None


def model_params(values):
    """FilamentParams from read model options; bad values raise ParameterError naming the parameter. The
    profiles are the zone's (-fil_zone_*), a profile file's, or those a start file had (inherit_model)."""
    if values.get("fil_base", "clamped") != "spring":
        for name, default in (("fil_base_stiffness", 1.0), ("fil_base_beta", 1.0)):
            if values.get(name, default) != default:
                raise OptionError(f"-{name} {values[name]} is used by -fil_base spring only")
    fields = {k[4:]: v for k, v in values.items() if k.startswith("fil_") and k not in PROFILE_OPTIONS}
    made = profiles(values)
    if made is not None:
        fields["stiffness_profile"], fields["beta_profile"] = made
    return FilamentParams(**fields)


def profiles(values):
    """(k_j, b_j) of the -fil_zone_* or -fil_profile_file options, or None where none is given."""
    given = [name for name, default in _PROFILE_DEFAULTS.items() if values.get(name, default) != default]
    if not given:
        return None
    path, N = values["fil_profile_file"], values["fil_N"]
    if not path:
        return base_zone(N, values["fil_zone_length"], values["fil_zone_stiffness"], values["fil_zone_beta"],
                         values["fil_zone_width"])
    if len(given) > 1:
        raise OptionError(f"-fil_profile_file gives the profiles: -{[g for g in given if g != 'fil_profile_file'][0]} "
                          "cannot be used with it")
    try:
        rows = np.loadtxt(path, ndmin=2, comments="#")
    except (OSError, ValueError) as err:
        raise OptionError(f"-fil_profile_file {path}: not a text file of rows k b ({err})") from None
    if rows.shape != (N - 1, 2):
        raise OptionError(f"-fil_profile_file {path}: {rows.shape[0]} rows of {rows.shape[1]}: allowed N - 1 = {N - 1} "
                          "rows k b, one per link from the base")
    if not (np.all(np.isfinite(rows)) and np.all(rows > 0)):
        raise OptionError(f"-fil_profile_file {path}: factors from {rows.min():g}: allowed positive finite numbers")
    return tuple(rows[:, 0]), tuple(rows[:, 1])


def model_params_list(values):
    """Every parameter point of the (possibly swept) model options: their cartesian product."""
    keys = [k for k, v in values.items() if k.startswith("fil_") and isinstance(v, list)]
    grid = itertools.product(*(values[k] for k in keys))
    return [model_params({**values, **dict(zip(keys, combo))}) for combo in grid]


def help_text(command, groups):
    out = [f"fila {command}: options (PETSc style; -options_file F, later command-line options override;",
           "  -options_left reports solver options that no PETSc/SLEPc object used, e.g. misspelt ones)"]
    for title, specs in groups:
        out.append(f"\n{title}:")
        for o in specs:
            d = "false" if o.default is False else ("(none)" if o.default == "" else o.default)
            out.append(f"  -{o.name:<22} {o.help}\n  {'':<23} default {d}; unit {o.unit}; allowed {o.allowed}")
    # fila ivp's -accuracy is the error of its stored states, which its steps are chosen for, not this rule
    if command != "ivp" and any(o.name == "accuracy" for _, specs in groups for o in specs):
        out.append("\nthe accuracy rule (fila_petsc/solvers/accuracy.py):")
        out += ["  " + line for line in accuracy_module.__doc__.split("\n\n", 1)[1].strip().splitlines()]
    return "\n".join(out)


__all__ = ["Opt", "OptionError", "ParameterError", "MODEL_OPTIONS", "OUTPUT_OPTIONS", "XDMF_OPTION", "read_options",
           "check_unknown", "check_options_files", "check_size", "model_params", "model_params_list", "parse_sweep", "help_text"]
