"""Edge tracking: the bisection logic on a known basin boundary, and fila bisect's input checks."""
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fila_petsc.attractors.classify import Classification
from fila_petsc.attractors.edge import EdgeFailure, EdgeSettings, EdgeTracker
from fila_petsc.attractors.settle import SettleSettings, settle
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.model.tau import relaxation_time
from conftest import run_fila


class PlaneBoundary(EdgeTracker):
    """Frozen dynamics (integrate is the identity) with the basin boundary at a known plane:
    states whose increment from `origin` has component 0 above `edge` end in B, below in A."""

    def __init__(self, fil, origin, edge, third=None, third_label="P2", **kw):
        super().__init__(fil, 1.0, EdgeSettings(**kw))
        self.origin, self.edge, self.third, self.third_label = origin, edge, third, third_label

    def advance(self, member, duration):
        return member

    def integrate(self, q, duration, sample=False):
        return q, ([(0.0, self.fil.tip(q), q, self.fil.positions(q)),
                    (duration, self.fil.tip(q), q, self.fil.positions(q))] if sample else [])

    def ending(self, q, extensions=3, member=None):
        self.trials += 1
        x = self.fil.difference(q, self.origin)[0]
        if self.third is not None and abs(x - self.third) < 1e-3:
            return Classification(self.third_label, 1.0, [0.3, 1.7])
        return Classification("B" if x > self.edge else "A", 1.0, [0.4])


def states():
    fil = Filament(FilamentParams(f=40.0))
    qa = fil.upright()
    w = np.zeros(fil.ndof)
    w[0] = 0.5
    return fil, qa, fil.perturb(qa, w)


def test_bisection_converges_onto_a_known_boundary():
    fil, qa, qb = states()
    tracker = PlaneBoundary(fil, qa, edge=0.1234, delta=1e-7, segment=1.0, total=3.0)
    frames, (ca, cb), log = tracker.track(qa, qb)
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
    with pytest.raises(EdgeFailure, match="third state"):
        PlaneBoundary(fil, qa, edge=0.1234, third=0.25).track(qa, qb)


def test_a_trial_that_never_settles_is_followed_as_the_edge():
    fil, qa, qb = states()
    tracker = PlaneBoundary(fil, qa, edge=0.1234, third=0.25, third_label="quasi-periodic", total=3.0)
    frames, _, log = tracker.track(qa, qb)
    assert log[-1]["lingering"] == "quasi-periodic" and log[-1]["held"] is None
    assert abs(fil.difference(frames[-1][2], qa)[0] - 0.25) < 1e-3        # the lingering trial's state
    assert frames[-1][0] == pytest.approx(3.0)


def test_bisect_input_checks(tmp_path):
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "-bisect_b is required" in res.stderr
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-bisect_b", "arc", "-bisect_horizon", 2,
                   "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "-bisect_horizon 2.0 is out of range" in res.stderr
    res = run_fila("bisect", "-fil_f", 40, "-bisect_a", "upright", "-bisect_b", tmp_path / "none.h5",
                   "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "cannot read a state" in res.stderr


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
