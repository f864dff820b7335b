"""Arrays of filaments (model/array.py): the matrix-free mobility product against the dense grand
mobility, one filament as the Filament itself, the coupled constraint solve against a dense solve of the
whole array, the symmetries of the wall (rotation about its normal, translation along it) and of a pair
turned into each other, and the coupling's decay with distance."""
import math

import numpy as np
import pytest

from fila_petsc.model import filament_ref as ref
from fila_petsc.io.xdmf import write_xdmf
from fila_petsc.model.array import ArrayLayout, FilamentArray, Share, turn
from fila_petsc.model.mobility import grand_mobility, mobility_product
from fila_petsc.model.params import FilamentParams, ParameterError
from fila_petsc.model.quaternion import dexpinv

P = FilamentParams(f=30.0, kappa0=0.5)


def bent(p, seed, scale=0.05):
    """A bent state: the rest arc perturbed by small random rotations."""
    fil = FilamentArray(p, ArrayLayout.line(1, 0.0)).single
    return fil.perturb(fil.arc(), np.random.default_rng(seed).normal(scale=scale, size=p.ndof))


@pytest.mark.parametrize("model", ["rpy-wall", "rpy", "local"])
def test_the_mobility_product_is_the_dense_mobilitys(model):
    rng = np.random.default_rng(3)
    x = rng.uniform(-15, 15, (60, 3))
    x[:, 2] = rng.uniform(1.2, 25, 60)
    loads = rng.normal(size=6 * 60)
    dense = grand_mobility(x, 1.0, 1.0, model) @ loads
    assert np.max(np.abs(mobility_product(x, loads, 1.0, 1.0, model) - dense)) <= 1e-14 * np.max(np.abs(dense))


def test_one_filament_is_the_filament_bit_for_bit():
    q = bent(P, 1)
    one = FilamentArray(P, ArrayLayout(((7.0, -3.0),), (0.8,)))        # anywhere, turned: the same
    assert np.array_equal(one.rhs(q[None]), one.single.rhs(q))


def test_the_coupled_path_of_a_filament_far_from_the_others_is_the_filaments():
    """The array's own path (the coupled constraint solve, the frames, its Broyden on block Jacobians),
    not the shortcut of one filament: a filament moved and turned, its partner 1e6 a away (coupling
    ~(L/d)^3 ~ 1e-13), moves as the Filament does, its velocities to 1e-10 and 0.05 tau of IVP to 1e-9."""
    import fila_petsc
    q = bent(P, 9, scale=0.02)
    layout = ArrayLayout(((5.0, -3.0), (1e6, 0.0)), (0.7, 0.0))
    U, _ = FilamentArray(P, layout).velocities(np.stack([q, q]))
    alone = FilamentArray(P, ArrayLayout.line(1, 0.0)).single.velocities(q)[0]
    assert np.max(np.abs(U[0] - alone)) < 1e-10 * np.max(np.abs(alone))
    run = dict(t_final=0.05, perturb=0.0, output_dt=0.05)
    pair = fila_petsc.ivp(P.with_(f=40.0), q0=np.stack([q, q]), layout=layout, **run)
    single = fila_petsc.ivp(P.with_(f=40.0), q0=q, **run)
    assert np.max(np.abs(pair.q[-1, 0] - single.q[-1])) < 1e-9


def dense_array_velocities(arr, q):
    """The array's constrained velocities by one dense solve: the whole grand mobility and G."""
    X, f, Gt = arr.lab_operators(q)
    Mob = grand_mobility(X, arr.p.a, arr.p.eta, arr.p.mobility)
    G = np.zeros((sum(g.shape[1] for g in Gt), Mob.shape[0]))
    n6, nl = 6 * arr.p.N, Gt[0].shape[1]
    for m, g in enumerate(Gt):
        G[m * nl:(m + 1) * nl, m * n6:(m + 1) * n6] = g.T
    lam = -np.linalg.solve(G @ Mob @ G.T, G @ Mob @ f)
    U = (Mob @ (f + G.T @ lam)).reshape(arr.M, arr.p.N, 2, 3)
    return np.stack([U[m] @ arr.R[m] for m in range(arr.M)]).reshape(arr.M, arr.p.N, 6)


