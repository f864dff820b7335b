"""Writes that fail as failures: a full disk, a quota or an I/O error stops the run with one line naming
the file and the errno, and leaves the last flushed state as it was on disk.

HDF5 does not survive a failed write: its in-memory state is left half-flushed, and closing the file
afterwards writes inconsistent metadata over the last good state, or crashes. So a writer (1) reserves
the disk space its next writes need before making them (fallocate beyond the end of the file, which
fails with ENOSPC or EDQUOT before HDF5 has written anything), and (2) where a write fails all the same
(EIO, or a file system that cannot reserve), abandons the open file: its descriptor is pointed at
/dev/null before HDF5 closes it, so nothing more reaches the disk.

A write that fails inside HDF5's own metadata flush leaves the file's metadata half written over its last
good state (addresses past its recorded end, torn object headers): no reservation prevents an EIO. So a
file written as the run goes also has a last good copy (LastGood, PATH.partial.good), taken after a flush
that leaves it resumable, which is renamed over the file when a later write of it fails.
"""
import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import socket
import sys
import time

import h5py

RESERVE_MIN = 256 * 1024     # bytes reserved past the end of a file before its next writes, at least
RESERVE_GROWTH = 2           # ... and this many times the largest growth of one flush seen so far
GOOD = ".good"               # the suffix of a file's last good copy
# the largest share of a run's time its last good copies may take: a copy is taken only once the time
# since the last is that one's cost over this (a branch point, seconds, gets one each; an IVP's frames,
# milliseconds, one every few dozen)
COPY_SHARE = 0.02

_FALLOC_FL_KEEP_SIZE = 1
try:
    _libc = ctypes.CDLL(None, use_errno=True)     # the process's own symbols (a preloaded one first)
    _fallocate = _libc.fallocate
    _fallocate.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64)
except (OSError, AttributeError):          # not Linux: free space is checked instead
    _fallocate = None


def temporary_name(path):
    """A temporary file next to `path`, unique to this process and telling who made it."""
    return f"{path}.tmp.{socket.gethostname()}.{os.getpid()}"


class WriteFailure(OSError):
    """A write, flush or close of an output failed; its message names the file and the errno."""

    def __init__(self, path, code, detail=None):
        name = errno.errorcode.get(code, f"errno {code}") if code else "an I/O error"
        text = os.strerror(code) if code else detail or "unknown"
        super().__init__(code or errno.EIO, f"cannot write {path}: {name} ({text})")
        self.filename = path

    def __str__(self):
        return self.args[1]


def failure(path, err):
    """The WriteFailure of an error raised while writing `path`: its errno, or the one HDF5 quotes in its
    message (h5py raises OSError or RuntimeError with 'errno = N' in the text)."""
    if isinstance(err, WriteFailure):
        return err
    code = err.errno if isinstance(err, OSError) and err.errno else None
    if code is None:
        found = re.search(r"errno = (\d+)", str(err))
        code = int(found.group(1)) if found else None
    return WriteFailure(path, code, str(err).splitlines()[0] if str(err) else type(err).__name__)


def write_error(err):
    """True for an error of a write that HDF5 reports (OSError, or RuntimeError quoting an errno)."""
    return isinstance(err, OSError) or (isinstance(err, RuntimeError) and "errno = " in str(err))


@contextlib.contextmanager
def released_errors():
    """The write errors HDF5 meets while h5py releases an object (its metadata written as it goes): they
    reach sys.unraisablehook (after h5py prints their traceback through sys.excepthook), not the caller,
    so they are collected into the list this yields for the caller to raise; other errors go where they
    went."""
    errors, previous, printed = [], sys.unraisablehook, sys.excepthook

    def hook(unraisable):
        if write_error(unraisable.exc_value):
            errors.append(unraisable.exc_value)
        else:
            previous(unraisable)

    def excepthook(kind, value, traceback):
        if not write_error(value):
            printed(kind, value, traceback)
    sys.unraisablehook, sys.excepthook = hook, excepthook
    try:
        yield errors
    finally:
        sys.unraisablehook, sys.excepthook = previous, printed


# (path, h5py file) of the files abandoned by this process, kept referenced: after a failed write HDF5
# crashes freeing the file's objects, and in its teardown at exit, which the command line then skips
# (cli/main.py)
abandoned = []


def abandon(fh, path, closing=False):
    """Close the h5py file `fh` (of `path`) after a failed write without writing anything more to it;
    closing: the failed write was its close, after which HDF5 crashes on any use of the file: it is left
    as it is."""
    abandoned.append((path, fh))
    if closing:
        return
    with released_errors():
        try:
            if not fh.id.valid:
                return
            fd = fh.id.get_vfd_handle()
            null = os.open(os.devnull, os.O_RDWR)
            os.dup2(null, fd)
            os.close(null)
            fh.close()
        except Exception:          # the file is lost to this process either way; its disk state is kept
            pass


