"""HDF5 results, written as the run goes and made complete by an atomic rename.

A run writes PATH.partial, flushing after every frame together with a checkpoint of the integrator
state; on success the file is renamed to PATH. A killed run leaves PATH.partial, from which
`-ivp_resume` continues. Layout: docs/hdf5_layout.md.
"""
import contextlib
import datetime
import hashlib
import io
import json
import os
import platform
import shutil
import sys

import h5py
import numpy as np

from .. import __version__, linalg
from .claims import ClaimLost
from .identity import check, differences, dumps
from .storage import (GOOD, LastGood, Reservation, WriteFailure, abandon, failure, release, released_errors,
                      remove_if_present, temporary_name, write_error, write_whole)

FORMAT = "fila_petsc/trajectory/1"
UNITS = {"t": "tau", "centres": "a", "tip": "a", "q": "unit quaternion, scalar first, body->lab",
         "curvature_energy": "K_B/L", "tau": "code time (a = eta = K_B = 1 unless set)",
         "f": "K_B/L^2", "kappa0": "rad", "dt": "tau", "t_final": "tau"}


def versions():
    out = {"fila_petsc": __version__, "numpy": np.__version__, "h5py": h5py.__version__,
           "python": platform.python_version(), "lapack": linalg.LAPACK}
    # the libraries this process has loaded, if any (io does not load PETSc itself)
    for name, module in (("petsc", "petsc4py.PETSc"), ("slepc", "slepc4py.SLEPc")):
        if module in sys.modules:
            out[name] = "%d.%d.%d" % sys.modules[module].Sys.getVersion()
    return out


class StateFileError(ValueError):
    pass


class FileReadError(StateFileError):
    """A file that cannot be read as asked; `problem` says what is wrong without the file's name, for a
    caller that puts it in its own words."""

    def __init__(self, path, problem):
        super().__init__(f"{path}: {problem}")
        self.problem = problem


@contextlib.contextmanager
def _opened(path):
    """An HDF5 file open for reading; FileReadError when it is not HDF5 or HDF5 cannot open it."""
    if not h5py.is_hdf5(path):
        raise FileReadError(path, "not an HDF5 file, or a truncated one")
    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise FileReadError(path, f"cannot be opened: {err}") from None
    with fh:
        yield fh


def _plain_attrs(node):
    return {k: plain(v) for k, v in node.attrs.items()}


def verified(path):
    """Read every dataset of a result file through its checksums (ChecksumError naming the dataset): a
    finished file a rerun skips is kept only if its bytes are what was written."""
    with _opened(path) as fh:
        verify(fh, path=path)


def read_attrs(path):
    """The attributes of an HDF5 file as plain values (format, command, summary, meta, ...), whichever
    it has: what kind of file it is, the caller judges. FileReadError naming the file when it is not HDF5
    or cannot be opened."""
    with _opened(path) as fh:
        return _plain_attrs(fh)


def read_layout(path):
    """{name: shape} of every group (shape None) and dataset of an HDF5 file, named from its root
    ("points/000000/q"): what the file holds, its data not read. FileReadError as read_attrs."""
    layout = {}
    with _opened(path) as fh:
        fh.visititems(lambda name, node: layout.__setitem__(
            name, node.shape if isinstance(node, h5py.Dataset) else None))
    return layout


def read_trajectory(path, fields=None):
    """(model parameters, {name: array}) of a trajectory file: the /trajectory datasets named in `fields`,
    every one by default. FileReadError naming the file when it cannot be opened or lacks one of them."""
    with _opened(path) as fh:
        for name in ["trajectory"] + [f"trajectory/{n}" for n in fields or ()] + ["params"]:
            if name not in fh:
                raise FileReadError(path, f"has no /{name} {'dataset' if '/' in name else 'group'}")
        tr = fh["trajectory"]
        return _plain_attrs(fh["params"]), {n: tr[n][()] for n in (fields if fields is not None else tr)}


def write_array_layout(fh, layout):
    """/array of an array's file: its bases and angles, and (attribute) the coupling's cutoff."""
    g = fh.create_group("array")
    g.attrs["cutoff"] = float(layout.cutoff)
    g.attrs["cutoff_unit"] = "a (filaments whose bases are farther apart are not coupled; inf: every pair)"
    g.create_dataset("bases", data=np.asarray(layout.bases, dtype=float), **CHECKSUM).attrs["unit"] = "a (x, y on the wall)"
    g.create_dataset("angles", data=np.asarray(layout.angles, dtype=float),
                     **CHECKSUM).attrs["unit"] = "rad (each filament turned about the wall normal)"


