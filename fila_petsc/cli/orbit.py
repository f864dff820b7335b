"""`fila orbit`: a periodic orbit by shooting from an IVP or orbit file, and its Floquet multipliers."""

from ..drivers.orbit import converged_line, guess_from_file, periodic_orbit, planar_guess
from ..io.hdf5 import StateFileError
from ..io.identity import fingerprint, solver_options
from ..io.storage import write_json
from ..petsc_env import petsc
from .checks import OVERWRITE_OPTION
from .farm import output_claim
from .groups import ORBIT_OPTIONS, ORBIT_SOLVER_PREFIXES, orbit_settings
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS, OptionError, symmetry_checks

OPTIONS = MODEL_OPTIONS + ORBIT_OPTIONS + OUTPUT_OPTIONS + [OVERWRITE_OPTION]
HELP_GROUPS = [("model", MODEL_OPTIONS), ("orbit (SNES under -orbit_, SLEPc under -eps_)", ORBIT_OPTIONS),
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
    try:
        q0, _ = guess_from_file(v["orbit_init_file"], plist[0], v["orbit_T"], start_time(v))
    except StateFileError as err:
        raise OptionError(f"-orbit_init_{'time' if start_time(v) is not None else 'file'} {err}") from None
    if v["orbit_symmetry"] == "mirror" and planar_guess(plist[0], q0):
        raise OptionError(f"-orbit_symmetry mirror: the guess of {v['orbit_init_file']} lies in the (x, z) plane, the "
                          "mirror plane itself (a planar orbit is its own reflection at every time, not half a "
                          "period later)")


def output_identity(plist, v):
    """The fingerprint the orbit file stores."""
    return fingerprint(plist[0], v, solver_options(petsc().Options(), SOLVER_PREFIXES))


def start_time(v):
    """The start frame's time asked for (tau), or None for the file's own start."""
    return None if v["orbit_init_time"] == -1 else v["orbit_init_time"]


def run(plist, v, options_text, world):
    with output_claim(world, v["o"]) as claim:
        solve_and_report(plist[0], v, options_text, world, claim)
    return 0


def solve_and_report(p, v, options_text, world, claim=None):
    """Every rank solves the same orbit (the driver splits its work over them); rank 0 reports and writes
    (if it still holds the claim of -o). Returns the summary."""
    quiet = v["quiet"] or world.Get_rank() != 0
    log = None if quiet else (lambda msg: print(msg, flush=True))
    q0, T0 = guess_from_file(v["orbit_init_file"], p, v["orbit_T"], start_time(v))
    result = periodic_orbit(p, q0, T0, orbit_settings(v), comm=world, log=log)
    if world.Get_rank() == 0:
        if v["o"]:
            if claim is not None:
                claim.verify()
            result.save(v["o"], options_text, output_identity([p], v))
        if v["summary"]:
            write_json(v["summary"], result.summary, indent=1)
        if log:
            log(converged_line(result))
    return result.summary
