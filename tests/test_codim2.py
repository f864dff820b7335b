"""fila continue -cont_codim2: special points followed in two parameters. The steady Hopf curve in
(kappa0, f) against the Hopf point that one-parameter continuation locates by bisection at another
kappa0 and against the published value; the codimension-two locators on closed forms."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from fila_petsc.continuation.codim2 import real_axis_end, turn_vertex
from fila_petsc.io.branch_file import read_branch
from fila_petsc.problems.point import CurvePoint, Point
from conftest import DATA, run_fila

K2, K3 = 1.5707963267948966, 2.356194490192345


@pytest.fixture(scope="module")
def steady_k2(tmp_path_factory):
    """The steady branch at kappa0 = pi/2 from f = 20 to 40: its two Hopf points (off-plane 27.98,
    in-plane 35.29)."""
    steady = tmp_path_factory.mktemp("k2") / "steady.h5"
    run_fila("continue", "-fil_kappa0", K2, "-fil_f", 20, "-cont_end", 40, "-cont_nev", 8, "-o", steady, "-quiet",
             check=0)
    return steady


@pytest.fixture(scope="module")
def steady_k3(tmp_path_factory):
    """The steady branch at kappa0 = 3pi/4 from f = 15 to 20, its off-plane Hopf point located by
    bisection (17.758)."""
    one = tmp_path_factory.mktemp("k3") / "one.h5"
    run_fila("continue", "-fil_kappa0", K3, "-fil_f", 15, "-cont_end", 20, "-cont_nev", 8, "-cont_locate_tol", 1e-4,
             "-o", one, "-quiet", check=0)
    return one


@pytest.fixture(scope="module")
def hopf_curve_k2(steady_k2):
    """The off-plane Hopf point of steady_k2 followed in kappa0 from pi/2 to 3pi/4: (curve file, summary
    file, the run's output)."""
    curve = steady_k2.parent / "curve.h5"
    res = run_fila("continue", "-fil_kappa0", K2, "-fil_f", 20, "-cont_nev", 8, "-cont_init_file", steady_k2,
                   "-cont_special", 0, "-cont_codim2", "kappa0", "-cont_end", K3, "-cont_ds", 0.1, "-cont_ds_max", 0.2,
                   "-cont_locate_tol", 1e-5, "-o", curve, "-summary", curve.with_suffix(".json"), check=0)
    return curve, curve.with_suffix(".json"), res.stdout


def test_turn_vertex_and_real_axis_end_on_closed_forms():
    # two branch points meeting: lam2 = 1.35 - 0.02 (lam - 70)^2 about the turn (a parabola: exact)
    lam = np.array([61.0, 66.0, 71.0, 75.0])
    pts = [CurvePoint(None, None, x, lam2=1.35 - 0.02 * (x - 70.0) ** 2) for x in lam]
    x, y, err = turn_vertex(pts)
    assert abs(x - 70.0) < 1e-9 and abs(y - 1.35) < 1e-12 and max(err) < 1e-8
    pts[-1].lam2 += 1e-3                                            # a cubic part: the errors say so
    assert min(turn_vertex(pts)[2]) > 1e-5
    # a torus pair reaching the real axis where 1 - cos(arg mu) falls linearly to 0 at kappa0 = 2.1
    kappa0 = np.array([1.8, 1.9, 2.0])
    angle = np.arccos(1 - 0.3 * (2.1 - kappa0))
    pts = [CurvePoint(None, None, 40 + 10 * k, lam2=k, critical=complex(np.cos(a), np.sin(a)))
           for k, a in zip(kappa0, angle)]
    lam, lam2, err = real_axis_end("torus", pts)
    assert abs(lam2 - 2.1) < 1e-9 and max(err) < 1e-9 and abs(lam - 61.0) < 1e-9


@pytest.mark.slow
def test_hopf_curve_in_kappa0_meets_the_located_hopf_point_and_the_published_value(tmp_path, hopf_curve_k2,
                                                                                    steady_k3):
    """The off-plane Hopf point of the steady branch at kappa0 = pi/2 (f = 27.980), followed in kappa0 to
    3pi/4, lands where one-parameter continuation at 3pi/4 locates it by bisection (17.758; published
    17.8, docs/published_values.md)."""
    curve, summary_file, stdout = hopf_curve_k2
    meta, _, pts, special = read_branch(curve)
    assert meta["branch"] == "codim2" and meta["kind"] == "hopf" and meta["param2"] == "kappa0", stdout
    assert pts[-1].lam2 == K3 and len(pts) >= 5 and not special
    for p in pts:                                                    # every point a Hopf point
        assert abs(p.critical.real) < 1e-3 and p.critical.imag > 10
    assert np.all(np.diff([p.lam for p in pts]) < 0)              # f falls as kappa0 grows
    _, _, _, located = read_branch(steady_k3)
    hopf = [sp for sp in located if sp["type"] == "hopf"][0]
    lo, hi = sorted(hopf["lam_bracket"])
    assert lo - 2e-4 <= pts[-1].lam <= hi + 2e-4, (pts[-1].lam, lo, hi)
    assert abs(pts[-1].lam - 17.8) / 17.8 < 0.005
    summary = json.load(open(summary_file))
    assert summary["param2"] == "kappa0" and summary["branches"][0]["lam2_range"] == [K2, K3]
    res = run_fila("plot", "curve", curve, "-o", tmp_path / "curve.png", check=0)
    assert (tmp_path / "curve.png").stat().st_size > 10000, res.stderr
    res = run_fila("plot", "bifurcation", curve, "-o", tmp_path / "no.png")
    assert res.returncode == 2 and "is a curve of fila continue -cont_codim2" in res.stderr


def test_values_besides_the_critical_ones():
    """A fold's Jordan pair at 1 split by the differences, one member taken as the time shift's: only the
    critical one is left out, and the real multiplier past -1 is the one unstable value besides (a
    fold-flip's count); of a Hopf pair both members are left out, not the next pair."""
    from types import SimpleNamespace
    from fila_petsc.continuation.codim2 import Curve

    curve = Curve(None, None, "f", "kappa0", "fold", 8)
    mu = np.array([1 + 0.0153j, 1 - 0.0153j, -1.2758, 0.2 + 0.2j, 0.2 - 0.2j, 0.009])
    periodic = SimpleNamespace(problem=SimpleNamespace(kind="periodic"),
                               nontrivial=lambda values, point: np.delete(values, point.trivial))
    orbit = Point(None, None, None, trivial=[0])                      # only its trivial multiplier is read
    rest = curve.others(periodic, orbit, mu, mu[1])
    assert sorted(rest.real) == sorted(np.delete(mu, [0, 1]).real)
    assert curve.unstable_others(periodic, orbit, mu, mu[1]) == 1
    lam = np.array([22.739j, -22.739j, -0.31 + 11.83j, -0.31 - 11.83j, -58.8])
    steady = SimpleNamespace(problem=SimpleNamespace(kind="steady"))
    hopf = Curve(None, None, "f", "beta", "hopf", 8)
    state = Point(None, None, None)
    np.testing.assert_array_equal(np.sort_complex(hopf.others(steady, state, lam, lam[0])), np.sort_complex(lam[2:]))
    assert hopf.unstable_others(steady, state, lam + 0.5, lam[0] + 0.5) == 2


@pytest.mark.slow
def test_double_hopf_on_the_off_plane_hopf_curve_in_beta(tmp_path, steady_k3):
    """At kappa0 = 3pi/4 the off-plane Hopf point (17.758 at beta = 1) rises with beta past the in-plane one
    (35.319, which beta, the stiffness out of the rest plane, hardly moves): on the off-plane Hopf curve
    followed in beta the in-plane pair crosses, a double Hopf point (measured: f = 35.31944, beta =
    1.404750). An independent one-parameter steady branch at its beta has both pairs crossing there, the
    unstable count going 0 -> 4 within 1e-4 of its f (at beta 1e-5 away the two Hopf points part by 9e-4:
    the curve's slope df/dbeta is about 87)."""
    curve = tmp_path / "curve.h5"
    res = run_fila("continue", "-fil_kappa0", K3, "-fil_f", 15, "-cont_nev", 8, "-cont_init_file", steady_k3,
                   "-cont_special", 0, "-cont_codim2", "beta", "-cont_end", 1.45, "-cont_ds", 0.1, "-cont_ds_max", 0.2,
                   "-cont_locate_tol", 1e-5, "-o", curve, check=0)
    _, _, pts, special = read_branch(curve)
    (dh,) = special
    assert dh["type"] == "double Hopf", res.stdout
    assert max(dh["lam_fit_error"], dh["lam2_fit_error"]) < 1e-4
    before = [p.n_unstable_other for p in pts if p.lam2 < dh["lam2"]]
    after = [p.n_unstable_other for p in pts if p.lam2 > dh["lam2"]]
    assert set(before) == {0} and set(after) == {2}
    at = tmp_path / "at.h5"
    run_fila("continue", "-fil_kappa0", K3, "-fil_beta", repr(dh["lam2"]), "-fil_f", 34, "-cont_end", 37, "-cont_nev", 8,
             "-cont_locate_tol", 1e-5, "-o", at, "-quiet", check=0)
    hopfs = [sp for sp in read_branch(at)[3] if sp["type"] == "hopf"]
    assert hopfs[0]["n_before"] == 0 and hopfs[-1]["n_after"] == 4
    for sp in hopfs:
        assert min(abs(x - dh["lam"]) for x in sp["lam_bracket"]) < 1e-4, (sp["lam_bracket"], dh["lam"])


@pytest.mark.slow
def test_codim2_bad_input(tmp_path, steady_k2, hopf_curve_k2):
    steady = steady_k2
    base = ["-fil_f", 20, "-cont_init_file", steady, "-cont_special", 0, "-cont_end", K3, "-o", tmp_path / "c.h5"]
    res = run_fila("continue", "-fil_kappa0", K2, *base, "-cont_codim2", "f")
    assert res.returncode == 2 and "-cont_codim2 f is -cont_param" in res.stderr
    res = run_fila("continue", "-fil_kappa0", 1.5, *base, "-cont_codim2", "kappa0")
    assert res.returncode == 2 and "-fil_kappa0: the file has" in res.stderr
    res = run_fila("continue", "-fil_kappa0", K2, *base, "-cont_codim2", "kappa0", "-cont_branch", "periodic")
    assert res.returncode == 2 and "follow its special points with -cont_branch steady" in res.stderr
    res = run_fila("continue", "-fil_kappa0", K2, *base[:4], "-cont_special", "0,1", "-cont_end", 30,
                   "-o", tmp_path / "d.h5")
    assert res.returncode == 2 and "a list of special points needs -cont_codim2" in res.stderr
    res = run_fila("continue", "-fil_kappa0", K2, *base[:4], "-cont_special", 3, "-cont_codim2", "kappa0",
                   "-cont_end", K3, "-o", tmp_path / "d.h5")
    assert res.returncode == 2 and "-cont_special 3 is out of range" in res.stderr
    res = run_fila("continue", "-fil_kappa0", K2, *base[:4], "-cont_special", "0,0", "-cont_codim2", "kappa0",
                   "-cont_end", K3, "-o", tmp_path / "d.h5")
    assert res.returncode == 2 and "names a special point twice" in res.stderr
    curve = hopf_curve_k2[0]
    res = run_fila("continue", "-fil_kappa0", K2, "-fil_f", 20, "-cont_init_file", curve, "-cont_special", 0,
                   "-cont_codim2", "kappa0", "-cont_end", K3, "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "is a curve of -cont_codim2" in res.stderr
    res = run_fila("continue", "-fil_kappa0", K2, "-fil_f", 20, "-cont_init_file", curve, "-cont_end", 30,
                   "-o", tmp_path / "e.h5")
    assert res.returncode == 2 and "is a curve of -cont_codim2" in res.stderr


@pytest.mark.slow
def test_branch_point_curve_of_in_plane_beating_in_beta(tmp_path):
    """The branch point of in-plane beating at beta = 1.2 (60 steps a period; planar orbits, off-plane
    multipliers from the 3D block) followed in beta to 1.21. Its first point, relocated on the same
    discrete map, is where bisection located it; at beta = 1.21 one-parameter continuation from its own
    IVP (another start phase: another fixed-step map, whose crossing differs by O(dt^2)) locates it
    within the sum of the two time-step error estimates (measured: 0.052 apart, estimates 0.0095 and
    0.056)."""
    starts = {}
    for beta, f in ((1.2, 45.5), (1.21, 46.3)):
        ivp = tmp_path / f"ivp{beta}.h5"
        run_fila("ivp", "-fil_planar", "true", "-fil_beta", beta, "-fil_f", f, "-ivp_t_final", 4, "-ivp_dt", 0.002,
                 "-ivp_output_dt", 0.005, "-quiet", "-o", ivp, check=0)
        out = tmp_path / f"bp{beta}.h5"
        run_fila("continue", "-fil_planar", "false", "-fil_beta", beta, "-fil_f", f, "-cont_branch", "periodic",
                 "-cont_init_file", ivp, "-cont_end", f + 0.9, "-orbit_steps", 60, "-cont_locate_tol", 1e-4,
                 "-o", out, "-quiet", check=0)
        (bp,) = read_branch(out)[3]
        assert bp["type"] == "branch point"
        starts[beta] = (out, bp)
    curve = tmp_path / "curve.h5"
    res = run_fila("continue", "-fil_planar", "false", "-fil_beta", 1.2, "-fil_f", 45.5, "-cont_branch", "periodic",
                   "-cont_init_file", starts[1.2][0], "-cont_special", 0, "-cont_codim2", "beta", "-cont_end", 1.21,
                   "-orbit_steps", 60, "-cont_ds", 0.02, "-cont_locate_tol", 1e-5, "-o", curve, check=0)
    meta, _, pts, _ = read_branch(curve)
    assert meta["kind"] == "branch point" and pts[-1].lam2 == 1.21 and len(pts) >= 3, res.stdout
    assert all(abs(p.critical.real - 1) < 1e-4 and p.critical.imag == 0 for p in pts)
    lo, hi = sorted(starts[1.2][1]["lam_bracket"])
    assert lo - 1e-4 <= pts[0].lam <= hi + 1e-4
    with h5py.File(curve) as fh:                        # the last point's free parameter is f (it lands on 1.21)
        g = fh["points"][f"{len(pts) - 1:06d}"].attrs
        assert int(g["free"]) == 0 and g["crossing_error_asymptotic"]
        estimate = float(g["crossing_error_estimate"])
    other = starts[1.21][1]
    assert abs(pts[-1].lam - other["lam"]) <= estimate + other["lam_error_estimate"]


@pytest.mark.slow
def test_fold_curve_of_the_elliptical_whirl_in_beta(tmp_path):
    """The elliptical whirl's fold at kappa0 = 0, beta = 1.3 (tests/data/elliptical_whirl_fold_b13.h5: its
    branch across the fold, BDF5, 50 steps a period, fila continue -fil_beta 1.3 -fil_f 110.3 from an
    orbit settled at f = 100) followed in beta to 1.31. A fold is where f is largest along the branch: each
    curve point lies at or just above the highest state of a branch through it, and at beta = 1.31 of an
    independent one-parameter branch (from the beta = 1.3 orbit, continued in f across its fold), within
    the distance its steps leave (measured: 7e-4 above the stored branch's highest state, 4e-5 above the
    new one's). Every curve point has a non-trivial multiplier at 1 (to the finite differences' 0.06
    about a Jordan block)."""
    branch = os.path.join(DATA, "elliptical_whirl_fold_b13.h5")
    orbit = ["-fil_beta", 1.3, "-fil_f", 110.3, "-cont_branch", "periodic", "-orbit_steps", 50, "-orbit_order", 5]
    curve = tmp_path / "curve.h5"
    res = run_fila("continue", *orbit, "-cont_init_file", branch, "-cont_special", 0, "-cont_codim2", "beta",
                   "-cont_end", 1.31, "-cont_ds", 0.05, "-cont_ds_max", 0.1, "-o", curve, check=0)
    meta, _, pts, _ = read_branch(curve)
    assert meta["kind"] == "fold" and pts[-1].lam2 == 1.31 and len(pts) >= 3, res.stdout
    assert all(abs(p.critical - 1) < 0.06 for p in pts)
    assert np.all(np.diff([p.lam for p in pts]) < 0)             # the fold moves down as beta grows
    highest = max([p.lam for p in read_branch(branch)[2]] + list(read_branch(branch)[3][0]["lam_bracket"]))
    assert 0 < pts[0].lam - highest < 2e-3, (pts[0].lam, highest)
    one = tmp_path / "one.h5"
    run_fila("continue", *orbit[:2], "-fil_beta", 1.31, "-fil_f", 107.6, *orbit[4:], "-cont_init_file", branch,
             "-cont_end", 109, "-cont_ds", 0.03, "-cont_ds_max", 0.05, "-cont_max_points", 6, "-o", one, "-quiet",
             check=0)
    _, _, other, located = read_branch(one)
    assert [sp["type"] for sp in located] == ["fold"]
    highest = max([p.lam for p in other] + list(located[0]["lam_bracket"]))
    assert 0 < pts[-1].lam - highest < 2e-4, (pts[-1].lam, highest)


@pytest.mark.slow
def test_two_curves_on_two_ranks_and_a_killed_curve_resumed(tmp_path, steady_k2):
    """The steady branch at kappa0 = pi/2 up to f = 40 has two Hopf points (off-plane 27.98, in-plane
    35.29): -cont_special 0,1 follows both on two ranks into files named by their index; a rerun with
    one of them finds it finished (its identity is its own). A curve stopped by SIGTERM after a few
    points and run again ends with the same points as the uninterrupted one, bit for bit."""
    steady = steady_k2
    assert [sp["type"] for sp in read_branch(steady)[3]][:2] == ["hopf", "hopf"]
    args = ["-fil_kappa0", K2, "-fil_f", 20, "-cont_nev", 8, "-cont_init_file", steady, "-cont_codim2", "kappa0",
            "-cont_end", 1.7, "-cont_ds", 0.05, "-cont_ds_max", 0.1]
    out = tmp_path / "c.h5"
    run_fila("continue", *args, "-cont_special", "0,1", "-o", out, "-quiet", mpi=2, check=0)
    curves = [read_branch(tmp_path / f"c_s00{k}.h5") for k in (0, 1)]
    assert [c[0]["special"] for c in curves] == [0, 1]
    assert curves[0][2][0].lam < 28 < 35 < curves[1][2][0].lam
    assert all(c[2][-1].lam2 == 1.7 for c in curves)
    res = run_fila("continue", *args, "-cont_special", 1, "-o", tmp_path / "c_s001.h5", "-summary",
                   tmp_path / "again.json", check=0)
    assert res.returncode == 0 and "resuming" not in res.stdout and "point 0" not in res.stdout, res.stdout
    full = tmp_path / "full.h5"
    run_fila("continue", *args, "-cont_special", 0, "-cont_ds", 0.02, "-cont_ds_max", 0.02, "-o", full, "-quiet",
             check=0)
    cut = tmp_path / "cut.h5"
    cmd = [sys.executable, "-m", "fila_petsc", "continue", *map(str, args), "-cont_special", "0", "-cont_ds", "0.02",
           "-cont_ds_max", "0.02", "-o", str(cut)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        try:
            with h5py.File(str(cut) + ".partial", "r", locking=False) as fh:
                if int(fh.attrs["points_done"]) >= 4:
                    break
        except (OSError, KeyError, RuntimeError):
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 143
    run_fila("continue", *args, "-cont_special", 0, "-cont_ds", 0.02, "-cont_ds_max", 0.02, "-o", cut, "-quiet",
             check=0)
    a, b = read_branch(full)[2], read_branch(cut)[2]
    assert len(a) == len(b) > 4
    for p, q in zip(a, b):
        assert (p.lam, p.lam2) == (q.lam, q.lam2)
        np.testing.assert_array_equal(p.q, q.q)


@pytest.mark.slow
def test_curves_from_python(tmp_path, steady_k2):
    """fila_petsc.run with a list -cont_special: one curve each, opened (indices passed as integers)."""
    import fila_petsc
    steady = steady_k2
    curves = fila_petsc.run("continue", {"fil_kappa0": K2, "fil_f": 20, "cont_nev": 8, "cont_init_file": str(steady),
                                         "cont_special": [0, 1], "cont_codim2": "kappa0", "cont_end": 1.62,
                                         "cont_ds": 0.05, "quiet": True}, output=str(tmp_path / "c.h5"))
    assert len(curves) == 2 and all(c.kind == "branch" and c.param == "f" for c in curves)
    assert [json.loads(c.attrs["meta"])["special"] for c in curves] == [0, 1]
    for c, f0 in zip(curves, (27.98, 35.29)):
        lam2 = np.asarray(c.measures["lam2"])
        assert lam2[0] == K2 and lam2[-1] == 1.62 and abs(c.measures["lam"][0] - f0) < 0.01
        assert np.all(np.asarray(c.measures["critical_im"]) > 10)       # Hopf points all along
