"""Edge tracking: the bisection logic on a known basin boundary, and fila bisect's input checks."""
import json
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc.attractors.classify import Classification
from fila_petsc.attractors.edge import (EdgeFailure, EdgeSettings, EdgeStopped, EdgeTracker, pack_progress,
                                        unpack_progress)
from fila_petsc.attractors.settle import SettleSettings, settle
from fila_petsc.io.hdf5 import _pack, _unpack
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time
from conftest import run_fila


class PlaneBoundary(EdgeTracker):
    """Frozen dynamics (integrate is the identity) with the basin boundary at a known plane:
    states whose increment from `origin` has component 0 above `edge` end in B, below in A."""

    def __init__(self, fil, origin, edge, third=None, third_label="P2", third_below=8, **kw):
        """third_below: the third state is seen with time steps dt / divisor for divisors below it only
        (a state of the fixed step, not of the dynamics, when it is 2 or 4)."""
        super().__init__(fil, 1.0, EdgeSettings(**kw))
        self.origin, self.edge, self.third, self.third_label = origin, edge, third, third_label
        self.third_below = third_below

    def advance(self, member, duration):
        return member

    def integrate(self, q, duration, sample=False):
        return q, ([(0.0, self.fil.tip(q), q, self.fil.positions(q)),
                    (duration, self.fil.tip(q), q, self.fil.positions(q))] if sample else [])

    def ending(self, q, extensions=3, member=None, divisor=1):
        self.trials += 1
        x = self.fil.difference(q, self.origin)[0]
        if self.third is not None and abs(x - self.third) < 1e-3 and divisor < self.third_below:
            return Classification(self.third_label, 1.0, [0.3, 1.7])
        return Classification("B" if x > self.edge else "A", 1.0, [0.4])


def states():
    fil = Filament(FilamentParams(f=40.0))
    qa = fil.upright()
    w = np.zeros(fil.ndof)
    w[0] = 0.5
    return fil, qa, fil.perturb(qa, w)


def tracked(tracker, qa, qb):
    """(frames, ends, log) of a whole edge tracking."""
    frames = []
    ends, log = tracker.track(qa, qb, lambda new, progress: frames.extend(new))
    return frames, ends, log


def test_bisection_converges_onto_a_known_boundary():
    fil, qa, qb = states()
    tracker = PlaneBoundary(fil, qa, edge=0.1234, delta=1e-7, segment=1.0, total=3.0)
    frames, (ca, cb), log = tracked(tracker, qa, qb)
    assert (ca.label, cb.label) == ("A", "B")
    x = fil.difference(frames[-1][2], qa)[0]
    assert abs(x - 0.1234) < 1e-7                       # the edge trajectory sits on the boundary
    assert log[0]["distance_after"] <= 1e-7 and log[0]["distance_before"] == pytest.approx(0.5)
    # one bisection halves the distance: 0.5 -> 1e-7 takes ceil(log2(5e6)) = 23 trials, then none
    # while the (frozen) pair stays put; plus the two end classifications
    assert tracker.trials == 2 + 23 + 2                 # and the final check of the pair's endings
    assert [entry["t"] for entry in log] == [0.0, 1.0, 2.0, 3.0] and log[-1]["held"]


def test_same_attractor_or_a_third_basin_is_reported():
    fil, qa, qb = states()
    with pytest.raises(EdgeFailure, match="same state"):
        PlaneBoundary(fil, qa, edge=0.9).track(qa, qb)
    with pytest.raises(EdgeFailure, match="third state .* also with the time step divided by 4"):
        PlaneBoundary(fil, qa, edge=0.1234, third=0.25).track(qa, qb)


@pytest.mark.parametrize("third_below", [2, 4])
def test_a_third_state_that_a_finer_time_step_removes_is_no_basin(third_below):
    """A trial ending in a third state is run again with dt/2, then dt/4; where one of them ends in an
    attractor (the state was the fixed step's, as at (pi/4, 1, 125.4)) that label decides and the
    bisection converges onto the boundary as without it (the first trial, at 0.25, is the third state)."""
    fil, qa, qb = states()
    messages = []
    tracker = PlaneBoundary(fil, qa, edge=0.1234, third=0.25, third_below=third_below, delta=1e-7, total=1.0)
    tracker.say = messages.append
    frames, (ca, cb), log = tracked(tracker, qa, qb)
    assert abs(fil.difference(frames[-1][2], qa)[0] - 0.1234) < 1e-7
    assert tracker.trials == 2 + 23 + third_below // 2 + 2
    assert any("ended in P2" in m and f"in B with dt/{third_below}" in m for m in messages)