def test_the_coupled_constraint_solve_is_the_dense_one():
    """Three filaments close together (bases 0.3 L apart, turned differently), each bent its own way:
    the conjugate-gradient multipliers give the dense solve's velocities to 1e-10."""
    layout = ArrayLayout(((0.0, 0.0), (13.0, 2.0), (-5.0, 12.0)), (0.0, 1.0, -2.0))
    arr = FilamentArray(P, layout)
    q = np.stack([bent(P, s) for s in (1, 2, 3)])
    U, _ = arr.velocities(q)
    dense = dense_array_velocities(arr, q)
    assert np.max(np.abs(U - dense)) <= 1e-10 * np.max(np.abs(dense))
    assert 0 < arr.iterations[-1] < 30


def test_the_wall_symmetries():
    """Turning the whole array about the wall normal, or moving it along the wall, changes no filament's
    velocities in its own frame (to the solve's tolerance)."""
    q = np.stack([bent(P, s) for s in (4, 5)])
    layout = ArrayLayout(((0.0, 0.0), (20.0, 5.0)), (0.3, 2.0))
    base = FilamentArray(P, layout).rhs(q)
    R = turn(1.1)[:2, :2]
    turned = ArrayLayout(tuple(R @ np.array(b) + (40.0, -9.0) for b in layout.bases),
                         tuple(a + 1.1 for a in layout.angles))
    assert np.max(np.abs(FilamentArray(P, turned).rhs(q) - base)) <= 1e-10 * np.max(np.abs(base))


def test_a_pair_turned_into_each_other_moves_alike():
    """Two filaments at (+-d/2, 0) turned by 0 and pi, in the same own state: the rotation by pi about the
    wall normal exchanges them, so their velocities are the same, to round-off."""
    q = bent(P, 6, scale=0.2)
    arr = FilamentArray(P, ArrayLayout(((-11.0, 0.0), (11.0, 0.0)), (0.0, math.pi)))
    U, _ = arr.velocities(np.stack([q, q]))
    assert np.max(np.abs(U[0] - U[1])) <= 1e-10 * np.max(np.abs(U))
    assert np.max(np.abs(U[0] - FilamentArray(P, ArrayLayout.line(1, 0.0)).velocities(q[None])[0][0])) > 1e-4


def test_far_apart_the_coupling_decays_as_the_walls_far_field():
    """Two filaments 10 L and 20 L apart: each moves as alone up to the coupling, which falls as d^-3
    (a force parallel to a no-slip wall is a source dipole in the far field): the ratio over the doubling
    is within 20 % of 8."""
    q = bent(P, 7, scale=0.2)
    alone = FilamentArray(P, ArrayLayout.line(1, 0.0)).single.rhs(q)
    L = P.N * P.dL
    gap = [np.max(np.abs(FilamentArray(P, ArrayLayout.line(2, d)).rhs(np.stack([q, q]))[:P.ndof] - alone))
           for d in (10 * L, 20 * L)]
    assert gap[1] < 1e-5 * np.max(np.abs(alone)) and abs(gap[0] / gap[1] - 8) < 1.6, gap


def test_the_upright_array_is_steady():
    """Upright filaments are in static equilibrium whatever the coupling: every velocity vanishes."""
    arr = FilamentArray(P.with_(kappa0=0.0, f=40.0), ArrayLayout.line(3, 11.0))
    assert np.max(np.abs(arr.rhs(arr.upright()))) < 1e-12


def test_bad_layouts_are_refused_naming_the_reason():
    with pytest.raises(ParameterError, match="allowed >= 2 a"):
        FilamentArray(P, ArrayLayout(((0.0, 0.0), (1.0, 0.0)), (0.0, 0.0)))
    with pytest.raises(ParameterError, match="one per base"):
        ArrayLayout(((0.0, 0.0), (5.0, 0.0)), (0.0,))
    with pytest.raises(ParameterError, match="planar is not available for arrays"):
        FilamentArray(P.with_(planar=True), ArrayLayout.line(2, 20.0))


def test_the_layouts():
    ring = ArrayLayout.ring(6, 30.0)
    assert np.allclose(np.linalg.norm(ring.bases, axis=1), 30.0) and ring.M == 6
    assert np.isclose(ring.angles[1] - ring.angles[0], 2 * np.pi / 6)
    line = ArrayLayout.line(4, 11.0)
    assert np.allclose(np.diff(np.asarray(line.bases)[:, 0]), 11.0) and np.isclose(np.mean(line.bases), 0.0)
    assert ArrayLayout.grid(2, 3, 10.0, 20.0).M == 6 and ArrayLayout.grid(2, 3, 10.0, 20.0).closest_bases() == 10.0


