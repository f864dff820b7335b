"""A run's identity: everything that decides the numbers of a resumable output, stored with it.

A resume, or a rerun that skips finished work, compares the stored fingerprint with the current one and
refuses on any difference (naming the options, old and new values), so no file ever mixes two settings.
The fingerprint holds the model parameters, every command option except those that only say where or
how loudly to write, the solver options under the command's prefixes, and the code version (the
package version and a hash of its sources: a changed step changes the numbers too).
"""
import hashlib
import json
import os
from functools import lru_cache

from .. import __version__

# Options that never change a number: where results go, how much is printed, whether to resume.
NOT_NUMERIC = frozenset({"o", "summary", "quiet", "xdmf", "ivp_resume", "bisect_resume", "sweep_reclassify",
                         "sweep_refine", "overwrite"})   # -sweep_refine says which points exist, not their numbers


class IdentityMismatch(ValueError):
    """A stored output was made with other settings than this run's."""


@lru_cache(maxsize=None)
def code_version():
    """'VERSION+HASH': the package version and the first 12 hex digits of the SHA-256 of its sources."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    digest = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for name in sorted(files):
            if name.endswith((".py", ".c")):
                path = os.path.join(folder, name)
                digest.update(os.path.relpath(path, root).encode())
                with open(path, "rb") as fh:
                    digest.update(fh.read())
    return f"{__version__}+{digest.hexdigest()[:12]}"


def fingerprint(params, values, solver_options=None, layout=None):
    """{name: canonical JSON text} of what decides the numbers of a run at model parameters `params`
    with typed command options `values` (the -fil_* ones are taken from `params`, so a swept option
    contributes its value at this point) and raw solver options {name: text}; an array's `layout` adds
    its bases and angles themselves (an -array_file may change under its name)."""
    fp = {"code": code_version()}
    fp.update({f"fil_{k}": v for k, v in params.as_dict().items()})
    fp.update({k: v for k, v in values.items() if not k.startswith("fil_") and k not in NOT_NUMERIC})
    fp.update({k: str(v) for k, v in (solver_options or {}).items()})
    identity = {k: json.dumps(v) for k, v in sorted(fp.items())}
    if layout is not None:
        identity["array_bases_angles"] = json.dumps([list(map(float, b)) + [float(a)]
                                                     for b, a in zip(layout.bases, layout.angles)])
    return identity


def solver_options(db, prefixes):
    """The options of PETSc's database under `prefixes` (SNES, KSP, EPS ... knobs), as {name: text}."""
    return {k: v for k, v in db.getAll().items() if k.startswith(tuple(prefixes))}


def dumps(fp):
    return json.dumps(fp, sort_keys=True)


def differences(stored, current, exempt=()):
    """['-name: old -> new', ...] for every entry that differs (missing on one side included)."""
    out = []
    for k in sorted(set(stored) | set(current)):
        if k in exempt or stored.get(k) == current.get(k):
            continue
        name = "code version" if k == "code" else f"-{k}"
        out.append(f"{name}: {_show(stored.get(k))} -> {_show(current.get(k))}")
    return out


def _show(text):
    return "(unset)" if text is None else text.strip('"')


def check(stored_text, current, what, exempt=()):
    """Raise IdentityMismatch unless the stored fingerprint (JSON text, or None for a file written
    before fingerprints) equals `current` outside `exempt`."""
    if stored_text is None:
        raise IdentityMismatch(f"{what} has no run fingerprint (written by an older fila_petsc): its settings "
                               "cannot be checked; remove it or write to another -o")
    diff = differences(json.loads(stored_text), current, exempt)
    if diff:
        raise IdentityMismatch(f"{what} was made with other settings: " + "; ".join(diff) +
                               ". Rerun with the stored settings, or remove it / write to another -o")