def read_array_layout(path):
    """(bases (M, 2) [a], angles (M,) [rad], the coupling's cutoff [a]) of an array's file, or None for
    one filament's."""
    with _opened(path) as fh:
        if "array" not in fh:
            return None
        return fh["array/bases"][()], fh["array/angles"][()], float(fh["array"].attrs.get("cutoff", np.inf))


def read_state(path, N, frame=-1, M=None):
    """A state (N, 4) from a fila HDF5 file (a trajectory frame, the last by default, or /state/q) or a
    .npy array; with M, an array's state (M, N, 4) is taken too. Errors name the file and what is wrong;
    the caller names the option."""
    try:
        if path.endswith(".npy"):
            q = np.load(path)
        else:
            with h5py.File(path, "r") as fh:
                if "trajectory/q" in fh and len(fh["trajectory/q"]):
                    q = fh["trajectory/q"][frame]
                elif "state/q" in fh:
                    q = fh["state/q"][()]
                else:
                    raise StateFileError(f"{path}: not a fila state file (no /trajectory/q or /state/q dataset)")
    except StateFileError:
        raise
    except (OSError, ValueError, KeyError) as err:
        raise StateFileError(f"{path}: cannot read a state ({err})") from None
    if not (np.issubdtype(np.asarray(q).dtype, np.floating) or np.issubdtype(np.asarray(q).dtype, np.integer)):
        raise StateFileError(f"{path}: holds {np.asarray(q).dtype} values: expected a ({N}, 4) array of numbers")
    q = np.asarray(q, dtype=float)
    if q.shape != (N, 4) and (M is None or q.shape != (M, N, 4)):
        expected = f"({N}, 4)" + ("" if M is None else f" or ({M}, {N}, 4) (one filament's or the array's)")
        raise StateFileError(f"{path}: expected a {expected} quaternion array for -fil_N {N}, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise StateFileError(f"{path}: the state has {int(np.sum(~np.isfinite(q)))} non-finite entries (NaN or inf)")
    norms = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(norms - 1) > 1e-6):
        raise StateFileError(f"{path}: quaternions are not unit (|q| in [{norms.min():.3g}, {norms.max():.3g}])")
    return q


def plain(value):
    """An HDF5 attribute as a plain Python value (str for bytes, int/float/bool for NumPy scalars)."""
    if isinstance(value, bytes):
        return value.decode()
    return value.item() if isinstance(value, np.generic) else value


def stored_params(path):
    """The model parameters stored in a fila HDF5 file ({} for .npy or a file without them)."""
    if path.endswith(".npy"):
        return {}
    with h5py.File(path, "r") as fh:
        if "params" in fh:
            return _plain_attrs(fh["params"])
        if "points/000000" in fh:
            a = fh["points/000000"].attrs
            return {k[6:]: plain(v) for k, v in a.items() if k.startswith("param_")}
    return {}


# every dataset written carries HDF5's Fletcher-32 checksum per chunk: a resume or a skip reads what it
# keeps through verify(), so that bytes changed on disk fail loudly instead of passing as results
CHECKSUM = {"fletcher32": True}


def checksummed(data):
    """The create_dataset keywords for `data`: its checksum, where HDF5 can chunk it (not a scalar or an
    empty array)."""
    a = np.asarray(data)
    return CHECKSUM if a.ndim and a.size else {}


class ChecksumError(StateFileError):
    """A dataset of a result file whose stored bytes fail their checksum; the message names both."""


def verify(fh, names=None, path=None):
    """Read the datasets `names` of an open file (every dataset by default) in full, so that HDF5 checks
    their checksums; ChecksumError naming the file and the first one that fails."""
    found = []
    if names is None:
        fh.visititems(lambda name, obj: found.append(name) if isinstance(obj, h5py.Dataset) else None)
    for name in names if names is not None else found:
        try:
            fh[name][()]
        except OSError as err:
            raise ChecksumError(f"{path or fh.filename}: its dataset /{name} fails its checksum ({err}): the file "
                                "was changed on disk; remove it to compute it afresh") from None


class FileInUse(StateFileError):
    """A file that HDF5 cannot lock: another process holds it open (a writer, or h5py in a session)."""