def test_a_filaments_loads_are_the_references():
    """The core's loads and G^T of one filament (what it brings to an array) against the NumPy
    reference, to round-off."""
    q = bent(P, 8, scale=0.3)
    fil = FilamentArray(P, ArrayLayout.line(1, 0.0)).single
    Y, f, Gt = fil.loads(q)
    F, T = ref.external_loads(P, q)
    assert np.allclose(Y, ref.positions(P, q), rtol=0, atol=1e-13)
    assert np.allclose(f, np.hstack([F, T]).ravel(), rtol=0, atol=1e-12 * np.max(np.abs(f)))
    assert np.allclose(Gt, ref.constraint_matrix(P, q), rtol=0, atol=1e-14)


def start_state(seed=2):
    fil = FilamentArray(P, ArrayLayout.line(1, 0.0)).single
    return fil.perturb(fil.arc(), np.random.default_rng(seed).normal(scale=0.02, size=P.ndof))


def test_an_array_ivp_keeps_the_pairs_symmetry():
    """The pair turned into each other by the rotation by pi about the wall normal (bending away from each
    other), both from one state: the IVP keeps them equal to round-off, and one filament is the
    Filament's IVP bit for bit."""
    import fila_petsc
    q = start_state()
    run = dict(t_final=0.2, perturb=0.0, output_dt=0.1)
    pair = fila_petsc.ivp(P.with_(f=40.0), q0=np.stack([q, q]),
                          layout=ArrayLayout(((-11.0, 0.0), (11.0, 0.0)), (math.pi, 0.0)), **run)
    assert pair.q.shape == (3, 2, P.N, 4) and pair.tip.shape == (3, 2, 3)
    assert np.max(np.abs(pair.q[-1, 0] - pair.q[-1, 1])) < 1e-12
    assert np.max(np.abs(pair.q[-1, 0] - pair.q[0, 0])) > 1e-3               # it moved
    alone = fila_petsc.ivp(P.with_(f=40.0), q0=q, **run)
    one = fila_petsc.ivp(P.with_(f=40.0), q0=q[None], layout=ArrayLayout(((5.0, 5.0),), (1.0,)), **run)
    assert np.array_equal(one.q, alone.q)


@pytest.mark.slow
def test_an_array_ivp_far_apart_and_its_order():
    """A pair 10 L and 20 L apart moves as one filament alone up to the coupling, which falls as d^-3
    over the doubling (ratio within 25 % of 8) after 0.5 tau; and BDF2 on a close pair (d = L/2)
    converges at second order: against the step of 5e-4 tau, the differences at 4, 2, 1e-3 tau fall by
    the ratios 4.2 and 5.0 that order 2 gives (within 15 %)."""
    import fila_petsc
    q = start_state()
    p, L = P.with_(f=40.0), P.N * P.dL
    run = dict(t_final=0.5, perturb=0.0, output_dt=0.5)
    alone = fila_petsc.ivp(p, q0=q, **run).q[-1]
    gap = [np.max(np.abs(fila_petsc.ivp(p, q0=np.stack([q, q]), layout=ArrayLayout.line(2, d), **run).q[-1, 0]
                         - alone)) for d in (10 * L, 20 * L)]
    assert abs(gap[0] / gap[1] - 8) < 2, gap
    tips = [fila_petsc.ivp(p, q0=np.stack([q, q]), layout=ArrayLayout.line(2, 22.0), t_final=0.2, dt=dt,
                           perturb=0.0, output_dt=0.2).tip[-1] for dt in (4e-3, 2e-3, 1e-3, 5e-4)]
    e = [np.max(np.abs(t - tips[-1])) for t in tips[:3]]
    assert abs(e[0] / e[1] / 4.2 - 1) < 0.15 and abs(e[1] / e[2] / 5.0 - 1) < 0.15, e


def contact_forces(arr, X):
    """The segment barrier between segments of different filaments closer than 2.2 a (lab, (M, N, 3)):
    the NumPy reference of the core's contact between filaments."""
    F = np.zeros_like(X)
    scale, cut = arr.p.barrier * arr.p.KB / arr.p.a**2, 2.2 * arr.p.a
    for m in range(arr.M):
        for n in range(m + 1, arr.M):
            r = X[m][:, None, :] - X[n][None, :, :]
            d = np.linalg.norm(r, axis=-1)
            near = d < cut
            if not near.any():
                continue
            fij = np.where(near[..., None], (ref.barrier_force(d, cut, scale) / d)[..., None] * r, 0.0)
            F[m] += fij.sum(axis=1)
            F[n] -= fij.sum(axis=0)
    return F


