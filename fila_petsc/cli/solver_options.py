"""Solver options checked before any work: each PETSc/SLEPc solver a command will make is made once with
its prefix and configured from the options, so a bad value (-steady_snes_type newtonxx) or a misspelt
name (-steady_snes_typ) is reported at once, naming the option, instead of after the first solves."""
import math

from ..petsc_env import petsc, petsc_message, slepc, unused_options
from .options import OptionError

SNES_PREFIXES = ("steady_", "orbit_", "cont_")
# read by PETSc only when a solve ends (viewers, reasons): not seen by a configuration alone
READ_AT_SOLVE = ("view", "converged_reason")


# the ranges PETSc reads tolerances with unchecked from the options database: (suffix, test, allowed)
TOLERANCES = (("_rtol", lambda x: 0 <= x < 1, "[0, 1)"), ("_atol", lambda x: x >= 0, "finite, >= 0"),
              ("_stol", lambda x: x >= 0, "finite, >= 0"), ("_divtol", lambda x: x > 0, "finite, > 0"),
              ("_max_it", lambda x: x >= 1 and x.is_integer(), "an integer >= 1"))


def check_tolerances(db, names):
    """A solver tolerance or iteration limit out of its range, named, before PETSc takes it as given."""
    for name in names:
        for suffix, ok, allowed in TOLERANCES:
            if name.endswith(suffix):
                raw = db.getString(name, "")
                try:
                    value = float(raw)
                except ValueError:
                    raise OptionError(f"-{name} {raw!r}: expected a number ({allowed})") from None
                if not (math.isfinite(value) and ok(value)):
                    raise OptionError(f"-{name} {raw} is out of range: allowed {allowed}")


def check_solver_options(db, solver_prefixes):
    PETSc = petsc()
    mine = [n for n in db.getAll() if n.startswith(tuple(solver_prefixes))]
    if not mine:
        return
    check_tolerances(db, mine)
    made = []
    try:
        for prefix in SNES_PREFIXES:
            if any(sp.startswith(prefix) for sp in solver_prefixes):
                snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
                made.append(snes)
                snes.setOptionsPrefix(prefix)
                snes.setType("newtonls")
                ksp = snes.getKSP()
                ksp.setType("gmres")
                ksp.getPC().setType("none")
                snes.setFromOptions()
        if "eps_" in solver_prefixes:
            SLEPc = slepc()
            eps = SLEPc.EPS().create(comm=PETSc.COMM_SELF)
            made.append(eps)
            eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
            eps.setFromOptions()
    except PETSc.Error as err:
        given = " ".join(f"-{n} {db.getString(n, '')}".rstrip() for n in sorted(mine))
        raise OptionError(f"solver options rejected by PETSc: {petsc_message(err)} (given: {given})") from None
    finally:
        for obj in made:
            obj.destroy()
    unused = [n for n in unused_options() if n in mine and not any(w in n for w in READ_AT_SOLVE)]
    if unused:
        raise OptionError("solver option(s) that no solver of this command reads (misspelt?): " +
                          ", ".join(f"-{n}" for n in sorted(unused)) +
                          f"; this command's solvers take options under {', '.join('-' + p for p in solver_prefixes)}")