def reserve(fd, path, nbytes):
    """Make sure `nbytes` past the end of the open file `fd` can be written: allocated (fallocate, keeping
    the file's size), or, where the file system cannot allocate ahead, free on its disk. WriteFailure
    (ENOSPC, EDQUOT, EIO) naming `path` otherwise."""
    end = os.fstat(fd).st_size
    if _fallocate is not None:
        if _fallocate(fd, _FALLOC_FL_KEEP_SIZE, end, nbytes) == 0:
            return
        code = ctypes.get_errno()
        if code not in (errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
            raise WriteFailure(path, code)
    disk = os.fstatvfs(fd)
    if disk.f_bavail * disk.f_frsize < nbytes:
        raise WriteFailure(path, errno.ENOSPC)


class Reservation:
    """The space an open file's next writes need, grown with what its flushes have taken."""

    def __init__(self, fd, path):
        self.fd, self.path = fd, path
        self.size = os.fstat(fd).st_size
        self.largest = 0

    def ahead(self):
        """Before a batch of writes: reserve room for it."""
        reserve(self.fd, self.path, max(RESERVE_MIN, RESERVE_GROWTH * self.largest))

    def flushed(self):
        """After a flush: note how much it took."""
        size = os.fstat(self.fd).st_size
        self.largest = max(self.largest, size - self.size)
        self.size = size


def release(path):
    """Give back the space reserved past the end of a finished file (truncating it to its size frees the
    blocks allocated ahead on file systems that keep them)."""
    os.truncate(path, os.stat(path).st_size)


class LastGood:
    """The last good copy of a file written as the run goes (`source`, a PATH.partial): the file as one of
    its flushes left it, PATH.partial.good. `take` copies it under this job's temporary name, fsyncs and
    checks the copy (`check(name)` reads it back), and only then renames it into place, so that the name
    never holds a torn copy (a kill leaves the temporary file, which the item's next claim removes).
    `inode` is that of this job's copy (None before the first): a copy under the name that is not this
    job's (another job took the item over) is never renamed or removed."""

    def __init__(self, source, check):
        self.source, self.path, self.check = source, source + GOOD, check
        self.inode, self.taken, self.cost = None, 0.0, 0.0

    def due(self):
        """True if a copy now keeps the copies within COPY_SHARE of the time (the first always is)."""
        return self.inode is None or time.monotonic() - self.taken >= self.cost / COPY_SHARE

    def take(self, fence):
        """Copy the source as it is now; `fence()` (ClaimLost if the item was taken over) before the
        rename. OSError if the copy cannot be written, what `check` raises if it reads back wrong; the
        temporary file is removed either way, and the previous copy is left as it was."""
        start = time.monotonic()
        tmp = temporary_name(self.path)
        try:
            shutil.copyfile(self.source, tmp)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)           # its bytes on disk before its name: a crash never leaves a hollow copy
                inode = os.fstat(fd).st_ino
            finally:
                os.close(fd)
            self.check(tmp)
            fence()
            os.replace(tmp, self.path)
        except BaseException:
            remove_if_present(tmp)
            raise
        self.inode, self.taken = inode, time.monotonic()
        self.cost = self.taken - start

    def restore(self):
        """Rename this job's copy over the source (whose write failed part way), if the name still holds
        it; True if it did."""
        try:
            if self.inode is None or os.stat(self.path).st_ino != self.inode:
                return False
            os.replace(self.path, self.source)
        except OSError:            # the source left as it is: a resume reads the copy where it is unreadable
            return False
        self.inode = None
        return True

    def drop(self):
        """Remove this job's copy: the source is whole without it (closed, finished, or newer)."""
        try:
            if self.inode is not None and os.stat(self.path).st_ino == self.inode:
                os.remove(self.path)
        except FileNotFoundError:
            pass
        self.inode = None


def write_whole(path, fill, check=None):
    """An HDF5 file made in one go: `fill(fh)` writes it under a temporary name, `check(name)` (if given)
    reads it back, and it is renamed to `path`. A write that fails raises WriteFailure naming `path`, the
    temporary file removed."""
    tmp = temporary_name(path)
    fh, closing = None, False
    try:
        with released_errors() as failed:
            fh = h5py.File(tmp, "w")
            fill(fh)
            if not failed:
                fh.flush()           # what can fail, while the file is still whole in HDF5's hands
            if failed:
                raise failed[0]
            closing = True
            fh.close()
            if failed:
                raise failed[0]
        if check is not None:
            check(tmp)
        release(tmp)
        os.replace(tmp, path)
    except BaseException as err:
        if fh is not None and write_error(err):
            abandon(fh, path, closing)
        elif fh is not None and fh.id.valid:       # a stop or a file that reads back wrong: not the disk
            fh.close()
        remove_if_present(tmp)
        raise failure(path, err) if write_error(err) else err


def write_json(path, record, **dump_options):
    """A JSON file written whole under a temporary name and renamed into place; WriteFailure naming
    `path` (nothing left behind) if the disk refuses it."""
    tmp = temporary_name(path)
    try:
        with open(tmp, "w") as fh:
            json.dump(record, fh, **dump_options)
        os.replace(tmp, path)
    except OSError as err:
        remove_if_present(tmp)
        raise failure(path, err) from None


def remove_if_present(path):
    """Remove `path` if it exists (a temporary file of a failed write)."""
    try:
        os.remove(path)
    except FileNotFoundError:
        pass