def reference_step_residual(arr, problem, z):
    """An array step's residual in NumPy from the core's one-filament pieces (loads, G^T) and the
    mobility product: every filament's residual (bdf_ref.py) with the coupled velocities."""
    p, N, M = arr.p, arr.p.N, arr.M
    q = arr.step_states(problem, z)
    lam = z[:arr.nlam].reshape(M, -1)
    contact = contact_forces(arr, arr.positions(q))
    Y, loads = [], []
    for m in range(M):
        extra = contact[m] @ arr.R[m] + (0 if problem.extra_force is None else problem.extra_force[m])
        Ym, fm, Gtm = arr.single.loads(q[m], extra)
        Y.append(Ym)
        loads.append(((fm + Gtm @ lam[m]).reshape(N, 2, 3) @ arr.R[m].T).ravel())
    lab = np.stack([arr.offsets[m] + Y[m] @ arr.R[m].T for m in range(M)]).reshape(-1, 3)
    U = mobility_product(lab, np.concatenate(loads), p.a, p.eta, p.mobility).reshape(M, N, 2, 3)
    b_dt, u, out = problem.b * problem.dt, z[arr.nlam:].reshape(M, N - 1, 3), []
    for m in range(M):
        V, W = U[m, :, 0] @ arr.R[m], U[m, :, 1] @ arr.R[m]
        own = arr.own_problem(problem, m)
        R = np.empty((N, 6))
        R[:, :3] = Y[m] - own.Htr - b_dt * V
        R[0, 3:] = b_dt * W[0]
        R[1:, 3:] = u[m] - own.Hrot.reshape(-1, 3) - b_dt * dexpinv(u[m], W[1:])
        out.append(R.ravel())
    return np.concatenate(out)


def test_the_arrays_step_residual_is_the_references():
    """The core's residual of an array step against the NumPy one, to round-off: three filaments turned
    differently, two of them close enough to touch (the contact between filaments), at random unknowns
    and with perturbation forces; and one filament's against the core's own one-filament residual."""
    from fila_petsc import _core
    from fila_petsc.integrate.bdf import StepProblem
    rng = np.random.default_rng(11)
    layout = ArrayLayout(((0.0, 0.0), (3.0, 0.5), (-20.0, 14.0)), (0.0, 2.5, -1.0))
    for arr in (FilamentArray(P, layout), FilamentArray(P, ArrayLayout(((3.0, 4.0),), (0.7,)))):
        q = np.stack([bent(P, s) for s in range(arr.M)])
        X = arr.positions(q)
        problem = StepProblem(qn=q, Htr=X + rng.normal(scale=0.01, size=X.shape),
                              Hrot=rng.normal(scale=0.01, size=arr.ndof),
                              extra_force=rng.normal(scale=0.1, size=(arr.M, P.N, 3)), dt=1e-3, b=2 / 3)
        z = np.concatenate([rng.normal(scale=0.05, size=arr.nlam), rng.normal(scale=0.01, size=arr.ndof)])
        R, ref_R = arr.step_residual(problem, z), reference_step_residual(arr, problem, z)
        assert np.max(np.abs(R - ref_R)) <= 1e-12 * np.max(np.abs(ref_R))
        if arr.M == 3:
            assert np.max(np.abs(contact_forces(arr, X))) > 0        # the close pair touches
        else:
            own = np.empty(P.N * 6)             # the perturbation forces, in the filament's frame, as the core's
            _core.step_residual(arr.single.core_params, arr.own_problem(problem, 0), z, own)
            assert np.max(np.abs(R - own)) <= 1e-12 * np.max(np.abs(own))


@pytest.mark.slow
def test_the_documented_array_example_runs(tmp_path):
    import re
    import subprocess
    import sys
    from conftest import ROOT
    text = open(f"{ROOT}/docs/arrays.md").read()
    script = tmp_path / "arrays.py"
    script.write_text("\n".join(re.findall(r"```python\n(.*?)```", text, re.S)))
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr


ARRAY_RUN = ["-fil_N", 10, "-fil_f", 40, "-array_layout", "line", "-array_count", 3, "-array_spacing", 11,
             "-ivp_output_dt", 0.01, "-quiet"]


