"""SIGTERM/SIGINT (a batch system's time limit, Ctrl-C) as a request: the running command finishes its
step or point, saves what it has, and exits with status 143."""
import signal
from contextlib import contextmanager


class StopRequest:
    def __init__(self):
        self.requested = False

    def __call__(self, *_):
        self.requested = True


@contextmanager
def stop_requests():
    stop = StopRequest()
    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield stop
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