def unopenable(path, err, damaged):
    """The StateFileError of a file HDF5 refused to open: FileInUse where its lock is held elsewhere,
    else one that says `damaged` (what became of the file and what to do)."""
    if "unable to lock file" in str(err):
        return FileInUse(f"{path} is in use by another process (HDF5's file lock is held): close it there, or "
                         "wait for the job writing it")
    return StateFileError(f"{path} is unreadable ({err}); {damaged}")


DAMAGED = "it was damaged (its run stopped, or its disk failed, while writing it): remove it to compute it afresh"


def _resumable(path, fmt, identity, exempt):
    """Refuse (StateFileError) a .partial of another format or made with other settings; OSError where
    HDF5 cannot open it."""
    with h5py.File(path, "r") as fh:
        if fh.attrs.get("format") != fmt:
            raise StateFileError(f"{path} is not a resumable {fmt} file (format {fh.attrs.get('format')!r}): "
                                 "remove it or write to another -o")
        check(fh.attrs.get("fingerprint"), identity, path, exempt)


def open_partial(path, fmt, identity, exempt):
    """A stopped run's PATH.partial to resume: checked to be readable, of format `fmt` and made with the
    same settings (io/identity.py) outside `exempt`, then copied to a file of this job's own (its
    temporary name), which is returned open for writing with that name. The job renames it to PATH.partial
    once it has checked what it keeps: a job that held the claim before and wakes up writes only into its
    own file, which no longer has the name. Where HDF5 cannot open PATH.partial (a kill in the middle of
    a flush), its last good copy PATH.partial.good is resumed instead, if there is a readable one."""
    source = path
    try:
        _resumable(path, fmt, identity, exempt)
    except OSError as err:
        problem, source = unopenable(path, err, DAMAGED), path + GOOD
        if isinstance(problem, FileInUse) or not os.path.exists(source):
            raise problem from None
        try:
            _resumable(source, fmt, identity, exempt)
        except OSError:
            raise problem from None
    private = temporary_name(path)
    try:
        shutil.copyfile(source, private)
        return h5py.File(private, "a"), private
    except OSError as err:
        remove_if_present(private)
        raise failure(private, err) from None