@pytest.mark.slow
def test_fila_ivp_runs_an_array_and_writes_its_layout(tmp_path):
    """`fila ivp -array_layout line` writes every filament's frames and the layout; the file read back
    is the Python call's trajectory bit for bit; the plots draw it."""
    import fila_petsc
    from conftest import run_fila
    out = tmp_path / "line.h5"
    run_fila("ivp", *ARRAY_RUN, "-ivp_t_final", 0.1, "-o", out, check=0)
    stored = fila_petsc.load(out)
    assert stored.q.shape == (11, 3, 10, 4) and stored.tip.shape == (11, 3, 3)
    assert np.allclose(np.asarray(stored.layout.bases)[:, 0], [-11.0, 0.0, 11.0])
    again = fila_petsc.ivp({"N": 10, "f": 40}, layout=ArrayLayout.line(3, 11.0), t_final=0.1, output_dt=0.01)
    assert np.array_equal(stored.q, again.q) and np.array_equal(stored.centres, again.centres)
    opened = fila_petsc.open(out)
    assert opened.states.shape == (11, 3, 10, 4) and opened.layout == stored.layout
    xdmf, frames = write_xdmf(str(out))             # one polyline per filament, in the lab
    assert frames == 11 and 'NumberOfElements="3"' in open(xdmf).read()
    import h5py
    with h5py.File(xdmf + ".h5") as fh:
        Y, t = fh["centres/000010"][()].reshape(3, 10, 3), fh["tangent/000010"][()].reshape(3, 10, 3)
    assert np.array_equal(Y, stored.centres[10])
    # the robot arm in the lab: each link joins neighbouring centres along the mean of their tangents
    assert np.allclose(Y[:, 1:] - Y[:, :-1], 0.5 * P.dL * (t[:, 1:] + t[:, :-1]), atol=1e-12)
    ring = tmp_path / "ring.h5"                    # filaments turned 0, 2 pi/3, 4 pi/3: frames into the lab
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-fil_kappa0", 1.0, "-ivp_init", "arc", "-array_layout", "ring",
             "-array_count", 3, "-array_radius", 15, "-ivp_t_final", 0.02, "-xdmf", "-o", ring, "-quiet", check=0)
    with h5py.File(str(ring)[:-3] + ".xdmf.h5") as fh:
        Y, t = fh["centres/000000"][()].reshape(3, 10, 3), fh["tangent/000000"][()].reshape(3, 10, 3)
    assert np.allclose(Y[:, 1:] - Y[:, :-1], 0.5 * P.dL * (t[:, 1:] + t[:, :-1]), atol=1e-12)
    assert np.ptp(t[:, -1, 0]) > 0.1                 # the bent arcs point different ways in the lab
    for kind, name in (("trajectory", "line.png"), ("animation", "line.gif")):
        run_fila("plot", kind, out, "-o", tmp_path / name, check=0)
        assert (tmp_path / name).stat().st_size > 1000


@pytest.mark.parametrize("extra, message", [
    (["-array_layout", "grid", "-array_count", 4, "-array_rows", 3], "-array_rows 3 does not divide -array_count 4"),
    (["-array_layout", "line", "-array_spacing", 1.5], "-array_spacing: array bases 1.5 a apart: allowed >= 2 a"),
    (["-array_layout", "line", "-fil_planar"], "planar is not available for arrays"),
    (["-array_layout", "hexagon"], "-array_layout 'hexagon' unknown"),
    (["-array_layout", "file"], "-array_layout file needs -array_file PATH"),
    (["-array_layout", "line", "-array_count", 0], "-array_count 0 is out of range"),
    (["-array_count", 4], "-array_count 4 is not used by one filament (give -array_layout)"),
    (["-array_layout", "ring", "-array_spacing", 30], "-array_spacing 30.0 is not used by -array_layout ring"),
    (["-array_layout", "ring", "-array_radius", 0.5], "-array_radius: array bases"),
    (["-array_layout", "line", "-array_cutoff", -1], "-array_cutoff -1.0 is out of range: allowed >= 0"),
    (["-array_cutoff", 30], "-array_cutoff 30.0 is not used by one filament"),
])
def test_bad_array_options_are_refused_before_any_work(tmp_path, extra, message):
    from conftest import run_fila
    res = run_fila("ivp", "-fil_N", 10, *extra)
    assert res.returncode == 2 and message in res.stderr, res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("ranks", [0, 2])