def test_a_trial_that_never_settles_is_followed_as_the_edge():
    fil, qa, qb = states()
    tracker = PlaneBoundary(fil, qa, edge=0.1234, third=0.25, third_label="quasi-periodic", total=3.0)
    frames, _, log = tracked(tracker, qa, qb)
    assert log[-1]["lingering"] == "quasi-periodic" and log[-1]["held"] is None
    assert abs(fil.difference(frames[-1][2], qa)[0] - 0.25) < 1e-3        # the lingering trial's state
    assert frames[-1][0] == pytest.approx(3.0)


class UnstablePlane(PlaneBoundary):
    """The boundary plane repels: a member's distance from it grows by exp(rate * duration)."""

    def __init__(self, *args, rate, **kw):
        super().__init__(*args, **kw)
        self.rate = rate

    def advance(self, member, duration):
        x = self.fil.difference(member.q, self.origin)[0]
        w = np.zeros(self.fil.ndof)
        w[0] = (x - self.edge) * (np.exp(self.rate * duration) - 1)
        return self.member(self.fil.perturb(member.q, w))


def test_a_pair_parted_too_far_is_advanced_over_half_a_segment():
    """Members 1e-7 apart about a plane that repels at rate 20 part by 48 rad over a segment of 1 and by
    2e-3 over half of one: each segment is then advanced over 0.5 (the midpoint of states 48 rad apart is
    no state near the edge), and the edge still held."""
    fil, qa, qb = states()
    tracker = UnstablePlane(fil, qa, edge=0.1234, rate=20.0, delta=1e-7, segment=1.0, total=2.0)
    frames, _, log = tracked(tracker, qa, qb)
    refinements = [entry for entry in log if "segment" in entry]
    assert [entry["segment"] for entry in refinements] == [0.5] * 4
    assert [entry["t"] for entry in refinements] == [0.0, 0.5, 1.0, 1.5]
    assert max(entry["distance_before"] for entry in refinements[1:]) < 0.5
    assert frames[-1][0] == pytest.approx(2.0)
    slow = UnstablePlane(fil, qa, edge=0.1234, rate=2.0, delta=1e-7, segment=1.0, total=2.0)
    assert [entry["segment"] for entry in tracked(slow, qa, qb)[2] if "segment" in entry] == [1.0, 1.0]
    # after halved steps the last one stops at the total: 0.75 left (parting the pair by 0.33 rad), not a
    # whole segment past it
    short = UnstablePlane(fil, qa, edge=0.1234, rate=20.0, delta=1e-7, segment=1.0, total=1.75)
    frames, _, log = tracked(short, qa, qb)
    assert [entry["segment"] for entry in log if "segment" in entry] == [0.5, 0.5, 0.75]
    assert frames[-1][0] == pytest.approx(1.75)


def test_bisect_input_checks(tmp_path):
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "-bisect_b is required" in res.stderr
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-bisect_b", "arc", "-bisect_horizon", 2,
                   "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "-bisect_horizon 2.0 is out of range" in res.stderr
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-bisect_b", tmp_path / "none.h5",
                   "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "cannot read a state" in res.stderr


@pytest.mark.slow
def test_bisect_reports_ends_in_the_same_state_under_mpi(tmp_path):
    # f = 20: the upright state and the rest arc both end steady (upright); two ranks, no deadlock
    res = run_fila("bisect", "-fil_f", 20, "-bisect_a", "upright", "-bisect_b", "arc", "-bisect_horizon", 3,
                   "-bisect_window", 1, "-o", tmp_path / "e.h5", mpi=2, timeout=300)
    assert res.returncode == 1 and "both states end in the same state (steady)" in res.stderr