class PartialWriter:
    """A file written as the run goes under PATH.partial and renamed to PATH when finished, by one job.

    Every batch of writes is fenced and guarded (`writing`): the job checks first that its claim is still
    its own (`fence` raises ClaimLost otherwise, and the file is left untouched), reserves the space the
    batch needs (io/storage.py), and flushes. After a flush that leaves the file resumable it keeps a last
    good copy, PATH.partial.good (storage.LastGood), when one is due. A write that fails abandons the file
    and raises WriteFailure naming it; the file is then its last flush where nothing of the batch reached
    it (the reservation refused, or the copy failed), else its last good copy, renamed over it. The copy
    goes when the file is closed whole or finished: what a failure or a stop leaves is PATH.partial alone."""

    def _create(self, fence):
        """A new file of this job's own, under its temporary name until its header is written."""
        self.fence = fence or (lambda: None)
        private = temporary_name(self.partial)
        try:
            self.fh = h5py.File(private, "w")
        except OSError as err:
            remove_if_present(private)
            raise failure(self.partial, err) from None
        return private

    def _start(self, private, build, resumed=False):
        """`build()` writes the start of the file (a new header, or a resume's checks and cuts) into this
        job's own file `private`, which then takes the name PATH.partial; a last good copy of a previous
        run goes, and a resumed file, resumable from its start, has its first copy taken at once."""
        self._good, self._inode = LastGood(self.partial, verified), None
        try:
            with released_errors() as failed:
                build()
                if not failed:
                    self.fh.flush()
                if failed:
                    raise failed[0]
            self.fence()
            os.replace(private, self.partial)
        except BaseException as err:
            if write_error(err):
                self._abandon()
            else:                   # a refused resume (checksums, a lost claim): the file is sound
                self.close()
            remove_if_present(private)
            raise failure(self.partial, err) if write_error(err) else err
        self._inode = os.fstat(self.fh.id.get_vfd_handle()).st_ino
        self._space = Reservation(self.fh.id.get_vfd_handle(), self.partial)
        remove_if_present(self._good.path)
        if resumed:
            self._keep()

    @contextlib.contextmanager
    def writing(self, keep=False):
        """One batch of writes, flushed; keep: the batch leaves the file resumable (a checkpoint, a point),
        and a last good copy is taken after it if one is due."""
        try:
            self.fence()
            self._space.ahead()
        except BaseException as err:
            if isinstance(err, (ClaimLost, OSError)):
                self._abandon()
            if isinstance(err, OSError):         # nothing written: the file is its last flush, newer than its copy
                self._good.drop()
                raise failure(self.partial, err) from None
            raise
        try:
            with released_errors() as failed:
                yield self.fh
                if not failed:
                    self.fh.flush()
                if failed:
                    raise failed[0]
            self._space.flushed()
        except BaseException as err:
            if write_error(err):
                self._abandon()
                self._fall_back()
                raise failure(self.partial, err) from None
            raise
        if keep and self._good.due():
            self._keep()

    def _keep(self):
        """A last good copy of the file as its last flush left it."""
        try:
            self._good.take(self.fence)
        except ClaimLost:
            self._abandon()
            raise
        except OSError as err:          # not written: the file is whole as flushed, and newer than any copy
            self._abandon()
            self._good.drop()
            # a job suspended past its fence while another took the item over and renamed the file away
            # finds no source to copy: its claim is lost, not the disk
            self.fence()
            raise failure(self._good.path, err) from None
        except StateFileError as err:   # the file as flushed reads back wrong: no better than a failed write
            self._abandon()
            self._fall_back()
            raise WriteFailure(self._good.path, None, f"it read back wrong: {str(err).splitlines()[0]}") from None

    def _fall_back(self):
        """After a write of the (abandoned) file failed part way: its last good copy renamed over it or,
        where none was taken (no resumable state was flushed yet), the file removed, if it is still this
        job's (its claim held, PATH.partial the file it wrote)."""
        try:
            self.fence()
            if os.stat(self.partial).st_ino != self._inode:
                return
            if self._good.inode is None:
                os.remove(self.partial)
            else:
                self._good.restore()
        except (ClaimLost, OSError):    # left as it is: a resume reads the last good copy where it is unreadable
            pass

    def _rename_into_place(self):
        """Close the finished file, read it back through its checksums, and give it the name PATH, if it
        is still this job's: its claim held and PATH.partial the file it wrote."""
        try:
            self._close_file()
        except BaseException as err:
            self._abandon(closing=True)
            if write_error(err):
                self._fall_back()
            raise failure(self.partial, err) if write_error(err) else err
        try:
            verified(self.partial)
        except StateFileError:          # kept as it is, for its reader to judge: no copy beside it
            self._good.drop()
            raise
        self.fence()
        if os.stat(self.partial).st_ino != self._inode:
            raise ClaimLost(f"{self.partial} is no longer the file this job wrote (another job took it over): "
                            "its result was not renamed into place")
        self._good.drop()
        release(self.partial)
        os.replace(self.partial, self.path)

    def _close_file(self):
        """Close the file through HDF5, raising the write error its last flush meets (which h5py reports
        only to sys.unraisablehook)."""
        with released_errors() as failed:
            self.fh.close()
            if failed:
                raise failed[0]

    def _abandon(self, closing=False):
        """After a failed write or a lost claim: the file left as it is on disk, never touched again."""
        abandon(self.fh, self.partial, closing)
        self.fh = None

    def close(self):
        """Close the file, kept to be resumed (a stop, or an error that is not the disk's): HDF5 writes it
        whole, and its last good copy goes."""
        if self.fh is None or not self.fh.id.valid:
            return
        try:
            self._close_file()
        except BaseException as err:
            if not write_error(err):
                raise
            self._abandon(closing=True)
            self._fall_back()
            raise failure(self.partial, err) from None
        self._good.drop()


