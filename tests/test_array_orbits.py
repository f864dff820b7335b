"""Phase-locked orbits of arrays (drivers/orbit.py with a layout, model/locking.py): the lags, the
exchange symmetry of a pair, the locking strength against the wall's far field, and fila orbit -array_*."""
import json

import h5py
import numpy as np
import pytest

import fila_petsc as fp
from fila_petsc.io.xdmf import write_xdmf
from fila_petsc.drivers.orbit import OrbitSettings, array_guess, periodic_orbit
from fila_petsc.model.array import ArrayLayout, FilamentArray, turn
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams
from fila_petsc.problems.periodic import FourierRestricted, PeriodicProblem, WaveShift
from fila_petsc.states.guess import last_quarter_period
from fila_petsc.model.locking import lag_history, parse_phases, phase_lags, phase_shares, tip_lags

from conftest import run_fila

P = FilamentParams(N=10, f=40)      # whirling, L = 22 a
STEPS = 100                         # BDF2, 100 steps per period: one discretisation for single and pair


@pytest.fixture(scope="module")
def whirl():
    """One filament's whirling orbit, BDF2 with STEPS steps per period."""
    trajectory = fp.ivp(P, t_final=15, init="upright")
    return fp.orbit(P, trajectory, steps=STEPS, floquet_method="dense")


def pair_orbit(whirl, spacing, phases):
    layout = ArrayLayout.line(2, spacing)
    q0, T0 = array_guess(P, layout, whirl.q, whirl.T, phases)
    return periodic_orbit(P, q0, T0, OrbitSettings(steps=STEPS), layout=layout)


def test_phases_parsed():
    assert parse_phases("0, 0.25,1.5", 3) == (0.0, 0.25, 0.5)
    assert parse_phases("wave:3", 8) == tuple(np.mod(3 * np.arange(8) / 8, 1.0))
    assert parse_phases("wave:-1", 4) == (0.0, 0.75, 0.5, 0.25)
    for bad in ("0,0.5", "wave:1.5", "a,b,c", "0,nan,1"):
        with pytest.raises(ValueError):
            parse_phases(bad, 3)


def test_lags_of_states_shifted_by_whole_steps(whirl):
    """Filament m's states the single orbit's shifted by a whole number of steps: its lag is that shift,
    whichever filament is the reference, and stays so where a filament's states are reflected (y -> -y),
    which is told."""
    array = FilamentArray(P, ArrayLayout.line(3, 30.0))
    S = whirl.states[:-1]
    shifts = (0, 30, 71)
    states = np.stack([np.roll(S, -k, axis=0) for k in shifts], axis=1)
    states = np.concatenate([states, states[:1]])
    lags, mirrored = phase_lags(array, states)
    np.testing.assert_allclose(lags, np.array(shifts) / STEPS, atol=1e-12)
    assert not any(mirrored)
    lags, _ = phase_lags(array, states[:, ::-1])
    np.testing.assert_allclose(lags, np.mod([x - 0.71 for x in (0.71, 0.3, 0)], 1), atol=1e-12)
    reflected = states.copy()
    reflected[:, 2] = array.single.mirror(reflected[:, 2])        # the whirl of the other sense
    lags, mirrored = phase_lags(array, reflected)
    np.testing.assert_allclose(lags, np.array(shifts) / STEPS, atol=1e-12)
    assert list(mirrored) == [False, False, True]


def test_one_filament_layout_is_the_filament(whirl):
    alone = periodic_orbit(P, whirl.q, whirl.T, OrbitSettings(steps=50, floquet_method="none"))
    layout = periodic_orbit(P, whirl.q, whirl.T, OrbitSettings(steps=50, floquet_method="none"),
                            layout=ArrayLayout.line(1, 22.0))
    assert layout.T == alone.T and layout.layout is None
    assert PeriodicProblem(P, steps=50, layout=ArrayLayout.line(1, 22.0)).layout is None


@pytest.fixture(scope="module")
def pair(whirl):
    """The co-rotating pair of whirling filaments L apart along x, in phase and in anti-phase."""
    return {phases: pair_orbit(whirl, 44.0, phases) for phases in ((0.0, 0.0), (0.0, 0.5))}