def test_a_killed_array_run_resumes_bit_for_bit(tmp_path, ranks):
    """An array's IVP stopped by SIGTERM and resumed with -ivp_resume ends where the run that was never
    stopped ends, to the last bit (the checkpoint holds every filament's Jacobian blocks: on 2 ranks,
    each rank's gathered into it)."""
    import json
    from conftest import run_fila, stopped
    args = [*ARRAY_RUN, "-ivp_t_final", 1.5]
    run_fila("ivp", *args, "-summary", tmp_path / "full.json", mpi=ranks, check=0)
    out = tmp_path / "cut.h5"
    status = stopped("ivp", [*args, "-o", out], str(out) + ".partial", lambda fh: fh["trajectory/t"].shape[0] > 20,
                     mpi=ranks)
    assert status == (1 if ranks else 143)      # mpiexec, whose ranks stopped with 143, exits with 1
    run_fila("ivp", *args, "-o", out, "-ivp_resume", "-summary", tmp_path / "cut.json", mpi=ranks, check=0)
    full, cut = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("full", "cut"))
    assert full["tip_final"] == cut["tip_final"] and full["steps"] == cut["steps"]


@pytest.mark.slow
def test_the_spectrum_of_a_pair_splits_by_its_symmetry():
    """The upright pair L/2 apart at f = 36 (above its first crossing, 33.90): SLEPc's rightmost eigenvalues
    on the array's shell Jacobian equal those of a dense central-difference Jacobian (another step,
    another order, LAPACK) to 1e-6 /tau, and each eigenvector is even or odd under the exchange of the
    two filaments (the mirror x -> -x between them) to 1e-6: the symmetry splits the spectrum exactly."""
    import fila_petsc
    from fila_petsc.model.tau import relaxation_time, rhs_jacobian
    layout, p = ArrayLayout.line(2, 22.0), P.with_(f=36.0, kappa0=0.0)
    s = fila_petsc.steady(p, init="upright", spectrum=fila_petsc.SpectrumSettings(nev=4), layout=layout)
    assert s.q.shape == (2, P.N, 4) and s.residual < 1e-10
    arr = FilamentArray(p, layout, rtol=1e-14)
    dense = np.linalg.eigvals(rhs_jacobian(arr, arr.upright(), 1e-6) * relaxation_time(p))
    for lam in s.eigenvalues:
        assert np.min(np.abs(dense - lam)) < 1e-6, (lam, dense[np.argsort(-dense.real)[:4]])
    sigma = np.array([1.0, -1.0, -1.0])
    for v in s.eigenvectors.T:
        w1, w2 = v[:P.ndof].reshape(-1, 3), v[P.ndof:].reshape(-1, 3)
        even, odd = np.linalg.norm(w1 * sigma + w2), np.linalg.norm(w1 * sigma - w2)
        assert min(even, odd) < 1e-6 * max(even, odd)
    w1, w2 = s.eigenvectors[:P.ndof, 0].reshape(-1, 3), s.eigenvectors[P.ndof:, 0].reshape(-1, 3)
    assert s.eigenvalues[0].real > 1.0                  # in-phase in-plane beating goes first, unstable there:
    assert np.linalg.norm(w1 * sigma + w2) < 1e-6 * np.linalg.norm(w1)      # both bend the same way in x,
    assert np.sum(np.abs(w1[:, 1]) ** 2) > 0.99 * np.sum(np.abs(w1) ** 2)    # rotating about y