class TrajectoryWriter(PartialWriter):
    """Appends frames to PATH.partial; `finish` renames it to PATH."""

    def __init__(self, path, params, meta, options_text, tau, identity, resume=False, exempt=(), layout=None,
                 fence=None):
        """identity: the run's fingerprint (io/identity.py); a resume refuses a file made with another one,
        except for the entries in `exempt`, which the caller has checked can change exactly. layout: an
        array's (model/array.py ArrayLayout): the frames carry a filament axis after the frame index, and
        /array holds the bases and angles. fence: called before every write, raising ClaimLost once the
        job's claim of PATH is no longer its own (PartialWriter)."""
        self.path = path
        self.partial = path + ".partial"
        self.N = params.N
        self._checkpoint, self._slot = None, "a"
        self.fh = None
        if resume:
            self.fence = fence or (lambda: None)
            self.fh, private = open_partial(self.partial, FORMAT, identity, exempt)
            self._start(private, lambda: self._resume(identity, meta), resumed=True)
        else:
            private = self._create(fence)
            self._start(private, lambda: self._header(params, meta, options_text, tau, identity, layout))

    def _header(self, params, meta, options_text, tau, identity, layout):
        fh = self.fh
        fh.attrs["format"] = FORMAT
        fh.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        fh.attrs["options"] = options_text
        fh.attrs["tau"] = tau
        fh.attrs["units"] = json.dumps(UNITS)
        fh.attrs["versions"] = json.dumps(versions())
        fh.attrs["complete"] = False
        fh.attrs["fingerprint"] = dumps(identity)
        g = fh.create_group("params")
        for k, v in params.as_dict().items():
            g.attrs[k] = v
        g = fh.create_group("ivp")
        for k, v in meta.items():
            g.attrs[k] = v
        tr = fh.create_group("trajectory")
        N, lead = params.N, (() if layout is None else (layout.M,))
        if layout is not None:
            write_array_layout(fh, layout)
        for name, shape in [("t", ()), ("step", ()), ("q", lead + (N, 4)), ("centres", lead + (N, 3)),
                            ("tip", lead + (3,)), ("curvature_energy", lead)]:
            tr.create_dataset(name, shape=(0,) + shape, maxshape=(None,) + shape, chunks=(64,) + shape,
                              dtype="i8" if name == "step" else "f8", **CHECKSUM)
            tr[name].attrs["unit"] = UNITS.get(name, "-")

    def _resume(self, identity, meta):
        """The resumed copy: its newest intact checkpoint found, the frames after it dropped (a stop between
        a frame and its checkpoint, or a write that failed), the frames kept read through their checksums;
        the run's options `meta` stored."""
        fh = self.fh
        for k, v in meta.items():
            fh["ivp"].attrs[k] = v
        self._checkpoint, self._slot = intact_checkpoint(fh)
        if self._checkpoint is None:
            raise StateFileError(f"{self.partial} has no intact checkpoint (its run was stopped before the "
                                 "first one was written whole): remove it to start afresh")
        self._keep_frames(fh, int(self._checkpoint.pop("frames")))
        verify(fh, [f"trajectory/{name}" for name in fh["trajectory"]], self.partial)   # the frames kept
        changed = differences(json.loads(fh.attrs["fingerprint"]), identity)
        log = json.loads(fh.attrs.get("resumes", "[]"))
        log.append({"at": datetime.datetime.now(datetime.timezone.utc).isoformat(), "changed": changed})
        fh.attrs["resumes"] = json.dumps(log)
        fh.attrs["fingerprint"] = dumps(identity)

    @staticmethod
    def _keep_frames(fh, keep):
        """The first `keep` frames, those written before the checkpoint resumed from: frames after it (a
        stop between the frames and the next checkpoint) are dropped, and the resumed run writes them
        again."""
        tr = fh["trajectory"]
        for name in tr:
            if tr[name].shape[0] > keep:
                tr[name].resize(keep, axis=0)

    def checkpoint(self):
        """The newest intact checkpoint of a resumed file (None for a new one)."""
        return self._checkpoint

    def append(self, t, step, q, centres, tip, energy, state):
        """One frame, flushed, then the integrator's checkpoint, flushed: a checkpoint is only ever
        written after the frames it follows are on disk."""
        with self.writing():
            self._write([t], [step], [q], [centres], [tip], [energy])
        self.save_checkpoint(state)

    def extend(self, t, step, q, centres, tip, energy):
        """Many frames at once (arrays with the frame index first); one flush."""
        with self.writing():
            self._write(t, step, q, centres, tip, energy)

    def _write(self, t, step, q, centres, tip, energy):
        tr = self.fh["trajectory"]
        n = tr["t"].shape[0]
        for name, value in [("t", t), ("step", step), ("q", q), ("centres", centres), ("tip", tip),
                            ("curvature_energy", energy)]:
            tr[name].resize(n + len(t), axis=0)
            tr[name][n:] = value

    def save_checkpoint(self, state):
        """Write the checkpoint (with the number of frames written before it, which a resume keeps) into
        the older of two slots and flush. A slot is one dataset holding the serialised state after its
        SHA-256, so a kill while writing it leaves a slot whose digest does not match, and the resume
        takes the other, one checkpoint older (the file does not grow)."""
        blob = _pack({**state, "frames": self.fh["trajectory/t"].shape[0]})
        with self.writing(keep=True) as fh:
            g = fh.require_group("checkpoint")
            if self._slot in g:
                if g[self._slot].shape[0] != len(blob):
                    g[self._slot].resize((len(blob),))
                g[self._slot][...] = blob
            else:
                g.create_dataset(self._slot, data=blob, maxshape=(None,), chunks=True, **CHECKSUM)
        self._slot = _other(self._slot)

    def finish(self, summary):
        with self.writing() as fh:
            if "checkpoint" in fh:
                del fh["checkpoint"]       # only a partial file needs it
            fh.attrs["complete"] = True
            fh.attrs["summary"] = json.dumps(summary)
        self._rename_into_place()