@pytest.mark.slow
def test_anti_phase_pair_is_its_own_exchange(pair):
    """The turn by pi about the wall normal through the midpoint swaps the two bases and leaves each
    filament's model alone (kappa0 = 0, beta = 1): the anti-phase orbit is mapped onto itself, filament
    1's own-frame tip filament 0's turned by pi at every time (not imposed: the shooting is the full
    pair's), and its lag is half a period exactly."""
    anti = pair[(0.0, 0.5)]
    array = FilamentArray(P, anti.layout)
    tips = np.array([[array.single.tip(x) for x in s] for s in anti.states])
    turned = tips[:, 0] * [-1.0, -1.0, 1.0]
    assert np.max(np.abs(tips[:, 1] - turned)) < 1e-6 * np.max(np.abs(tips))
    assert abs(anti.summary["phase_lags"][1] - 0.5) < 1e-8


@pytest.mark.slow
def test_in_phase_pair_stable_anti_phase_unstable(pair):
    """Co-rotating whirlers L apart lock in phase: its relative-phase multiplier lies inside the unit
    circle, the anti-phase's outside; each orbit keeps one unit multiplier (the time shift), and the
    relative-phase vector is almost all the filaments' relative time shift."""
    for phases, stable in (((0.0, 0.0), True), ((0.0, 0.5), False)):
        s = pair[phases].summary
        assert s["unit_multipliers"] == 1 and s["unit_multiplier_errors"][0] < 1e-3
        assert len(s["phase_multipliers"]) == 1
        mu = abs(complex(*s["phase_multipliers"][0]))
        assert (mu < 1) == stable and abs(mu - 1) > 0.02
        assert max(s["phase_shares"]) > 0.95
        assert (s["locking_strength"][0] > 0) == stable
    assert pair[(0.0, 0.0)].summary["phase_lags"][1] == pytest.approx(0.0, abs=1e-3) or \
        pair[(0.0, 0.0)].summary["phase_lags"][1] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.slow
def test_locking_decays_as_the_wall_far_field(whirl):
    """Above a no-slip wall the flow a filament drives decays as d^-3 along the wall (the Blake image
    system's far field), and so do the coupling's effects: from d = 4 L to 8 L the relative-phase
    multiplier's distance from 1 and the pair's period shift fall by 2^3 (to 5 % and 15 %: the next
    order is smaller by L/d)."""
    gaps, shifts = [], []
    for d in (88.0, 176.0):
        s = pair_orbit(whirl, d, (0.0, 0.0)).summary
        gaps.append(1 - abs(complex(*s["phase_multipliers"][0])))
        shifts.append(whirl.T - s["period"])
    assert gaps[0] / gaps[1] == pytest.approx(8.0, rel=0.05)
    assert shifts[0] / shifts[1] == pytest.approx(8.0, rel=0.15)
    assert all(g > 0 for g in gaps)


