"""`fila orbit`: a periodic orbit by shooting from an IVP or orbit file, and its Floquet multipliers; an
array's phase-locked orbit with -array_*."""
import dataclasses

import numpy as np

from ..drivers.orbit import (array_guess, check_array_guess, converged_line, guess_from_file, periodic_orbit,
                             planar_guess)
from ..io.hdf5 import StateFileError
from ..io.identity import fingerprint, solver_options
from ..io.storage import write_json
from ..model.locking import parse_phases
from ..petsc_env import petsc
from ..problems.periodic import WaveShift
from .checks import OVERWRITE_OPTION
from .farm import on_rank0, output_claim
from .groups import (ARRAY_MIRRORED_OPTION, ARRAY_OPTIONS, ARRAY_PHASE_OPTION, ORBIT_OPTIONS, ORBIT_SOLVER_PREFIXES,
                     array_count, array_layout, array_mirrored, array_phases, orbit_settings)
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, Opt, OptionError, symmetry_checks

WAVE_OPTION = Opt("orbit_wave", int, 0, "-", "an integer",
                  "-orbit_symmetry wave: the wavenumber k, filament m leading filament 0 by k m / M periods "
                  "(-array_phase unset: the guess replicated so)")
ORBIT_ARRAY_OPTIONS = ARRAY_OPTIONS + [ARRAY_PHASE_OPTION, ARRAY_MIRRORED_OPTION, WAVE_OPTION]
OPTIONS = MODEL_OPTIONS + ORBIT_ARRAY_OPTIONS + ORBIT_OPTIONS + OUTPUT_OPTIONS + [OVERWRITE_OPTION]
HELP_GROUPS = [("model", MODEL_OPTIONS), ("array of filaments", ORBIT_ARRAY_OPTIONS),
               ("orbit (SNES under -orbit_, SLEPc under -eps_)", ORBIT_OPTIONS),
               ("output", OUTPUT_OPTIONS + [OVERWRITE_OPTION])]
SOLVER_PREFIXES = ORBIT_SOLVER_PREFIXES
SWEEPABLE = ()
INIT_FILE = "orbit_init_file"
APPENDS = ()


def validate(v, plist):
    if not v["orbit_init_file"]:
        raise OptionError("-orbit_init_file PATH is required (an IVP trajectory, an orbit or a branch file)")
    if v["orbit_steps"] and v["orbit_segments"] and v["orbit_steps"] % v["orbit_segments"]:
        raise OptionError(f"-orbit_segments {v['orbit_segments']} must divide -orbit_steps {v['orbit_steps']}")
    if v["orbit_T"] < 0:
        raise OptionError(f"-orbit_T {v['orbit_T']} is out of range: allowed > 0 (0: from the file)")
    if v["orbit_init_time"] < 0 and v["orbit_init_time"] != -1:
        raise OptionError(f"-orbit_init_time {v['orbit_init_time']:g} is out of range: allowed >= 0 within the "
                          "trajectory, or -1 (the last frame)")
    symmetry_checks(v, plist[0])
    layout = array_layout(v, plist[0])
    if layout is not None and v["orbit_symmetry"] == "mirror":
        raise OptionError("-orbit_symmetry mirror: an array's orbit takes none or wave")
    if v["orbit_wave"] and v["orbit_symmetry"] != "wave":
        raise OptionError(f"-orbit_wave {v['orbit_wave']} is used by -orbit_symmetry wave only")
    if v["orbit_symmetry"] == "wave":
        parts = WaveShift(layout, v["orbit_wave"]).parts * max(v["orbit_segments"], 1)
        if v["orbit_steps"] % parts:
            raise OptionError(f"-orbit_symmetry wave shoots 1/{parts // max(v['orbit_segments'], 1)} of a period: "
                              f"-orbit_steps {v['orbit_steps']} must be a multiple of {parts}")
    try:
        q0, _ = guess_from_file(v["orbit_init_file"], plist[0], v["orbit_T"], start_time(v), M=array_count(layout))
    except StateFileError as err:
        raise OptionError(f"-orbit_init_{'time' if start_time(v) is not None else 'file'} {err}") from None
    phases, mirrored = wave_phases(v, layout, q0), array_mirrored(v, layout)
    if layout is not None:
        try:
            check_array_guess(layout, q0, phases, mirrored)
        except ValueError as err:
            named = " (-array_phase, -array_mirrored)" if phases is not None or mirrored else ""
            raise OptionError(f"-orbit_init_file {v['orbit_init_file']}: {err}{named}") from None
    if v["orbit_symmetry"] == "mirror" and planar_guess(plist[0], q0):
        raise OptionError(f"-orbit_symmetry mirror: the guess of {v['orbit_init_file']} lies in the (x, z) plane, the "
                          "mirror plane itself (a planar orbit is its own reflection at every time, not half a "
                          "period later)")


def wave_phases(v, layout, q0=None):
    """-array_phase's lags; with -orbit_symmetry wave and -array_phase unset, the wave's (for one filament's
    guess q0)."""
    if not v["array_phase"] and v["orbit_symmetry"] == "wave" and np.ndim(q0) != 3:
        return parse_phases(f"wave:{v['orbit_wave']}", layout.M)
    return array_phases(v, layout)


def output_identity(plist, v):
    """The fingerprint the orbit file stores."""
    return fingerprint(plist[0], v, solver_options(petsc().Options(), SOLVER_PREFIXES), layout=array_layout(v))


def start_time(v):
    """The start frame's time asked for (tau), or None for the file's own start."""
    return None if v["orbit_init_time"] == -1 else v["orbit_init_time"]


def run(plist, v, options_text, world):
    with output_claim(world, v["o"]) as claim:
        solve_and_report(plist[0], v, options_text, world, claim)
    return 0


def solve_and_report(p, v, options_text, world, claim=None):
    """Every rank solves the same orbit (the driver splits its work over them); rank 0 reports and writes
    (if it still holds the claim of -o), the others waiting for its outcome: a write that fails there
    stops every rank together. Returns the summary."""
    quiet = v["quiet"] or world.Get_rank() != 0
    log = None if quiet else (lambda msg: print(msg, flush=True))
    layout = array_layout(v)
    q0, T0 = guess_from_file(v["orbit_init_file"], p, v["orbit_T"], start_time(v), M=array_count(layout))
    if array_count(layout):
        q0, T0 = array_guess(p, layout, q0, T0, wave_phases(v, layout, q0), array_mirrored(v, layout))
    settings = dataclasses.replace(orbit_settings(v), wave=v["orbit_wave"])
    result = periodic_orbit(p, q0, T0, settings, comm=world, log=log, layout=layout)

    def save():
        if v["o"]:
            if claim is not None:
                claim.verify()
            result.save(v["o"], options_text, output_identity([p], v))
        if v["summary"]:
            write_json(v["summary"], result.summary, indent=1)
        if log:
            log(converged_line(result))
    on_rank0(world, save)
    return result.summary
