"""Stiffness and anisotropy that vary along the filament (FilamentParams.stiffness_profile, beta_profile):
today's model where they are uniform, the compiled core against the NumPy reference, the moments as the
energy's gradient, and two limits that fix the critical force independently."""
import numpy as np
import pytest

from fila_petsc.model import filament_ref as ref
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams, ParameterError, base_zone
from fila_petsc.model.quaternion import qexp, qmul
from fila_petsc.model.tau import relaxation_time, rhs_jacobian
from conftest import perturbed

N = 12
RNG = np.random.default_rng(4)
K, B = tuple(RNG.uniform(0.3, 3.0, N - 1)), tuple(RNG.uniform(0.5, 2.5, N - 1))


@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("frame", ["material", "lab"])
def test_uniform_profiles_are_the_uniform_model_bit_for_bit(planar, frame):
    p = FilamentParams(N=N, f=60, kappa0=1.2, beta=1.4, frame=frame, planar=planar)
    ones = p.with_(stiffness_profile=(1.0,) * (N - 1), beta_profile=(1.0,) * (N - 1))
    q = perturbed(Filament(p), Filament(p).arc(), 0.1, seed=5)
    assert np.array_equal(Filament(p).rhs(q), Filament(ones).rhs(q))
    assert Filament(p).elastic_energy(q) == Filament(ones).elastic_energy(q)
    assert p.stiffness_profile == () and base_zone(N, 0.3, 1.0, 1.0) == ((), ())


@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("frame", ["material", "lab"])
@pytest.mark.parametrize("twist_scaled", [True, False])
def test_compiled_rhs_with_profiles_equals_reference(planar, frame, twist_scaled):
    p = FilamentParams(N=N, f=60, kappa0=1.2, beta=1.4, frame=frame, planar=planar, stiffness_profile=K,
                       beta_profile=B, twist_scaled=twist_scaled)
    fil = Filament(p)
    q = perturbed(fil, fil.arc(), 0.1, seed=5)
    a, b = fil.rhs(q), ref.rhs(p, q)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
    assert not np.allclose(a, Filament(p.with_(stiffness_profile=(), beta_profile=())).rhs(q), rtol=1e-3)


def test_the_moments_are_the_energys_gradient():
    """Turning segment i by a small angle about axis e changes the elastic energy by -T_i . e per radian,
    T_i the elastic torque on it (its links' moments, with the profiles), up to the discretisation's
    O(b^2) (the strains are taken in each link's midpoint frame): about the straight state the mismatch,
    relative to the torques, falls by about 4 as the deformation halves and is below 1e-3 at 0.02 rad. A profile on the
    wrong link or missing from the moments or the energy would leave an O(1) mismatch."""
    p = FilamentParams(N=N, beta=1.3, stiffness_profile=K, beta_profile=B, twist_scaled=False)
    fil = Filament(p)
    mismatch = []
    for amp in (0.04, 0.02):
        q = perturbed(fil, fil.arc(), amp, seed=7)
        M = ref.link_moments(p, q)
        T = np.zeros((N, 3))
        T[:-1] += M
        T[1:] -= M
        h, worst = 1e-6, 0.0
        for i in range(1, N):
            for e in np.eye(3):
                qp, qm = q.copy(), q.copy()
                qp[i] = qmul(qexp(h * e), q[i])
                qm[i] = qmul(qexp(-h * e), q[i])
                dE = (fil.elastic_energy(qp) - fil.elastic_energy(qm)) / (2 * h)
                worst = max(worst, abs(dE + T[i] @ e))
        mismatch.append(worst / np.max(np.abs(T)))
    assert mismatch[1] < 1e-3 and 3.0 < mismatch[0] / mismatch[1] < 5.0, mismatch


def onset(p, f0, f1, tol=1e-7):
    """The follower force where the upright state's rightmost eigenvalue crosses zero (secant)."""
    def lead(f):
        fil = Filament(p.with_(f=f))
        return np.max(np.linalg.eigvals(rhs_jacobian(fil, fil.upright(), 1e-6) * relaxation_time(p)).real)
    g0, g1 = lead(f0), lead(f1)
    for _ in range(20):
        if abs(g1) <= tol:
            return f1
        f0, f1, g0 = f1, f1 - g1 * (f1 - f0) / (g1 - g0), g1
        g1 = lead(f1)
    raise AssertionError("the secant did not converge")