def test_members_continue_the_trajectory_their_trial_classified():
    """A member advanced segment by segment is the trajectory a trial from its start integrates, to the
    bit; restarting it at each segment (as the tracker once did) moves it by the start's own error,
    a hundred times the bisection's delta, so a pair delta apart could not keep its sides."""
    p = FilamentParams(N=10, f=60.0)
    fil = Filament(p)
    tracker = EdgeTracker(fil, relaxation_time(p), EdgeSettings())
    q0 = fil.perturb(fil.arc(), np.full(fil.ndof, 0.05))
    member = tracker.advance(tracker.advance(tracker.member(q0), 0.1), 0.1)
    trial, _ = tracker.integrate(q0, 0.2)
    restarted, _ = tracker.integrate(tracker.integrate(q0, 0.1)[0], 0.1)
    assert np.array_equal(member.q, trial)
    assert tracker.distance(restarted, trial) > 100 * EdgeSettings().delta


def test_settle_continues_a_given_trajectory_with_its_own_clock():
    """settle on an integrator already at q0 (the final check of a member) is settle from q0 itself, its
    times counted from there: the same classification and samples, to the bit, also 0.3 tau on."""
    p = FilamentParams(N=10, f=60.0)
    fil = Filament(p)
    tau = relaxation_time(p)
    s = SettleSettings(t_min=0.4, t_max=0.8, check=0.2, window=0.4, start_time=0.0)
    tracker = EdgeTracker(fil, tau, EdgeSettings())
    member = tracker.advance(tracker.member(fil.perturb(fil.arc(), np.full(fil.ndof, 0.05))), 0.3)
    q = member.q.copy()
    fresh = settle(fil, tau, q, s)
    continued_from_start = settle(fil, tau, q, s, integrator=tracker.member(q))
    assert fresh[0].label == continued_from_start[0].label and fresh[1] == continued_from_start[1]
    assert all(np.array_equal(a[1], b[1]) and a[0] == b[0] for a, b in zip(fresh[2], continued_from_start[2]))
    continued = settle(fil, tau, q, s, integrator=member)
    assert continued[1]["steps"] == fresh[1]["steps"]
    assert continued[1]["t_end"] == pytest.approx(fresh[1]["t_end"])
    assert continued[2][0][0] == pytest.approx(fresh[2][0][0])