def test_phase_shares_of_the_filaments_own_shifts():
    """In a pair, filament 0's own time shift is relative but for its part along the whole orbit's shift F
    (share sqrt(1 - |F_0|^2 / |F|^2)); with that part taken out, all of it (share 1); F itself none; a
    direction no flow spans, none."""
    array = FilamentArray(P, ArrayLayout.line(2, 30.0))
    q = array.perturb(array.arc(), 0.05 * np.random.default_rng(1).standard_normal(array.ndof))
    F = array.rhs(q)
    one = np.concatenate([F[:len(F) // 2], 0 * F[len(F) // 2:]])
    relative = one - (one @ F) / (F @ F) * F
    across = np.concatenate([np.linalg.svd(F[None, :len(F) // 2])[2][-1], 0 * F[len(F) // 2:]])
    shares = phase_shares(array, q, np.stack([one, relative, F, across], axis=1))
    np.testing.assert_allclose(shares, [np.sqrt(1 - (one @ one) / (F @ F)), 1.0, 0.0, 0.0], atol=1e-12)


def test_cli_refuses_phases_that_cannot_be(tmp_path, whirl):
    whirl.save(str(tmp_path / "whirl.h5"))
    base = ["-fil_N", "10", "-fil_f", "40", "-orbit_init_file", str(tmp_path / "whirl.h5")]
    for extra, named in ((["-array_phase", "0,0.5"], "-array_phase"),
                         (["-array_layout", "line", "-array_phase", "0,0.5,0.1"], "-array_phase"),
                         (["-array_layout", "line", "-array_phase", "wave:x"], "-array_phase"),
                         (["-array_layout", "line", "-orbit_symmetry", "mirror", "-fil_kappa0", "1"], "-orbit_symmetry")):
        r = run_fila("orbit", *base, *extra)
        assert r.returncode == 2 and named in r.stderr and r.stderr.count("\n") == 1, r.stderr


@pytest.mark.slow
def test_cli_pair_orbit_file_starts_the_next(tmp_path, whirl):
    """fila orbit -array_*: the pair's orbit from one filament's with lags, its file holding the layout,
    which starts the pair's orbit at another spacing (its states as they are)."""
    whirl.save(str(tmp_path / "whirl.h5"))
    base = ["-fil_N", "10", "-fil_f", "40", "-orbit_steps", str(STEPS), "-array_layout", "line", "-quiet"]
    run_fila("orbit", *base, "-array_spacing", "44", "-array_phase", "0,0.5", "-orbit_init_file",
             str(tmp_path / "whirl.h5"), "-o", str(tmp_path / "pair.h5"), check=0)
    result = fp.load(str(tmp_path / "pair.h5"))
    assert result.layout == ArrayLayout.line(2, 44.0) and result.q.shape == (2, 10, 4)
    assert result.summary["phase_lags"][1] == pytest.approx(0.5, abs=1e-8)
    run_fila("orbit", *base, "-array_spacing", "50", "-orbit_init_file", str(tmp_path / "pair.h5"),
             "-summary", str(tmp_path / "next.json"), check=0)
    s = json.load(open(tmp_path / "next.json"))
    assert s["array"]["bases"] == [[-25.0, 0.0], [25.0, 0.0]] and s["phase_lags"][1] == pytest.approx(0.5, abs=1e-8)


def test_lag_history_of_shifted_and_reflected_copies():
    """An IVP's lags as they develop (lag_history): three copies of one filament's whirling trajectory at
    the bases of a turned layout, the second 17 frames ahead, the third 9 frames behind and reflected
    (y -> -y in its frame: the whirl of the other sense): their leads are those shifts over the period."""
    dt = 0.005
    trajectory = fp.ivp(P, t_final=12, init="upright", output_dt=dt)
    late = trajectory.t >= 8.0
    t, tip = trajectory.t[late], trajectory.tip[late]
    n = len(t) - 40
    own = np.stack([tip[20:20 + n], tip[37:37 + n], tip[11:11 + n] * [1.0, -1.0, 1.0]], axis=1)
    layout = ArrayLayout(((0.0, 0.0), (30.0, 0.0), (0.0, 30.0)), (0.0, 0.3, -1.0))
    lab = np.stack([np.append(layout.bases[m], 0.0) + own[:, m] @ turn(psi).T for m, psi in enumerate(layout.angles)],
                   axis=1)
    times, lags = lag_history(layout, t[20:20 + n], lab)
    period = last_quarter_period(t, tip)
    assert len(times) > 5 and np.diff(times) == pytest.approx(period, rel=1e-3)
    np.testing.assert_allclose(lags[:, 0], 0.0)
    np.testing.assert_allclose(lags[:, 1], 17 * dt / period, atol=2e-3)
    np.testing.assert_allclose(lags[:, 2], 1 - 9 * dt / period, atol=2e-3)


def test_plot_lags(tmp_path):
    """fila plot lags draws an array's IVP and refuses one filament's, naming the file."""
    pair, alone = str(tmp_path / "pair.h5"), str(tmp_path / "alone.h5")
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 3, "-array_layout", "line", "-array_spacing", 44,
             "-o", pair, "-quiet", check=0)
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 0.1, "-o", alone, "-quiet", check=0)
    r = run_fila("plot", "lags", pair, "-o", str(tmp_path / "lags.png"), check=0)
    assert (tmp_path / "lags.png").stat().st_size > 0, r.stderr
    r = run_fila("plot", "lags", alone, check=2)
    assert alone in r.stderr and "array" in r.stderr and r.stderr.count("\n") == 1


def test_wave_shift_of_a_ring_of_eight():
    """A wave k on M = 8: its parts M / gcd(k, M), the shift j (j k / gcd = 1 modulo the parts) and the
    blocks gcd(k, M)."""
    ring = ArrayLayout.ring(8, 60.0, angle=0.4)
    assert ring.ring_symmetric() and not ArrayLayout.line(3, 30.0).ring_symmetric()
    assert not ArrayLayout(ring.bases, ring.angles[:-1] + (0.0,)).ring_symmetric()
    for k, (parts, shift, blocks) in {0: (1, 0, 8), 1: (8, 1, 1), 2: (4, 1, 2), 3: (8, 3, 1), 4: (2, 1, 4),
                                      6: (4, 3, 2), -1: (8, 7, 1)}.items():
        w = WaveShift(ring, k)
        assert (w.parts, w.shift, w.blocks) == (parts, shift, blocks), k
    with pytest.raises(ValueError):
        WaveShift(ArrayLayout.line(3, 30.0), 1)


class Circulant:
    """The products of a block-circulant matrix (it commutes with moving every filament's block on by
    one), as a shell context."""

    def __init__(self, A):
        self.A = A

    def apply(self, x):
        return self.A @ x


def test_fourier_blocks_of_a_circulant_matrix():
    """The blocks of an operator that commutes with the shift by M' of c repeats: their eigenvalues are the
    whole operator's (each block's own and, for a realified one, its conjugate block's)."""
    rng = np.random.default_rng(2)
    c, n = 4, 5
    parts = [rng.standard_normal((n, n)) for _ in range(c)]
    A = np.block([[parts[(j - i) % c] for j in range(c)] for i in range(c)])
    blocks = [FourierRestricted(Circulant(A), c, n, p) for p in (0, 1, 2)]
    eigen = np.concatenate([np.linalg.eigvals(np.array([b.apply(e) for e in np.eye(len(e0))]).T)
                            for b, e0 in zip(blocks, (np.zeros(n), np.zeros(2 * n), np.zeros(n)))])
    whole = np.linalg.eigvals(A)
    assert len(eigen) == len(whole)
    assert max(np.min(np.abs(whole - z)) for z in eigen) < 1e-10
    assert max(np.min(np.abs(eigen - z)) for z in whole) < 1e-10


@pytest.fixture(scope="module")
def ring3(whirl):
    """Three whirling filaments on a ring, neighbours 34.6 a apart."""
    return ArrayLayout.ring(3, 20.0)


@pytest.mark.slow
def test_reduced_wave_is_the_full_arrays(whirl, ring3):
    """The wave k = 1 on a ring of 3 shot over a third of a period onto its filaments moved on is the whole
    ring's orbit shot over three segments of a third (the same discrete map): the same period, the same
    multipliers (the third powers of the reduced map's), and lags of exactly 1/3 and 2/3."""
    q0, T0 = array_guess(P, ring3, whirl.q, whirl.T, parse_phases("wave:1", 3))
    reduced = periodic_orbit(P, q0, T0, OrbitSettings(steps=60, symmetry="wave", wave=1, nev=5), layout=ring3)
    full = periodic_orbit(P, q0, T0, OrbitSettings(steps=60, segments=3, nev=5), layout=ring3)
    # both to Newton's target, 1e-8 rad, which moves the period by about as much relative
    assert reduced.summary["segments"] == 1 and reduced.T == pytest.approx(full.T, rel=2e-8)
    np.testing.assert_allclose(reduced.multipliers, full.multipliers, atol=1e-6)
    np.testing.assert_allclose(reduced.summary["phase_lags"], [0.0, 1 / 3, 2 / 3], atol=1e-12)
    np.testing.assert_allclose(full.summary["phase_lags"], [0.0, 1 / 3, 2 / 3], atol=1e-6)
    assert reduced.summary["multiplier_blocks"] == ["0"] * 5 and reduced.summary["stable"]


@pytest.mark.slow
def test_synchronous_ring_by_blocks(whirl, ring3):
    """The synchronous state of a ring of 3 (k = 0): the multipliers of its three Fourier blocks are the
    whole monodromy's; the unit one (the time shift, the same in every filament) is block 0's, the
    relative-phase ones blocks 1 and 2's (conjugate: waves of wavenumber 1 and 2)."""
    settings = dict(steps=60, nev=5)
    full = periodic_orbit(P, np.stack([whirl.q] * 3), whirl.T, OrbitSettings(**settings), layout=ring3)
    blocks = periodic_orbit(P, np.stack([whirl.q] * 3), whirl.T, OrbitSettings(symmetry="wave", **settings),
                            layout=ring3)
    assert blocks.T == full.T
    np.testing.assert_allclose(blocks.multipliers, full.multipliers, atol=1e-6)
    s = blocks.summary
    unit = int(np.argmin(np.abs(blocks.multipliers - 1)))
    assert s["multiplier_blocks"][unit] == "0"
    phase = [int(np.argmin(np.abs(blocks.multipliers - complex(*z)))) for z in s["phase_multipliers"]]
    assert len(phase) == 2 and sorted(s["multiplier_blocks"][k] for k in phase) == ["1", "2"]
    assert all(abs(complex(*z)) > 1 for z in s["phase_multipliers"]) and not s["stable"]


@pytest.mark.slow
def test_synchronous_ring_moves_as_one_filament_to_the_couplings_size(whirl):
    """Each filament of a ring's synchronous state whirls as one filament alone, up to the coupling: its
    mean bending energy and its tip's radius about the wall normal differ from the single whirl's by about
    as much as the period does (the coupling's size), and all three fall by 2^3 as the ring's radius
    doubles from 80 a to 160 a (the wall's d^-3 far field; to 10 %: the next order is smaller by L/d)."""
    single = Filament(P)
    reference = (np.mean([single.curvature_energy(q) for q in whirl.states]),
                 np.max(np.hypot(*np.array([single.tip(q) for q in whirl.states])[:, :2].T)))
    sizes = []
    for radius in (80.0, 160.0):
        ring = ArrayLayout.ring(3, radius)
        orbit = periodic_orbit(P, np.stack([whirl.q] * 3), whirl.T, OrbitSettings(steps=STEPS, floquet_method="none"),
                               layout=ring)
        own = orbit.states[:, 0]
        energy = np.mean([single.curvature_energy(q) for q in own])
        radius_tip = np.max(np.hypot(*np.array([single.tip(q) for q in own])[:, :2].T))
        sizes.append([abs(orbit.T / whirl.T - 1), abs(energy / reference[0] - 1), abs(radius_tip / reference[1] - 1)])
    near, far = np.array(sizes)
    assert np.all(far > 0) and np.all(near / far == pytest.approx(8.0, rel=0.1)), (near, far)
    assert near[1] < 10 * near[0] and near[2] < 10 * near[0], near


@pytest.mark.slow
def test_pair_branch_in_f(tmp_path, whirl):
    """fila continue -array_*: the in-phase pair's branch in f from one filament's orbit; its last point is
    the pair's orbit solved alone at that f (the same map), its lags in phase at every point."""
    whirl.save(str(tmp_path / "whirl.h5"))
    out = str(tmp_path / "pair_branch.h5")
    run_fila("continue", "-fil_N", 10, "-fil_f", 40, "-cont_branch", "periodic", "-cont_init_file", tmp_path / "whirl.h5",
             "-array_layout", "line", "-array_spacing", 44, "-cont_end", 41, "-cont_max_points", 3, "-orbit_steps", STEPS,
             "-o", out, "-quiet", check=0)
    branch = fp.load(out)
    assert len(branch.points) == 3 and branch.points[-1].q.shape == (2, 10, 4)
    assert fp.open(out).layout == ArrayLayout.line(2, 44.0)
    for point in branch.points:
        lag = point.measures["phase_lags"][1]
        assert min(lag, 1 - lag) < 1e-3 and not any(point.measures["mirrored"])
    last = branch.points[-1]
    alone = fp.orbit(P.with_(f=last.lam), (last.q, last.T), layout=ArrayLayout.line(2, 44.0), steps=STEPS,
                     floquet_method="none")
    assert alone.T == pytest.approx(last.T, rel=1e-7)


@pytest.mark.slow
def test_pair_branch_in_spacing(tmp_path, whirl):
    """-cont_param spacing: the in-phase pair's branch as its bases close in from 2 L; each point is the
    pair's orbit at its own spacing (the last solved alone on the line of that spacing, to 1e-7), the file's
    layout the start's; the pair whirls faster than one filament alone, and the more so the closer. Its
    XDMF export puts each point's filaments at its own spacing, and its diagram is drawn."""
    whirl.save(str(tmp_path / "whirl.h5"))
    out = str(tmp_path / "spacing.h5")
    run_fila("continue", "-fil_N", 10, "-fil_f", 40, "-cont_branch", "periodic", "-cont_param", "spacing",
             "-cont_init_file", tmp_path / "whirl.h5", "-array_layout", "line", "-array_spacing", 44, "-cont_end", 30,
             "-cont_ds", 0.2, "-cont_max_points", 3, "-orbit_steps", STEPS, "-o", out, "-quiet", check=0)
    branch = fp.load(out)
    lams = [point.lam for point in branch.points]
    assert len(lams) == 3 and lams[0] == 44.0 and lams[0] > lams[1] > lams[2]
    assert fp.open(out).layout == ArrayLayout.line(2, 44.0)
    last = branch.points[-1]
    alone = fp.orbit(P, (last.q, last.T), layout=ArrayLayout.line(2, last.lam), steps=STEPS, floquet_method="none")
    assert alone.T == pytest.approx(last.T, rel=1e-7)
    assert whirl.T > branch.points[0].T > branch.points[1].T > branch.points[2].T
    xdmf, frames = write_xdmf(out)           # every point's filaments at its own spacing, in the lab
    assert frames == 3 and 'NumberOfElements="2"' in open(xdmf).read()
    with h5py.File(xdmf + ".h5") as fh:
        for name, lam in zip(sorted(fh["centres"]), lams):
            first = fh["centres"][name][()].reshape(2, P.N, 3)[:, 0]       # each filament's lowest segment
            assert np.linalg.norm(first[1] - first[0]) == pytest.approx(lam, rel=1e-12)
    run_fila("plot", "bifurcation", out, "-o", tmp_path / "spacing.png", check=0)


@pytest.mark.slow
def test_pair_steady_branch_locates_each_hopf_point_and_starts_its_orbit(tmp_path):
    """fila continue -array_*: the upright pair L apart, f from 30 to 37, has four Hopf points, each located
    on its own (0 -> 2 -> 4 -> 6 -> 8 unstable, though one step crosses three) where the dense
    central-difference Jacobian's count of eigenvalues with Re > 0 changes by 2 (another derivative,
    LAPACK); the periodic branch from the first is the pair beating in phase, born at the Hopf period."""
    from fila_petsc.model.tau import rhs_jacobian
    layout = ["-array_layout", "line", "-array_spacing", 22]
    steady = tmp_path / "steady.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_end", 37, "-cont_locate_tol", 1e-2, *layout, "-o", steady,
             "-quiet", check=0)
    special = fp.load(steady).special
    assert [sp["type"] for sp in special] == ["hopf"] * 4
    assert [(sp["n_before"], sp["n_after"]) for sp in special] == [(0, 2), (2, 4), (4, 6), (6, 8)]
    # where docs/arrays.md puts them (located there to 1e-3, here to 1e-2)
    np.testing.assert_allclose([sp["lam"] for sp in special], [34.369, 35.212, 35.385, 36.449], atol=1e-2)

    def unstable(f):
        arr = FilamentArray(P.with_(f=f), ArrayLayout.line(2, 22.0), rtol=1e-14)
        return int(np.sum(np.linalg.eigvals(rhs_jacobian(arr, arr.upright(), 1e-6)).real > 0))
    for sp in special:
        lo, hi = sp["lam_bracket"]
        assert (unstable(lo - 0.02), unstable(hi + 0.02)) == (sp["n_before"], sp["n_after"]), sp["lam"]
    out = tmp_path / "beating.h5"
    run_fila("continue", "-fil_N", 10, "-fil_f", 30, "-cont_branch", "periodic", "-cont_init_file", steady,
             "-cont_special", 0, *layout, "-cont_end", 36, "-cont_max_points", 3, "-orbit_steps", STEPS, "-o", out,
             "-quiet", check=0)
    points = fp.load(out).points
    k = int(np.argmin(np.abs(special[0]["eigenvalues"].real)))
    hopf_T = 2 * np.pi / abs(special[0]["eigenvalues"][k].imag)        # tau: the eigenvalues are in 1/tau
    assert len(points) == 3 and points[1].T == pytest.approx(hopf_T, rel=2e-3)
    for point in points[1:]:
        lag = point.measures["phase_lags"][1]
        assert min(lag, 1 - lag) < 1e-3 and point.measures["mean_bending_energy"] > 0


@pytest.mark.slow
def test_anti_phase_pair_branch_point_in_spacing_gives_locked_states_of_other_lags(tmp_path, whirl):
    """Two filaments whirling the same way half a period apart gain stability as they close in: a
    relative-phase multiplier through +1 at about 25 a (a branch point of the branch in spacing).
    Switched there (-cont_special), the branch born is of locked states whose lag leaves 1/2 as the
    spacing grows: each is a periodic orbit of the pair (the last solved alone at its spacing to 1e-7),
    the lag strictly between the in-phase and anti-phase ones."""
    whirl.save(str(tmp_path / "whirl.h5"))
    common = ["-fil_N", 10, "-fil_f", 40, "-cont_branch", "periodic", "-cont_param", "spacing", "-array_layout", "line",
              "-array_spacing", 25.5, "-orbit_steps", STEPS, "-quiet"]
    anti = tmp_path / "anti.h5"
    # located to a bracket of 1e-2 a: a hundredth of the window asserted, and close enough to switch there
    run_fila("continue", *common, "-cont_init_file", tmp_path / "whirl.h5", "-array_phase", "0,0.5", "-cont_end", 24,
             "-cont_ds", 0.1, "-cont_max_points", 2, "-cont_locate_tol", 1e-2, "-o", anti, check=0)
    special = fp.load(anti).special
    assert [sp["type"] for sp in special] == ["branch point"] and 24.5 < special[0]["lam"] < 25.5
    assert (special[0]["n_before"], special[0]["n_after"]) == (1, 0)
    out = tmp_path / "switched.h5"
    run_fila("continue", *common, "-cont_init_file", anti, "-cont_special", 0, "-cont_end", 27, "-cont_max_points", 3,
             "-o", out, check=0)
    points = fp.load(out).points
    lags = [point.measures["phase_lags"][1] for point in points]
    shift = [abs(lag - 0.5) for lag in lags]
    assert len(points) == 3 and shift[0] < shift[1] < shift[2] and 0.01 < shift[2] < 0.49, lags
    last = points[-1]
    alone = fp.orbit(P, (last.q, last.T), layout=ArrayLayout.line(2, last.lam), steps=STEPS, floquet_method="none")
    assert alone.T == pytest.approx(last.T, rel=1e-7)
    assert alone.summary["phase_lags"][1] == pytest.approx(lags[-1], abs=1e-6)


def test_continue_refuses_what_an_array_branch_is_not(tmp_path, whirl):
    whirl.save(str(tmp_path / "whirl.h5"))
    base = ["-fil_N", "10", "-fil_f", "40", "-cont_end", "41", "-o", str(tmp_path / "b.h5")]
    whirl_file = str(tmp_path / "whirl.h5")
    periodic = ["-cont_branch", "periodic", "-cont_init_file", whirl_file]
    for extra, named in ((periodic + ["-array_phase", "0,0.5"], "-array_phase"),
                         (periodic + ["-array_layout", "line", "-array_phase", "0,1,2"], "-array_phase"),
                         (periodic + ["-cont_param", "spacing"], "-cont_param spacing"),
                         (periodic + ["-array_layout", "line", "-cont_special", "0"], "-cont_special"),
                         (["-array_layout", "line", "-cont_hopf_mode", "rotating"], "-cont_hopf_mode"),
                         (["-array_layout", "line", "-cont_init_file", whirl_file], "-cont_init_file")):
        r = run_fila("continue", *base, *extra)
        assert r.returncode == 2 and named in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_lag_history_from_coarse_frames():
    """The crossings of coarse frames (fila ivp's default, 0.05 tau: under 9 a period) give a whirl's
    period to 3e-4 of it, every crossing, against frames at every step."""
    layout = ArrayLayout.line(1, 22.0)
    periods = []
    for output_dt in (0.05, 0.002):
        trajectory = fp.ivp(P, t_final=25, init="upright", output_dt=output_dt)
        late = trajectory.t >= 12.0
        times, _ = lag_history(layout, trajectory.t[late], trajectory.tip[late][:, None, :])
        periods.append(np.diff(times))
    reference = np.median(periods[1])
    assert np.ptp(periods[1]) < 1e-6 * reference
    assert np.max(np.abs(periods[0] - reference)) < 3e-4 * reference


@pytest.mark.slow
def test_ivp_locks_onto_the_shot_orbit_at_the_locking_strength(whirl):
    """Two whirlers 2 L apart started 0.15 periods apart lock in phase under the IVP: shot from the IVP's
    end, the orbit is in phase with the period the IVP's crossings tend to, and the lags relax at the
    rate its relative-phase multiplier gives, sigma = -ln|mu_phi| / T (the successive lags' differences,
    which the lag the crossings see at the locked state itself drops out of, fall as exp(-sigma t))."""
    layout = ArrayLayout.line(2, 44.0)
    q0, _ = array_guess(P, layout, whirl.q, whirl.T, (0.0, 0.15))
    run = fp.ivp(P, q0, layout=layout, t_final=30, perturb=0.0, output_dt=0.004)
    times, lags = lag_history(layout, run.t, run.tip)
    lead = np.mod(lags[:, 1] + 0.5, 1.0) - 0.5
    locked = fp.orbit(P, run, layout=layout, steps=STEPS, order=5)
    s = locked.summary
    assert min(s["phase_lags"][1], 1 - s["phase_lags"][1]) < 1e-4 and abs(lead[-1]) < 0.01 < abs(lead[0])
    assert np.diff(times)[-1] == pytest.approx(locked.T, rel=3e-5)
    middle = 0.5 * (times[1:] + times[:-1])
    late = middle > 5.0
    rate = -np.polyfit(middle[late], np.log(np.abs(np.diff(lead)[late])), 1)[0]
    assert rate == pytest.approx(s["locking_strength"][0], rel=0.03)


def test_a_path_nearly_in_its_plane_is_its_own_reflection():
    """Tip paths of a beat in the (x, z) plane with a small y that the reflection would turn (the coupling's
    nudge off the plane): not mirrored, and the lag is the shift; circles of the two senses: mirrored."""
    t = np.arange(64) / 64
    beat = np.stack([np.cos(2 * np.pi * t), 1e-3 * np.sin(2 * np.pi * t), 0.3 * np.sin(4 * np.pi * t)], -1)
    nudged = np.roll(beat, -10, axis=0) * [1.0, -1.0, 1.0]
    lags, mirrored = tip_lags(np.stack([beat, nudged], axis=1))
    assert not any(mirrored) and lags[1] == pytest.approx(10 / 64, abs=1e-6)
    circle = np.stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t), 0 * t], -1)
    lags, mirrored = tip_lags(np.stack([circle, circle * [1.0, -1.0, 1.0]], axis=1))
    assert list(mirrored) == [False, True] and lags[1] == pytest.approx(0.0, abs=1e-9)
