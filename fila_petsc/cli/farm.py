"""Work items of a command (branches, grid points), each an output file, shared out among the ranks of
this job and of any other job on the same outputs by exclusive claims (io/claims.py).

A rank takes the next item that is neither finished (its file exists) nor claimed, so cheap and expensive
items balance; an item another live job holds is left to it and reported at the end."""
import contextlib
import os
import sys
import time

from mpi4py import MPI

from ..io.claims import Claim, ClaimLost, acquire, new_token, remove_stale_temporaries
from ..io.hdf5 import StateFileError
from ..io.identity import IdentityMismatch
from ..io.storage import WriteFailure
from .options import OptionError

BUSY = 75          # exit status (sysexits' EX_TEMPFAIL): work another live job holds is left to it


class OutputBusy(RuntimeError):
    """Another live job holds the claim of this output."""


class FarmWriteFailure(RuntimeError):
    """A write failed on a rank of the farm (its message the first failed write's). Every rank raises it
    together, after its own items, so that the command stops with one line instead of aborting the ranks
    still working."""


class SharedClaimLost(ClaimLost):
    """The claim of an output that every rank of the job works on was taken over: raised on every rank
    together (exit 75, said once), so that none waits for a rank that stopped."""


HELD = (WriteFailure, ClaimLost)        # what a rank holds until its ranks' next collective


def raise_held(world, failure):
    """Collective: on every rank, the first failure any rank holds (`failure`: this rank's WriteFailure
    or ClaimLost, or None), a failed write as FarmWriteFailure and a claim taken over as SharedClaimLost."""
    held = world.allgather(None if failure is None else (isinstance(failure, ClaimLost), str(failure)))
    first = next((h for h in held if h), None)
    if first:
        lost, message = first
        raise (SharedClaimLost if lost else FarmWriteFailure)(message)


def on_rank0(world, work, default=None):
    """work() on rank 0 (default on the others), collective: a write that fails there, or the claim of
    the output found taken over, stops every rank together (raise_held), and any other error is raised
    on rank 0 once the others are released."""
    result, failure, error = default, None, None
    if world.Get_rank() == 0:
        try:
            result = work()
        except HELD as err:
            failure = err
        except BaseException as err:
            error = err
    raise_held(world, failure)
    if error is not None:
        raise error
    return result


class SharedOutput:
    """Rank 0's writes to one output that every rank of `world` works on together (an array's IVP, a torus
    branch, a branch shared by a group of ranks): a write that fails there is held until the ranks' next
    check, which every rank reaches at the same step, and then stops them all (raise_held); so is the
    claim of the output found taken over (ClaimLost), and the job exits 75 on every rank."""

    def __init__(self, world):
        self.world, self.failure = world, None

    def held(self, write):
        """write(...) with its WriteFailure or ClaimLost held; the writes after it are skipped (its file was
        abandoned, or is another job's)."""
        def call(*args, **kwargs):
            if self.failure is None:
                try:
                    return write(*args, **kwargs)
                except HELD as err:
                    self.failure = err
            return None
        return call

    def stop_asked(self, requested):
        """Collective, where the ranks ask whether to stop (`requested`: this rank was asked to): whether any
        rank was; on every rank, once rank 0 holds a failure, what raise_held raises."""
        raise_held(self.world, self.failure)
        return self.world.allreduce(requested, op=MPI.LOR)

    def settle(self, last=lambda: None):
        """Collective, after the steps: rank 0's last writes last() unless a failure is held already; what
        raise_held raises on every rank if one is or they fail (on_rank0)."""
        def writes():
            if self.failure is not None:
                raise self.failure
            return last()
        return on_rank0(self.world, writes)


def acquire_output(path):
    """The claim of an output file that one job writes at a time (its .partial included)."""
    claim = acquire(path, new_token())
    if not isinstance(claim, Claim):
        raise OutputBusy(f"-o {path} is being written by another job: {claim}")
    return claim


