"""Mirror-symmetric shooting (-orbit_symmetry mirror): P1 at kappa0 = pi/2 is its own reflection y -> -y
half a period later, and is solved as a fixed point of S Phi_{T/2}. Checked against facts that do not
depend on the half-period map: the model's equivariance under S, the full-period map's orbit and
multipliers (the squares of the half map's), central differences of the new residual, and the fold at
f = 70.84 that the full-period map (BDF2, 200 steps) puts where the symmetry breaks."""
import json
import os

import numpy as np
import pytest

from conftest import DATA, run_fila
from fila_petsc.integrate.bdf import flow_map
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.periodic import PeriodicProblem
from fila_petsc.problems.point import Point
from fila_petsc.problems.shooting_tangent import ShootingTangent
from fila_petsc.solvers.accuracy import Accuracy
from fila_petsc.spectra.floquet import multipliers
from fila_petsc.states.orbit import solve_orbit

with open(os.path.join(DATA, "p1_kappa0_pi2.json")) as fh:
    P1 = json.load(fh)
KAPPA0 = P1["kappa0"]


def p1_state(f):
    s = next(s for s in P1["states"] if abs(s["f"] - f) < 0.01)
    return np.array(s["q"]), s["T"]


def test_the_model_is_equivariant_under_the_mirror():
    fil = Filament(FilamentParams(f=60.0, kappa0=KAPPA0, beta=1.2))
    rng = np.random.default_rng(1)
    q = fil.perturb(fil.arc(turning=0.5), 0.05 * rng.standard_normal(fil.ndof))
    w = 0.01 * rng.standard_normal(fil.ndof)
    assert np.array_equal(fil.mirror(fil.mirror(q)), q)
    assert np.array_equal(fil.mirror(q)[0], q[0])                       # the clamped base lies in the plane
    assert np.max(np.abs(fil.rhs(fil.mirror(q)) - fil.mirror_increments(fil.rhs(q)))) <= 1e-16
    assert np.max(np.abs(fil.difference(fil.mirror(fil.perturb(q, w)),
                                        fil.perturb(fil.mirror(q), fil.mirror_increments(w))))) < 1e-15
    moved = fil.difference(flow_map(fil, fil.mirror(q), 0.01, 20, 5), fil.mirror(flow_map(fil, q, 0.01, 20, 5)))
    assert np.max(np.abs(moved)) < 1e-11


def test_mirror_orbit_is_the_full_period_orbit_with_squared_multipliers():
    q, T = p1_state(100.0)
    p = FilamentParams(f=100.0, kappa0=KAPPA0)
    solved = {}
    for symmetry in ("none", "mirror"):
        pb = PeriodicProblem(p, steps=200, accuracy=Accuracy(1e-10), order=5, symmetry=symmetry)
        point, info = solve_orbit(pb, q, T, guess_is_orbit=True)
        mu, _, _ = multipliers(pb, point, nev=4)
        solved[symmetry] = (point, np.asarray(mu), pb)
    (full, mu_full, _), (half, mu_half, pb) = solved["none"], solved["mirror"]
    assert half.T == pytest.approx(full.T, rel=3e-7)                    # two maps, one orbit (BDF5 errors ~1e-7)
    fil = pb.filament()
    # the mirror orbit closes after a whole period of the full-period map, and is S of itself half a period on
    end = flow_map(fil, half.q, half.T * pb.tau, 200, 5)
    assert np.max(np.abs(fil.difference(end, half.q))) < 1e-5
    halfway = flow_map(fil, half.q, half.T * pb.tau / 2, 100, 5)
    assert np.max(np.abs(fil.difference(halfway, fil.mirror(half.q)))) < 1e-9
    squares = mu_half[:4] ** 2                                          # (S Phi_{T/2})^2 = Phi_T
    assert max(np.min(np.abs(squares - m)) for m in mu_full[:4]) < 1e-4
    assert np.min(np.abs(mu_half[:4] - mu_full[1])) > 0.5                # the half map's own, not the orbit's
    states, energy = pb.one_period(fil, half)
    assert len(states) == 201 and np.max(np.abs(fil.difference(states[-1], states[0]))) < 1e-9


@pytest.mark.parametrize("segments", [1, 2])
def test_mirror_residual_jacobian_against_central_differences(segments):
    q, T = p1_state(100.0)
    p = FilamentParams(f=100.0, kappa0=KAPPA0)
    pb = PeriodicProblem(p, steps=40, accuracy=Accuracy(1e-10), order=3, segments=segments, symmetry="mirror")
    fil = pb.filament()
    point = pb.with_stations(Point(fil.canonical(q), T, 100.0))
    stations, fhat = pb.stations(point), pb.flow_normal(fil, q)
    rng = np.random.default_rng(2)
    X = np.append(1e-3 * rng.standard_normal(pb.nu - 1), T * 1.001)    # away from the solution
    V = np.append(rng.standard_normal(pb.nu - 1), 0.3)
    jac = ShootingTangent(pb, fil, stations, fhat)
    jac.set_base(X)
    h = 1e-5
    central = (pb.shooting_residual(fil, stations, fhat, X + h * V)
               - pb.shooting_residual(fil, stations, fhat, X - h * V)) / (2 * h)
    assert np.max(np.abs(jac.apply(V) - central)) < 1e-6 * np.max(np.abs(central))


