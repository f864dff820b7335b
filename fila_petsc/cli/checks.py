"""Checks made before any work: output paths that can be written, input files of the right kind, and the
model parameters a start file stores taken for the ones the command line does not give."""
import os
import tempfile

import numpy as np

from ..io.hdf5 import FileReadError, StateFileError, read_attrs, read_state, stored_params, verified
from ..io.identity import IdentityMismatch, check
from .options import MODEL_OPTIONS, PROFILE_OPTIONS, Opt, OptionError

OVERWRITE_OPTION = Opt("overwrite", bool, False, "-", "true | false",
                       "replace a finished -o made with other settings (without it such a file is refused, and one "
                       "made with these settings is kept)")


def output_path(option, path):
    """`path` can be written: its directory exists (made if missing) and takes a new file."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise OptionError(f"-{option} {path} is a directory: give a file path")
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".fila-probe-")
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise OptionError(f"-{option} {path}: cannot write in {folder} ({err.strerror})") from None


def outputs(v, names=("o", "summary")):
    for name in names:
        if v.get(name):
            output_path(name, v[name])


def same_file(a, b):
    """Paths a and b name one existing file (a rerun writing over its own input)."""
    return bool(a) and bool(b) and os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b)


def distinct_files(values, options, appended=()):
    """An output may name neither another output nor a file the run reads (it would write over it):
    OptionError naming both options. Inputs are the options whose unit is a path; the pairs (input,
    output) in `appended` are a file and the run that extends it."""
    def same(a, b):
        return os.path.abspath(a) == os.path.abspath(b) or same_file(a, b)
    outs = [name for name in ("o", "summary") if values.get(name)]
    if len(outs) == 2 and same(values["o"], values["summary"]):
        raise OptionError(f"-summary {values['summary']} is the -o file: give the JSON summary a path of its own")
    for o in options:
        if o.unit != "path" or o.name in outs or not values.get(o.name):
            continue
        for out in outs:
            if (o.name, out) not in appended and same(values[o.name], values[out]):
                raise OptionError(f"-{out} {values[out]} is the -{o.name} file, which this run reads: give -{out} "
                                  "another path")


def model_differences(stored, params, skip=()):
    """["-fil_NAME: the file has X, the command Y"] for each model parameter a file stored that the
    command's FilamentParams `params` has otherwise (names in `skip` aside)."""
    return [f"-fil_{k}: the file has {stored[k]!r}, the command {getattr(params, k)!r}"
            for k in params.as_dict() if k not in skip and k in stored
            and not np.array_equal(np.asarray(stored[k]), np.asarray(getattr(params, k)))]


def state_file(option, path, N, M=None):
    """The state (N, 4) in a start file (with M, an array's (M, N, 4) too); a bad file is an error naming
    the option."""
    if not os.path.isfile(path):
        raise OptionError(f"-{option} {path}: cannot read a state (no such file)")
    try:
        return read_state(path, N, M=M)
    except StateFileError as err:
        raise OptionError(f"-{option} {err}") from None


def inherit_model(values, db, option):
    """Model options the command line leaves unset take the values stored in the start file named by
    `option` (an orbit guess at f = 45 is solved at f = 45, not the default 0); returns the
    [(name, value)] taken, for the progress line. Explicit options are kept as given."""
    path = values.get(option)
    if not path:
        return []
    if not os.path.isfile(path):
        raise OptionError(f"-{option} {path}: cannot read a state (no such file)")
    try:
        stored = stored_params(path)
    except OSError as err:
        raise OptionError(f"-{option} {path}: cannot read a state ({err})") from None
    taken = []
    for o in MODEL_OPTIONS:
        key = o.name[4:]
        if key in stored and not db.hasName(o.name):
            value = o.kind(stored[key])
            swept = isinstance(values[o.name], list)
            if value != (values[o.name][0] if swept else values[o.name]):
                values[o.name] = [value] if swept else value
                taken.append((o.name, value))
    if not any(db.hasName(name) for name in PROFILE_OPTIONS):      # the file's profiles, unless others given
        for key in ("stiffness_profile", "beta_profile"):
            if len(np.atleast_1d(stored.get(key, ()))):
                values["fil_" + key] = tuple(float(x) for x in np.atleast_1d(stored[key]))
                taken.append(("fil_" + key, "the file's"))
    return taken


def replaceable_output(path, identity, overwrite):
    """Before any work: a finished -o is replaced only where it was made with this run's settings
    (`identity`, the run's fingerprint), which give its numbers again; one made with other settings, or
    that is no fila result, is refused naming the difference (OptionError: exit 2) unless `overwrite`. An
    identity of None is a file the run appends to, which its command checks itself."""
    if overwrite or identity is None or not path or not os.path.exists(path):
        return
    try:
        check(read_attrs(path).get("fingerprint"), identity, path)
    except (FileReadError, IdentityMismatch) as err:
        raise OptionError(f"-o {path}: {err}; -overwrite replaces it") from None


def finished_output(path, identity):
    """The attributes of a finished output at `path` made with this run's settings (`identity`: the run's
    fingerprint), which a rerun keeps; None if there is none (or a stopped run's .partial only).
    OptionError, before any work, for one made with other settings or unreadable (-overwrite replaces
    it)."""
    if not os.path.exists(path):
        return None
    try:
        attrs = read_attrs(path)
        check(attrs.get("fingerprint"), identity, path)
        verified(path)              # kept only if its bytes are what was written
    except (FileReadError, IdentityMismatch, StateFileError) as err:
        raise OptionError(f"-o {path}: {err}; -overwrite replaces it") from None
    return attrs
