"""Exclusive claims of work items (branches, grid points) by the ranks of a run, as files next to the
results: O_EXCL creation is atomic on POSIX file systems, so ranks balance their load without messages."""
import os


def claim(path, token):
    """Claim `path` for this run; False if another rank (or run) holds it."""
    try:
        fd = os.open(path + ".claim", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as fh:
        fh.write(token)
    return True


def remove_claims(paths):
    for path in paths:
        if os.path.exists(path + ".claim"):
            os.remove(path + ".claim")