@pytest.mark.slow
def test_sigterm_stops_bisect_during_a_trial(tmp_path):
    """fila bisect obeys the batch system's SIGTERM within a trial: status 143 and why, nothing written
    (it once ignored the signal until the whole edge trajectory was done)."""
    cmd = [sys.executable, "-m", "fila_petsc", "bisect", "-fil_N", "10", "-fil_f", "40", "-bisect_a", "upright",
           "-bisect_b", "arc", "-bisect_horizon", "40", "-o", str(tmp_path / "e.h5")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(5)                      # inside the first trial: at least 40 tau, some 10 s here
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "by a signal" in err and "nothing written" in err
    assert not (tmp_path / "e.h5").exists()


class PlaneEnding(EdgeTracker):
    """Real integrations, but each trial labelled at once by the side of a plane its start lies on."""

    def __init__(self, fil, tau, origin, **kw):
        super().__init__(fil, tau, EdgeSettings(**kw))
        self.origin = origin

    def ending(self, q, extensions=3, member=None):
        self.trials += 1
        return Classification("B" if self.fil.difference(q, self.origin)[0] > 0.25 else "A", 1.0, [0.4])


def test_a_stopped_edge_tracking_resumes_bit_for_bit():
    """The progress a tracker reports after a segment, packed as a checkpoint and unpacked, continues the
    edge trajectory exactly as the run that was never stopped: the same frames, log and trial count."""
    p = FilamentParams(N=10, f=60.0)
    fil = Filament(p)
    qa = fil.arc()
    w = np.full(fil.ndof, 0.02)
    w[0] = 0.5
    qb = fil.perturb(qa, w)
    settings = dict(segment=0.04, total=0.12, delta=1e-3)

    def run(resume=None, stop_at=None):
        frames, saved = [], []

        def report(new, progress):
            frames.extend(new)
            if progress is not None:
                saved.append(unpack_progress(_unpack(_pack(pack_progress(progress, 2e-3)))))
                if progress["t"] == stop_at:
                    raise EdgeStopped("stopped")

        tracker = PlaneEnding(fil, relaxation_time(p), qa, **settings)
        try:
            ends, log = tracker.track(qa, qb, report, resume=resume)
        except EdgeStopped:
            return frames, saved, None, tracker.trials
        return frames, log, ends, tracker.trials

    whole, log, ends, trials = run()
    first, saved, _, _ = run(stop_at=0.04)
    rest, log2, ends2, trials2 = run(resume=saved[-1])
    assert [e.label for e in ends] == ["A", "B"] and [e.label for e in ends2] == ["A", "B"]
    assert log2 == log and trials2 == trials and len(log) == 4
    assert len(first + rest) == len(whole)
    for x, y in zip(first + rest, whole):
        assert x[0] == y[0] and np.array_equal(x[2], y[2]) and np.array_equal(x[3], y[3])


@pytest.mark.slow
def test_bisect_stopped_by_sigterm_resumes_to_the_same_file(tmp_path):
    """A real edge tracking (N = 10, between the upright state and in-plane beating) stopped by SIGTERM
    after its first segment keeps PATH.partial; a resume with another -bisect_delta is refused naming
    it; -bisect_resume then finishes it with the frames of the run never stopped, to the bit."""
    p = FilamentParams(N=10, f=60.0)
    fil = Filament(p)
    w = np.zeros(fil.ndof)
    w[1::3] = 0.05                                   # in the (x, z) plane: in-plane beating
    np.save(tmp_path / "b.npy", fil.perturb(fil.upright(), w))
    args = ["bisect", "-fil_N", 10, "-fil_f", 60, "-bisect_a", "upright", "-bisect_b", tmp_path / "b.npy",
            "-bisect_horizon", 2, "-bisect_window", 1, "-bisect_delta", 1e-2, "-bisect_segment", 0.2,
            "-bisect_time", 0.4, "-bisect_orbit", "false"]
    run_fila(*args, "-o", tmp_path / "whole.h5", check=0)
    out = tmp_path / "e.h5"
    proc = subprocess.Popen([sys.executable, "-m", "fila_petsc", *map(str, args), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if "edge t = 0.20" in line:
            proc.send_signal(signal.SIGTERM)
            break
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "-bisect_resume" in err and "to t = 0.2 tau" in err, err
    assert not out.exists() and (tmp_path / "e.h5.partial").exists()
    res = run_fila(*args, "-o", out)
    assert res.returncode == 1 and "-bisect_resume" in res.stderr
    res = run_fila(*args, "-o", out, "-bisect_resume", "-bisect_delta", 2e-2)
    assert res.returncode == 1 and "-bisect_delta: 0.01 -> 0.02" in res.stderr, res.stderr
    res = run_fila(*args, "-o", out, "-bisect_resume", check=0)
    assert "resumed at edge t = 0.20 tau" in res.stdout
    with h5py.File(out, "r") as fh, h5py.File(tmp_path / "whole.h5", "r") as ref:
        for name in ("t", "q", "centres"):
            assert np.array_equal(fh["trajectory"][name][()], ref["trajectory"][name][()])
        assert json.loads(fh.attrs["summary"])["trials"] == json.loads(ref.attrs["summary"])["trials"]


def test_only_a_trajectory_that_returns_closely_is_handed_to_the_shooting():
    """The edge orbit's hand-off (drivers/edge.py): a stretch that returns to 5 % of its spread or better
    starts the shooting (here the orbit solve itself is not reached: the start is checked first); one that
    returns less closely, or not at all, is reported as not periodic and no orbit is sought."""
    from fila_petsc.drivers.edge import CLOSURE, edge_orbit
    from fila_petsc.states.guess import closest_return
    t = np.linspace(0, 2.0, 2001)
    circle = np.stack([np.cos(2 * np.pi * t / 0.3), np.sin(2 * np.pi * t / 0.3), np.zeros_like(t)], 1)
    spiral = circle * np.exp(0.3 * t / 0.3)[:, None]               # grows 35 % a period: returns 7 % off
    log = [{"t": 0.0, "distance_after": 1e-7}, {"t": 1.0, "distance_after": 1e-7}]
    for tip, start in [(spiral, "returns only"), (np.exp(-t)[:, None] * [1.0, 0, 0], "does not return")]:
        summary, said = {}, []
        assert edge_orbit(None, t, tip, None, log, summary, log=said.append) is None
        assert start in said[-1] and "no orbit sought" in said[-1]
        assert (summary["edge_orbit_start"] is None) == (start == "does not return")
    start = closest_return(t, circle, [0.0, 1.0])
    assert start[2] < CLOSURE and start[1] == pytest.approx(0.3, rel=1e-3)