@pytest.mark.slow
def test_an_array_ivp_shared_by_ranks_is_the_one_rank_ivp(tmp_path):
    """`mpiexec -n 2` and `-n 3` (oversubscribed) on an array's IVP: every rank runs the steps, their
    mobility products' pairs split between them and summed, rank 0 writes; the trajectory equals the
    one-rank one to round-off (the parts are summed in another order: not bit for bit), with the same
    Broyden iterations; a refusal on rank 0 stops every rank. The pair split covers every pair once: the
    parts of a product sum to it."""
    import json
    from conftest import run_fila
    from fila_petsc.model.mobility import pair_rows
    x = np.random.default_rng(2).uniform(1.5, 30.0, (37, 3))
    g = np.random.default_rng(3).normal(size=6 * 37)
    for parts in (2, 3, 5):
        edges = pair_rows(37, parts)
        total = sum(mobility_product(x, g, rows=(edges[k], edges[k + 1])) for k in range(parts))
        assert np.max(np.abs(total - mobility_product(x, g))) < 1e-14 * np.max(np.abs(total))
    args = [*ARRAY_RUN, "-array_count", 6, "-ivp_t_final", 0.3]
    run_fila("ivp", *args, "-summary", tmp_path / "one.json", check=0)
    one = json.loads((tmp_path / "one.json").read_text())
    for ranks in (2, 3):
        out = tmp_path / f"r{ranks}.h5"
        run_fila("ivp", *args, "-o", out, "-summary", tmp_path / f"r{ranks}.json", mpi=ranks, check=0)
        shared = json.loads((tmp_path / f"r{ranks}.json").read_text())
        assert np.max(np.abs(np.array(shared["tip_final"]) - one["tip_final"])) < 1e-10
        assert shared["broyden_iterations"] == one["broyden_iterations"] and out.exists()
    res = run_fila("ivp", *args, "-fil_f", 41, "-o", tmp_path / "r2.h5", mpi=2, timeout=120)   # every rank stops
    assert res.returncode == 2 and "made with other settings" in res.stderr


@pytest.mark.slow
def test_an_array_is_kept_only_with_the_same_bases(tmp_path):
    """The layout's bases and angles are part of the run's fingerprint: an -array_file changed under its
    name makes its finished output refused (exit 2, naming them), not kept."""
    from conftest import run_fila
    layout, out = tmp_path / "bases.txt", tmp_path / "a.h5"
    layout.write_text("0 0 0\n22 0 0\n")
    args = ["ivp", "-fil_N", 10, "-array_layout", "file", "-array_file", layout, "-ivp_t_final", 0.02, "-o", out,
            "-quiet"]
    run_fila(*args, check=0)
    run_fila(*args, check=0)                                    # the same bases: kept
    layout.write_text("0 0 0\n40 0 1.0\n")
    res = run_fila(*args, check=2)
    assert "array_bases_angles" in res.stderr and "-overwrite replaces it" in res.stderr


@pytest.mark.slow
def test_fila_spectrum_of_an_array_stores_its_layout_and_mirror_parities(tmp_path):
    """`fila spectrum -array_layout line` on a pair: the upright pair is steady, each eigenvector is even
    or odd under the mirror between the two filaments (parity +-1 to 1e-8: the exchange symmetry is
    exact), the file holds the layout and the pair's states, and a rerun of its points with another
    spacing is refused; a bent pair (kappa0 != 0, both curved towards +x) has no such mirror, and no
    parity is claimed."""
    import json
    import fila_petsc
    from conftest import run_fila
    pair = ["-fil_N", 10, "-array_layout", "line", "-array_count", 2, "-array_spacing", 11, "-quiet"]
    out = tmp_path / "pair.h5"
    run_fila("spectrum", *pair, "-fil_f", 36, "-steady_init", "upright", "-eps_nev", 4, "-o", out,
             "-summary", tmp_path / "pair.json", check=0)
    s = json.loads((tmp_path / "pair.json").read_text())
    assert s["residual"] < 1e-10 and len(s["tip"]) == 2 and len(s["mean_bending_energy"]) == 2
    assert np.max(np.abs(np.abs(s["mirror_parity"]) - 1.0)) < 1e-8
    (result,) = fila_petsc.load(out)
    assert result.q.shape == (2, 10, 4) and result.layout == ArrayLayout.line(2, 11.0)
    assert np.array_equal(result.eigenvalues, np.array(s["eigenvalues"]) @ [1, 1j])
    assert fila_petsc.open(out).layout == result.layout
    bent = tmp_path / "bent.json"
    run_fila("spectrum", *pair, "-fil_f", 10, "-fil_kappa0", 0.785, "-eps_nev", 2, "-summary", bent, check=0)
    s = json.loads(bent.read_text())
    assert s["converged"] and s["residual"] < 1e-9 and "mirror_parity" not in s
    assert abs(s["tip"][0][0] - s["tip"][1][0] - (-11.0)) < 1e-9        # the same shape at each base
    run_fila("steady", *pair, "-fil_f", "30,36", "-steady_init", "upright", "-o", tmp_path / "two.h5", check=0)
    res = run_fila("steady", *pair[:-2], 12, "-quiet", "-fil_f", "30,36", "-steady_init", "upright",
                   "-o", tmp_path / "two.h5")
    assert res.returncode != 0 and "other settings" in res.stderr


