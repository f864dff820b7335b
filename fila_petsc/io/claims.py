"""Exclusive claims of work items (an output file, a branch, a grid point), as files next to the results.

A claim PATH.claim is created by a hard link of a fully written private file (atomic on POSIX file
systems, NFS included, and needing no file locks), records who holds it (host, PID, start time, run token) and is refreshed by a
heartbeat thread while its holder works. It is stale only when its holder is provably gone: the same host
and a dead PID, or a heartbeat older than STALE_S. A stale claim is broken under a second exclusive file
(PATH.claim.break), so two jobs never break and take one claim both; a live claim is never removed by
anyone but its holder, and results are renamed into place only while the claim is still held.
"""
import json
import os
import socket
import threading
import time

from .storage import WriteFailure, temporary_name

HEARTBEAT_S = 20.0     # interval between refreshes of a held claim
STALE_S = 600.0        # a claim whose heartbeat is older than this is stale, on any host


class ClaimLost(RuntimeError):
    """The claim of an item was taken over (declared stale) while this job worked on it."""


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Holder:
    """Who holds a claim (as read from its file)."""

    def __init__(self, path, info, age):
        self.path, self.info, self.age = path, info, age

    def __str__(self):
        i = self.info
        if not {"host", "pid"} <= set(i):
            return f"an unreadable claim file, written {self.age:.0f} s ago ({self.path})"
        return (f"{i['host']} pid {i['pid']} since {i.get('started', '?')} "
                f"(heartbeat {self.age:.0f} s ago; {self.path})")

    def stale(self):
        if self.age > STALE_S:
            return True
        i = self.info
        return i.get("host") == socket.gethostname() and not _alive(int(i.get("pid", -1)))


def _holder(claim_path):
    """The holder of an existing claim file, or None if it vanished."""
    try:
        age = time.time() - os.stat(claim_path).st_mtime
        with open(claim_path) as fh:
            text = fh.read()
    except FileNotFoundError:
        return None
    try:
        info = json.loads(text) if text else {}
    except ValueError:
        info = {}
    return Holder(claim_path, info, age)


class Claim:
    """A held claim: refreshed by a heartbeat until released."""

    def __init__(self, path, token):
        self.path, self.token = path, token
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True)
        self._beat.start()

    def _heartbeat(self):
        while not self._stop.wait(HEARTBEAT_S):
            if not self.held():            # taken over while this job was suspended: not its to refresh
                return
            try:
                os.utime(self.path)
            except OSError:
                return

    def held(self):
        """True while the claim file is still this job's."""
        try:
            with open(self.path) as fh:
                return json.loads(fh.read() or "{}").get("token") == self.token
        except (OSError, ValueError):
            return False

    def verify(self):
        """Before every write of the item and before its rename: ClaimLost if another job took the claim
        over (this job was suspended past STALE_S), so that the job stops without touching the file."""
        if not self.held():
            holder = _holder(self.path)
            raise ClaimLost(f"{self.path} is no longer this job's: it was declared stale and taken over"
                            + (f" by {holder}" if holder is not None and "host" in holder.info else "")
                            + "; this job stopped without writing more")

    def release(self):
        self._stop.set()
        if self.held():
            os.remove(self.path)


def _create(claim_path, token):
    """Written whole to a private file first, then linked to the claim's name (atomic, and failing if
    the name exists): a reader never sees a claim without its holder."""
    info = {"host": socket.gethostname(), "pid": os.getpid(), "token": token,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    private = temporary_name(claim_path)
    try:
        with open(private, "w") as fh:
            fh.write(json.dumps(info))
    except OSError as err:                 # a full disk: nothing left behind, the claim's file named
        _remove(private)
        raise WriteFailure(claim_path, err.errno) from None
    try:
        os.link(private, claim_path)
        return True
    except FileExistsError:
        return False
    except OSError:                        # a file system without hard links: exclusive creation
        try:
            fd = os.open(claim_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(info))
        except OSError as err:
            _remove(claim_path)
            raise WriteFailure(claim_path, err.errno) from None
        return True
    finally:
        _remove(private)


def _remove(path):
    try:
        os.remove(path)
    except FileNotFoundError:
        pass


def remove_stale_temporaries(folder, item=""):
    """Temporary files in `folder` (of the item named `item` only, if given) left by processes of this host
    that are gone (a kill while writing)."""
    host = socket.gethostname()
    for name in os.listdir(folder):
        head, sep, tail = name.rpartition(f".tmp.{host}.")
        if sep and tail.isdigit() and head.startswith(item) and not _alive(int(tail)):
            try:
                os.remove(os.path.join(folder, name))
            except FileNotFoundError:
                pass


def _break_stale(claim_path):
    """Remove the claim if it is stale, holding the breaker file; True if it was removed."""
    breaker = claim_path + ".break"
    try:
        fd = os.open(breaker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        try:                                       # a breaker that died while breaking
            if time.time() - os.stat(breaker).st_mtime > 60:
                os.remove(breaker)
        except FileNotFoundError:
            pass
        return False
    os.close(fd)
    try:
        holder = _holder(claim_path)               # checked again: it may have been retaken
        if holder is not None and holder.stale():
            os.remove(claim_path)
            return True
        return False
    finally:
        os.remove(breaker)


def acquire(path, token):
    """Claim work item `path` (the claim is PATH.claim): a Claim, or the Holder of a live claim."""
    claim_path = path + ".claim"
    for _ in range(3):
        if _create(claim_path, token):
            # what a job killed while writing the item left (a new .partial, a resume's copy) goes now
            remove_stale_temporaries(os.path.dirname(os.path.abspath(path)), os.path.basename(path))
            return Claim(claim_path, token)
        holder = _holder(claim_path)
        if holder is None:
            continue                               # released meanwhile: try again
        if not holder.stale() or not _break_stale(claim_path):
            return holder
    holder = _holder(claim_path)
    return holder if holder is not None else Holder(claim_path, {"host": "?", "pid": "?"}, 0.0)


def new_token():
    return f"{socket.gethostname()}-{os.getpid()}-{time.time():.6f}"