def p1_file(path, f):
    """A one-point periodic branch file holding the P1 state at f: a start for the commands."""
    from fila_petsc.io.branch_file import BranchWriter
    q, T = p1_state(f)
    w = BranchWriter(str(path), {"branch": "periodic", "param": "f"}, FilamentParams(f=f, kappa0=KAPPA0), "", 1.0, {})
    w.add_point(Point(q, T, f, n_unstable=0, eigenvalues=np.array([1.0 + 0j]), measures={"n_trivial": 1}))
    w.finish("test")
    return path


def test_fila_orbit_reports_the_orbits_multipliers_and_the_half_maps(tmp_path):
    start = p1_file(tmp_path / "start.h5", 100.0)
    run_fila("orbit", "-fil_kappa0", KAPPA0, "-fil_f", 100.0, "-orbit_init_file", start, "-orbit_symmetry", "mirror",
             "-orbit_steps", 100, "-orbit_order", 5, "-accuracy", 1e-8, "-summary", tmp_path / "o.json", "-quiet",
             check=0)
    s = json.loads((tmp_path / "o.json").read_text())
    mu = np.array([complex(*z) for z in s["floquet_multipliers"]])
    half = np.array([complex(*z) for z in s["half_period_multipliers"]])
    assert s["symmetry"] == "mirror" and s["stable"] and s["unit_multipliers"] == 1
    assert np.max(np.abs(half ** 2 - mu)) < 1e-12 and np.min(np.abs(half[1:3] - mu[1:3])) > 0.5
    assert s["period"] == pytest.approx(p1_state(100.0)[1], rel=1e-3)


@pytest.mark.slow
def test_mirror_branch_breaks_the_symmetry_where_the_full_period_map_folds(tmp_path):
    """The full-period BDF2 branch turns at a fold at f = 70.838 (studies/study3_curved/findings.md): the imperfect
    pitchfork of a map that does not keep the symmetry. Shot over half a period, the branch goes straight
    on, and a real multiplier of S Phi_{T/2} crosses -1 there (the pitchfork), the unstable count 2 -> 1."""
    from fila_petsc.io.branch_file import read_branch
    start = p1_file(tmp_path / "start.h5", 71.258)
    out = tmp_path / "mirror.h5"
    run_fila("continue", "-cont_branch", "periodic", "-fil_kappa0", KAPPA0, "-fil_f", 71.258, "-cont_init_file", start,
             "-cont_end", 70.0, "-orbit_symmetry", "mirror", "-orbit_order", 5, "-orbit_steps", 100,
             "-cont_ds", 0.1, "-cont_ds_max", 0.3, "-accuracy", 1e-8, "-o", out, check=0)
    meta, _, pts, special = read_branch(str(out))
    assert meta["orbit_symmetry"] == "mirror"
    lam = [p.lam for p in pts]
    assert np.all(np.diff(lam) < 0)                                      # no turn
    kinds = [(s["type"], float(s["lam"]), int(s["n_before"]), int(s["n_after"])) for s in special]
    breaking = [k for k in kinds if k[0] == "symmetry breaking"]
    assert len(breaking) == 1, kinds
    assert 70.4 < breaking[0][1] < 70.84 and breaking[0][2:] == (2, 1)


@pytest.mark.parametrize("args, text", [
    (["-fil_kappa0", 0], "-orbit_symmetry mirror: mirror symmetry needs kappa0 != 0 or beta != 1"),
    (["-fil_kappa0", KAPPA0, "-orbit_steps", 101], "-orbit_steps 101 must be a multiple of 2 x -orbit_segments (2)"),
    (["-fil_kappa0", KAPPA0, "-fil_planar", "true"], "needs the 3D model"),
])
def test_mirror_bad_input_is_reported_before_work(tmp_path, args, text):
    guess = p1_file(tmp_path / "g.h5", 100.0)
    res = run_fila("orbit", "-orbit_init_file", guess, "-orbit_T", 0.2, "-orbit_symmetry", "mirror", *args)
    assert res.returncode == 2 and text in res.stderr, res.stderr
    res = run_fila("continue", "-cont_branch", "steady", "-cont_end", 50, "-orbit_symmetry", "mirror", "-o",
                   tmp_path / "s.h5")
    assert res.returncode == 2 and "-orbit_symmetry mirror is a symmetry of orbits" in res.stderr, res.stderr


def test_a_mirror_orbit_traversed_three_times_is_told():
    """P1 traversed three times is a converged orbit of the 3 T mirror map too; with 100 steps over 3 T
    its return after T falls between steps and misses the on-step threshold by the map's own error
    (1.7e-3 of its extent: so it was returned as 3 T at (5pi/8, 1, 290), its multipliers cubed)."""
    from fila_petsc.states.orbit import repeats
    q, T = p1_state(100.0)
    pb = PeriodicProblem(FilamentParams(f=100.0, kappa0=KAPPA0), steps=100, accuracy=Accuracy(1e-10), order=5,
                         symmetry="mirror")
    thrice, _ = solve_orbit(pb, q, 3 * T, guess_is_orbit=True)
    assert thrice.T == pytest.approx(3 * T, rel=2e-3)
    assert repeats(pb, pb.filament(), thrice) == 3