def _pack(state):
    """The integrator state as bytes: SHA-256 of the payload, then the payload (an .npz of its arrays
    and scalars, no pickles)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in state.items()})
    payload = buf.getvalue()
    return np.frombuffer(hashlib.sha256(payload).digest() + payload, dtype=np.uint8)


def _unpack(blob):
    """The state of a checkpoint slot, or None if it was torn (digest mismatch) or is unreadable."""
    raw = blob.tobytes()
    digest, payload = raw[:32], raw[32:]
    if hashlib.sha256(payload).digest() != digest:
        return None
    with np.load(io.BytesIO(payload), allow_pickle=False) as z:
        return {k: (z[k].item() if z[k].ndim == 0 else z[k]) for k in z.files}


def _other(slot):
    return "b" if slot == "a" else "a"


def intact_checkpoint(fh):
    """(the newest intact checkpoint or None, the slot the next one goes to)."""
    best, slot = None, "a"
    for name in ("a", "b"):
        try:
            state = _unpack(fh["checkpoint"][name][()]) if f"checkpoint/{name}" in fh else None
        except (OSError, ValueError, KeyError):
            state = None
        if state is not None and (best is None or state["n"] > best["n"]):
            best, slot = state, _other(name)
    return best, slot


POINTS_FORMAT = "fila_petsc/points/1"


def write_points(path, command, tau, options_text, points, summary, identity=None, layout=None):
    """One file for a list of parameter points (steady states, spectra), written atomically.

    Each point: {"params": FilamentParams, "attrs": {...}, "data": {name: array}}; the first point's
    state is also stored as /state/q so the file can start another run (-..._init_file).
    identity: the run's fingerprint, for a file that a rerun may skip as finished. layout: an array's
    (its states then (M, N, 4)), stored as /array."""
    write_whole(path, lambda fh: _points_file(fh, command, tau, options_text, points, summary, identity, layout),
                verified)


def _points_file(fh, command, tau, options_text, points, summary, identity, layout):
    fh.attrs["format"] = POINTS_FORMAT
    fh.attrs["command"] = command
    fh.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    fh.attrs["options"] = options_text
    fh.attrs["tau"] = tau
    fh.attrs["units"] = json.dumps({"eigenvalues": "1/tau, [re, im]", "q": UNITS["q"],
                                    "residual": "rad/tau", "f": "K_B/L^2", "kappa0": "rad",
                                    "curvature_energy": "K_B/L", "tip": "a"})
    fh.attrs["versions"] = json.dumps(versions())
    fh.attrs["summary"] = json.dumps(summary)
    if identity is not None:
        fh.attrs["fingerprint"] = dumps(identity)
    if layout is not None:
        write_array_layout(fh, layout)
    for k, pt in enumerate(points):
        g = fh.create_group(f"points/{k:06d}")
        for name, value in pt["params"].as_dict().items():
            g.attrs[f"param_{name}"] = value
        for name, value in pt["attrs"].items():
            g.attrs[name] = value
        for name, value in pt["data"].items():
            g.create_dataset(name, data=value, **checksummed(value))
        if k == 0 and "q" in pt["data"]:
            fh.create_dataset("state/q", data=pt["data"]["q"], **checksummed(pt["data"]["q"]))


def read_points(path):
    """(file attributes, [{"params": {name: value}, "attrs": {...}, "data": {name: array}}]) of a points file."""
    with h5py.File(path, "r") as fh:
        if fh.attrs.get("format") != POINTS_FORMAT:
            raise StateFileError(f"{path}: not a fila points file (format {fh.attrs.get('format')!r})")
        attrs = dict(fh.attrs)
        points = []
        for k in sorted(fh["points"]):
            g = fh["points"][k]
            a = {n: plain(v) for n, v in g.attrs.items()}
            points.append({"params": {n[6:]: v for n, v in a.items() if n.startswith("param_")},
                           "attrs": {n: v for n, v in a.items() if not n.startswith("param_")},
                           "data": {n: g[n][()] for n in g}})
    return attrs, points