def test_a_rigid_base_zone_is_a_shorter_clamped_filament():
    """Links 1..n made 1e6 times stiffer hold segments 1..n+1 as one clamped body: with local drag (no
    wall, no interactions, so the still segments do not matter) the filament is then a clamped one of
    N - n segments, whose onset in units of K_B/L'^2 with L' = (N - n) dL is the onset in units of
    K_B/L^2 times (N - n)^2 / N^2. Equal to 1e-5 relative (the zone's compliance, 1e-6)."""
    short = FilamentParams(N=N - 3, mobility="local")
    zone = FilamentParams(N=N, mobility="local", stiffness_profile=base_zone(N, 3 / N, 1e6)[0])
    assert zone.link_stiffness[:4] == (1e6, 1e6, 1e6, 1.0)
    f_short = onset(short, 30.0, 40.0)
    f_zone = onset(zone, 50.0, 60.0)
    assert f_zone * ((N - 3) / N) ** 2 == pytest.approx(f_short, rel=1e-5)


def test_a_stiffer_plane_leaves_the_other_planes_onset_alone():
    """beta scales only the bending about nu, which the upright state's linearisation separates from the
    bending about mu: a profile of b_j > 1 (stiffer about nu) along the whole filament leaves the onset
    of the mode bending about mu where the uniform isotropic filament has it (to the secant's
    tolerance). And with b = 2 everywhere the bending about nu at f is the isotropic bending at f / 2
    with its stiffness doubled: its eigenvalues twice those of the isotropic filament at f / 2 (the
    paper's beta f* rule: that plane's onset at beta f*)."""
    p = FilamentParams(N=N, beta_profile=tuple(np.linspace(1.5, 2.5, N - 1)))
    uniform = onset(FilamentParams(N=N), 30.0, 40.0)
    assert onset(p, 30.0, 40.0) == pytest.approx(uniform, rel=1e-8)

    def spectrum(params):
        fil = Filament(params)
        lam, V = np.linalg.eig(rhs_jacobian(fil, fil.upright(), 1e-6) * relaxation_time(params))
        bending = np.sum(np.abs(V.reshape(N - 1, 3, -1)[:, 2]) ** 2, axis=0) < 0.5      # not twist (about z)
        return lam, lam[bending]
    doubled, _ = spectrum(FilamentParams(N=N, f=40.0, beta_profile=(2.0,) * (N - 1)))
    _, half = spectrum(FilamentParams(N=N, f=20.0))
    for lam in half:
        assert np.min(np.abs(doubled - 2 * lam)) <= 1e-6 * abs(lam), lam