@contextlib.contextmanager
def output_claim(world, path):
    """The claim of the output `path` (none if empty), held by rank 0 while every rank of `world` works
    on it: OutputBusy on every rank, before any work, if another live job holds it, and FarmWriteFailure
    if the claim cannot be written."""
    claim, busy, failure = None, None, None
    if world.Get_rank() == 0 and path:
        try:
            claim = acquire_output(path)
        except OutputBusy as err:
            busy = str(err)
        except WriteFailure as err:
            failure = str(err)
    busy, failure = world.bcast((busy, failure), root=0)
    if busy:
        raise OutputBusy(busy)
    if failure:
        raise FarmWriteFailure(failure)
    try:
        yield claim
    finally:
        if claim is not None:
            claim.release()


def acquire_waiting(path, timeout=600.0, poll=0.2):
    """The claim of `path`, waiting while another job holds it (briefly: a map being written); OutputBusy
    after `timeout` seconds."""
    token, waited = new_token(), 0.0
    while True:
        claim = acquire(path, token)
        if isinstance(claim, Claim):
            return claim
        if waited >= timeout:
            raise OutputBusy(f"-o {path} has been held by another job for {timeout:.0f} s: {claim}")
        time.sleep(poll)
        waited += poll


class Farm:
    def __init__(self, world, paths, order=None):
        self.world, self.paths = world, paths
        self.order = list(range(len(paths))) if order is None else list(order)
        job = world.bcast(new_token() if world.Get_rank() == 0 else None, root=0)
        self.job, self.token = job, f"{job}/{world.Get_rank()}"
        self.held_elsewhere = {}          # item -> who holds it (another job)
        self.failure = None               # the WriteFailure of a claim this rank could not write
        self.lost = False                 # an item's claim was taken over while this rank worked on it

    def check_finished(self, check_one, folder=None):
        """Before any work, rank 0 calls check_one(k) for every finished item (it raises IdentityMismatch
        or StateFileError for a file made with other settings or unreadable) and every rank raises the
        error as bad input; `folder`, if given, is made first."""
        error = None
        if self.world.Get_rank() == 0:
            if folder:
                os.makedirs(folder, exist_ok=True)
                remove_stale_temporaries(folder)
            try:
                for k, path in enumerate(self.paths):
                    if os.path.exists(path):
                        check_one(k)
            except (IdentityMismatch, StateFileError) as err:
                error = str(err)
        error = self.world.bcast(error, root=0)
        if error:
            raise OptionError(error)

    def take(self, stop):
        """Yield (k, claim) for each item this rank computes; the claim is released after the body. A
        claim that cannot be written (the disk) ends this rank's items, its WriteFailure kept in
        `failure` for raise_held, and so does a claim taken over (`lose`)."""
        for k in self.order:
            if stop.requested or self.lost:
                return
            path = self.paths[k]
            if os.path.exists(path):
                continue
            try:
                claim = acquire(path, self.token)
            except WriteFailure as err:
                self.failure = err
                return
            if not isinstance(claim, Claim):
                if not claim.info.get("token", "").startswith(self.job + "/"):
                    self.held_elsewhere[k] = str(claim)
                continue
            try:
                if not os.path.exists(path):        # finished by another job between the check and the claim
                    yield k, claim
            finally:
                claim.release()

    def lose(self, err, command):
        """An item's claim was taken over while this rank worked on it (ClaimLost `err`; the rank left its
        file untouched): said at once, the item left to the job that took it, and this rank takes no more
        items (a job suspended past the claims' staleness limit has had its successor started); the job
        exits 75 (`lost_anywhere`)."""
        print(f"fila {command}: {err}", file=sys.stderr, flush=True)
        self.lost = True

    def lost_anywhere(self):
        """Collective: whether any rank lost an item's claim."""
        return bool(self.world.allreduce(int(self.lost)))

    def unfinished_elsewhere(self, label):
        """The items another job held and that are still not finished, said on rank 0 as
        `label(k) is being computed by another job: holder`; returns their count on every rank
        (collective: every rank calls it)."""
        parts = self.world.gather(self.held_elsewhere, root=0)
        held = {}
        if self.world.Get_rank() == 0:
            held = {k: h for part in parts for k, h in part.items() if not os.path.exists(self.paths[k])}
            for k, who in sorted(held.items()):
                print(f"{label(k)} is being computed by another job: {who}", file=sys.stderr)
        return self.world.bcast(len(held), root=0)