def test_a_cutoff_drops_exactly_the_far_pairs_and_its_error_decays_with_it():
    """With a cutoff, the mobility product is the dense grand mobility with the blocks between filaments
    farther apart than the cutoff zeroed (to round-off), and so is the core's array step residual; the
    full model (no cutoff) is the product without the option, bit for bit. The error of a line's
    constrained velocities against the full coupling falls with the cutoff R as the dropped pairs' sum,
    sum over k > R/d of (k d)^-3 ~ R^-2: by about 2^2 from R = 2d to 4d."""
    from fila_petsc.integrate.bdf import StepProblem
    p, d, M = P.with_(f=30.0), 22.0, 9
    line = ArrayLayout.line(M, d)
    full = FilamentArray(p, line)
    q = np.stack([bent(p, s) for s in range(M)])
    X = full.positions(q).reshape(-1, 3)
    g = np.random.default_rng(5).normal(size=6 * len(X))
    dense = grand_mobility(X, p.a, p.eta, p.mobility)
    rng = np.random.default_rng(6)
    problem = StepProblem(qn=q, Htr=full.positions(q) + rng.normal(scale=0.01, size=(M, p.N, 3)),
                          Hrot=rng.normal(scale=0.01, size=full.ndof), extra_force=None, dt=1e-3, b=2 / 3)
    z = np.concatenate([rng.normal(scale=0.05, size=full.nlam), rng.normal(scale=0.01, size=full.ndof)])
    for R in (1.5 * d, 3.5 * d):
        layout = ArrayLayout(line.bases, line.angles, R)
        masked = dense * np.kron(layout.coupled(), np.ones((6 * p.N, 6 * p.N)))
        U = mobility_product(X, g, p.a, p.eta, p.mobility, coupled=layout.coupled())
        assert np.max(np.abs(U - masked @ g)) < 1e-13 * np.max(np.abs(U))
        core = FilamentArray(p, layout).step_residual(problem, z)
        by_dense = FilamentArray(p, layout, share=DenseShare(p, layout)).shared_residual(
            [full.own_problem(problem, m) for m in range(M)], z)
        assert np.max(np.abs(core - by_dense)) < 1e-12 * np.max(np.abs(core))
    assert full.share.coupled is None and line.coupled() is None
    assert np.array_equal(mobility_product(X, g, coupled=np.ones((M, M), bool)), mobility_product(X, g))
    U_full = full.velocities(q)[0]
    errors = []
    for R in (2 * d + 1, 4 * d + 1):
        cut = FilamentArray(p, ArrayLayout(line.bases, line.angles, R))
        errors.append(np.max(np.abs(cut.velocities(q)[0] - U_full)) / np.max(np.abs(U_full)))
    assert 2.5 < errors[0] / errors[1] < 8.0, errors


class DenseShare(Share):
    """The serial share with the products of the dense grand mobility, the blocks between uncoupled
    filaments zeroed."""

    def product(self, X, g):
        N, p = len(X) // len(self.own), self.p
        kept = np.ones((len(self.own),) * 2) if self.coupled is None else self.coupled
        return (grand_mobility(X, p.a, p.eta, p.mobility) * np.kron(kept, np.ones((6 * N, 6 * N)))) @ g


def test_fila_ivp_with_a_cutoff_stores_it_and_is_the_python_calls(tmp_path):
    """`-array_cutoff R` gives the layout with that cutoff: the file holds it, `load` returns it, and the
    trajectory is the Python call's with that layout bit for bit; it differs from the full coupling's."""
    import fila_petsc
    from conftest import run_fila
    out = tmp_path / "cut.h5"
    run_fila("ivp", *ARRAY_RUN, "-array_cutoff", 15, "-ivp_t_final", 0.05, "-o", out, check=0)
    stored = fila_petsc.load(out)
    line = ArrayLayout.line(3, 11.0)
    assert stored.layout == ArrayLayout(line.bases, line.angles, 15.0)
    again = fila_petsc.ivp({"N": 10, "f": 40}, layout=stored.layout, t_final=0.05, output_dt=0.01)
    full = fila_petsc.ivp({"N": 10, "f": 40}, layout=line, t_final=0.05, output_dt=0.01)
    assert np.array_equal(stored.q, again.q) and not np.array_equal(stored.q, full.q)