@pytest.mark.parametrize("kw, message", [
    ({"stiffness_profile": (1.0, 2.0)}, "stiffness_profile of 2 values"),
    ({"beta_profile": (1.0,) * 10 + (-1.0,)}, "beta_profile of 11 values (min -1)"),
    ({"stiffness_profile": ("x",) * 11}, "stiffness_profile"),
])
def test_bad_profiles_are_refused(kw, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        FilamentParams(N=N, **kw)


@pytest.mark.slow
def test_the_command_line_makes_stores_and_inherits_the_profiles(tmp_path):
    """-fil_zone_* give the base zone's profiles: the spectrum is the Python call's with those profiles,
    bit for bit, and the file stores them; a run started from that file takes them (said on its progress
    line); a profile file gives them row by row."""
    import json
    import fila_petsc
    from conftest import run_fila
    zone = ["-fil_N", N, "-fil_zone_length", 0.25, "-fil_zone_stiffness", 4, "-fil_zone_beta", 1.5]
    out = tmp_path / "zone.h5"
    run_fila("spectrum", *zone, "-fil_f", 40, "-steady_init", "upright", "-eps_nev", 2, "-o", out, "-quiet", check=0)
    k, b = base_zone(N, 0.25, 4.0, 1.5)
    assert k[:3] == (4.0, 4.0, 4.0) and k[3] == 1.0 and b[:3] == (1.5,) * 3
    (stored,) = fila_petsc.load(out)
    assert stored.params.stiffness_profile == k and stored.params.beta_profile == b
    mine = fila_petsc.steady(FilamentParams(N=N, f=40.0, stiffness_profile=k, beta_profile=b), init="upright",
                             spectrum=fila_petsc.SpectrumSettings(nev=2))
    assert np.array_equal(stored.eigenvalues, mine.eigenvalues)
    res = run_fila("steady", "-fil_N", N, "-steady_init", "file", "-steady_init_file", out,
                   "-summary", tmp_path / "again.json", check=0)
    assert "-fil_stiffness_profile the file's" in res.stdout
    assert json.loads((tmp_path / "again.json").read_text())["params"]["stiffness_profile"] == list(k)
    rows = np.column_stack([np.linspace(2, 1, N - 1), np.linspace(1, 3, N - 1)])
    np.savetxt(tmp_path / "profile.txt", rows, header="k b, link 1 (at the base) first")
    run_fila("ivp", "-fil_N", N, "-fil_profile_file", tmp_path / "profile.txt", "-ivp_t_final", 0.01,
             "-summary", tmp_path / "ivp.json", "-quiet", check=0)
    params = json.loads((tmp_path / "ivp.json").read_text())["params"]
    assert np.array_equal(params["stiffness_profile"], rows[:, 0]) and np.array_equal(params["beta_profile"], rows[:, 1])


@pytest.mark.parametrize("extra, message", [
    (["-fil_zone_stiffness", 0], "-fil_zone_stiffness 0.0 is out of range: allowed > 0"),
    (["-fil_zone_length", 1.5], "-fil_zone_length 1.5 is out of range: allowed [0, 1]"),
    (["-fil_profile_file", "PROFILE", "-fil_zone_length", 0.2], "-fil_zone_length cannot be used with it"),
    (["-fil_profile_file", "SHORT"], "3 rows of 2: allowed N - 1 = 11 rows"),
    (["-fil_profile_file", "NEGATIVE"], "factors from -1: allowed positive"),
])
def test_bad_profile_options_are_refused_before_any_work(tmp_path, extra, message):
    from conftest import run_fila
    np.savetxt(tmp_path / "PROFILE", np.ones((N - 1, 2)))
    np.savetxt(tmp_path / "SHORT", np.ones((3, 2)))
    np.savetxt(tmp_path / "NEGATIVE", np.r_[np.ones((N - 2, 2)), [[-1.0, 1.0]]])
    extra = [str(tmp_path / x) if x in ("PROFILE", "SHORT", "NEGATIVE") else x for x in extra]
    res = run_fila("ivp", "-fil_N", N, *extra)
    assert res.returncode == 2 and message in res.stderr, res.stderr


def test_a_spring_base_tends_to_the_clamp_as_one_over_its_stiffness():
    """The spring base in series with link 1: its onset tends to the clamped filament's, the error falling
    as 1/K_base (the compliance N / K_base added to link 1's): by 10 +- 2 from K_base = 200 to 2000 K_B/L."""
    clamped = onset(FilamentParams(N=N), 30.0, 40.0)
    errors = [onset(FilamentParams(N=N, base="spring", base_stiffness=s), 30.0, 40.0) - clamped for s in (200.0, 2000.0)]
    assert errors[0] < 0 and 8.0 < errors[0] / errors[1] < 12.0, errors


def test_a_rigid_rod_on_a_spring_base_relaxes_at_the_rate_its_mobility_implies():
    """The filament made stiff above its base (links 2 .. N - 1 1000 times stiffer) on a weak spring base
    turns about the joint at the top of segment 1 as one rod: the upright state's slowest bending rate is
    -K / zeta, K = k_1 K_B / dL the joint's stiffness (its bending in series with the spring) and zeta =
    J^T M^-1 J the rod's resistance to turning about the joint, J its segments' velocities per unit
    turning rate (segment 1 at rest) and M the grand mobility of every segment with the wall: to 3e-4
    (the rod's own flexibility, k_1 / 1000 = 4e-5 relative, and the differences' step)."""
    from fila_petsc.model.mobility import grand_mobility
    p = FilamentParams(N=N, base="spring", base_stiffness=0.5, stiffness_profile=(1.0,) + (1e3,) * (N - 2))
    fil = Filament(p)
    lam = np.linalg.eigvals(rhs_jacobian(fil, fil.upright(), 1e-6))
    Y = fil.positions(fil.upright())
    joint = np.array([0.0, 0.0, p.dL])
    J = np.zeros((N, 6))
    for i in range(1, N):
        J[i, :3] = np.cross([1.0, 0.0, 0.0], Y[i] - joint)
        J[i, 3:] = [1.0, 0.0, 0.0]
    zeta = J.ravel() @ np.linalg.solve(grand_mobility(Y, p.a, p.eta, p.mobility), J.ravel())
    rate = -p.link_stiffness[0] * p.KB / p.dL / zeta
    slowest = lam[np.argsort(np.abs(lam))[:2]]
    assert np.max(np.abs(slowest / rate - 1)) < 3e-4, (slowest, rate)


def test_a_pinned_base_frees_the_joint_and_an_unused_base_option_is_refused(tmp_path):
    from conftest import run_fila
    p = FilamentParams(N=N, base="pinned")
    assert p.link_stiffness[0] == 0.0 and p.link_stiffness[1:] == (1.0,) * (N - 2) and p.isotropic
    assert FilamentParams(N=N, base="spring", base_stiffness=1e300).link_stiffness == FilamentParams(N=N).link_stiffness
    res = run_fila("ivp", "-fil_N", N, "-fil_base_stiffness", 3)
    assert res.returncode == 2 and "-fil_base_stiffness 3.0 is used by -fil_base spring only" in res.stderr
    res = run_fila("ivp", "-fil_N", N, "-fil_base", "hinged")
    assert res.returncode == 2 and "-fil_base 'hinged' unknown" in res.stderr
