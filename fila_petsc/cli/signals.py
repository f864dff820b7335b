"""SIGTERM/SIGINT (a batch system's time limit, Ctrl-C) as a request: the running command finishes its
step or point, saves what it has, and exits with status 143.

The handler is installed once by the `fila` entry point, before any work, and stays for the whole run on
every rank: a rank idle in a collective (waiting for the others' last point) must not die of the signal's
default action, which would make the MPI launcher kill the working ranks mid-point."""
import signal

STOPPED = 143


class StopRequest:
    def __init__(self):
        self.requested = False

    def __call__(self, *_):
        self.requested = True


_STOP = StopRequest()


def install():
    """Route SIGTERM and SIGINT to the run's stop request (idempotent); returns it."""
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, _STOP)
    return _STOP


def stop_request():
    """The run's stop request (installed by `install`)."""
    return _STOP
