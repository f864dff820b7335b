"""The filament right-hand side: compiled vs reference, exact rest arcs, symmetries, a published value."""
import numpy as np
import pytest

from fila_petsc.model import filament_ref as ref
from fila_petsc.model import geometry
from fila_petsc.model.filament import Filament
from fila_petsc.model.params import FilamentParams, ParameterError
from fila_petsc.model.quaternion import qconj, qexp, qlog, qmul
from fila_petsc.model.tau import relaxation_time, rhs_jacobian
from fila_petsc.states.dense import steady_state
from conftest import perturbed


@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("frame", ["material", "lab"])
@pytest.mark.parametrize("mobility", ["rpy-wall", "rpy", "local"])
def test_compiled_rhs_equals_reference(planar, frame, mobility):
    p = FilamentParams(N=12, f=60, kappa0=1.2, beta=1.4, frame=frame, mobility=mobility, planar=planar)
    fil = Filament(p)
    q = perturbed(fil, fil.arc(), 0.1, seed=5)
    a, b = fil.rhs(q), ref.rhs(p, q)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


@pytest.mark.parametrize("planar", [False, True])
def test_shape_equals_reference_bit_for_bit(planar):
    """Production tangents, centres and tip are the reference's to the last bit (the integrator starts
    from these centres, so a rounding change would change every trajectory)."""
    p = FilamentParams(N=12, kappa0=1.2, planar=planar)
    fil = Filament(p)
    q = perturbed(fil, fil.arc(), 0.3, seed=11)
    t, Y = ref.frames(q)[0], ref.positions(p, q)
    assert np.array_equal(fil.tangents(q), t)
    assert np.array_equal(fil.positions(q), Y)
    assert np.array_equal(fil.tip(q), Y[-1] + 0.5 * p.dL * t[-1])


@pytest.mark.parametrize("planar", [False, True])
def test_difference_is_the_lie_algebra_difference(planar):
    """q1 (-) q0 (compiled) is the rotation vector of q1 q0^-1 the short way round (quaternion.py), and
    perturb inverts it, for one state and for a stack."""
    fil = Filament(FilamentParams(N=12, planar=planar))
    q0 = perturbed(fil, fil.arc(), 0.4, seed=3)
    q1 = np.array([perturbed(fil, q0, 0.8, seed=s) for s in (4, 5, 6)])
    r = qmul(q1[:, 1:], qconj(q0[1:]))
    r *= np.where(r[..., :1] < 0, -1.0, 1.0)
    v = qlog(r)
    expected = v[..., 1] if planar else v.reshape(3, -1)
    assert np.max(np.abs(fil.difference(q1, q0) - expected)) < 1e-14
    assert np.max(np.abs(fil.difference(q1[0], q0) - expected[0])) < 1e-14
    assert np.max(np.abs(fil.canonical(fil.perturb(q0, fil.difference(q1[1], q0))) - fil.canonical(q1[1]))) < 1e-13


@pytest.mark.parametrize("frame", ["material", "lab"])
@pytest.mark.parametrize("kappa0", [0.3, np.pi / 2, 3 * np.pi / 4, 2.8])
def test_rest_state_is_exact_discrete_arc(frame, kappa0):
    """f = 0: Newton from the upright state lands on the arc 4 sin(phi/4)/dL = kappa0/((N-1)dL)."""
    p = FilamentParams(kappa0=kappa0, frame=frame)
    fil = Filament(p)
    tau = relaxation_time(p)
    q, res, _ = steady_state(fil, fil.upright(), atol=1e-10 / tau)
    phi = 4 * np.arcsin(kappa0 / (4 * (p.N - 1)))
    t = ref.frames(q)[0]
    angles = np.arctan2(t[:, 0], t[:, 2])
    assert np.allclose(np.diff(angles), phi, atol=1e-9)
    assert np.max(np.abs(t[:, 1])) < 1e-12                       # planar, in (x, z), toward +x
    assert np.max(np.abs(ref.link_moments(p, q))) < 1e-9 * p.KB * kappa0 / p.L
    assert np.max(np.abs(fil.rhs(fil.arc()))) * tau < 1e-10          # round-off of Omega


def test_passive_relaxation_dissipates_energy():
    from fila_petsc.integrate.bdf import BDFIntegrator
    p = FilamentParams(f=0.0)
    fil = Filament(p)
    tau = relaxation_time(p)
    integ = BDFIntegrator(fil, 0.002 * tau)
    integ.start(perturbed(fil, fil.arc(turning=0.3), 0.002, seed=2))
    E = [fil.elastic_energy(integ.q)]
    for _ in range(500):
        integ.step()
        E.append(fil.elastic_energy(integ.q))
    assert np.all(np.diff(E) < 0)
    # late on only the slowest mode is left: E ~ exp(-2 t / tau), the definition of tau
    slope = np.log(E[-1] / E[250]) / (250 * 0.002)
    assert slope == pytest.approx(-2.0, rel=0.01)


def test_planar_model_matches_3d_on_planar_states():
    p3 = FilamentParams(f=80, kappa0=2.0, beta=1.7)
    f3, f2 = Filament(p3), Filament(p3.with_(planar=True))
    rng = np.random.default_rng(1)
    q = f2.perturb(f2.arc(), 0.2 * rng.standard_normal(f2.ndof))   # rotations about y only: planar
    w3 = f3.rhs(q).reshape(-1, 3)
    assert np.max(np.abs(w3[:, [0, 2]])) <= 1e-14 * np.max(np.abs(w3))   # mirror symmetry y -> -y
    assert np.max(np.abs(w3[:, 1] - f2.rhs(q))) <= 1e-12 * np.max(np.abs(w3))


def test_isotropic_rotation_about_z_is_a_symmetry():
    """kappa0 = 0, beta = 1: rotating a state about z, frames turned back about t, rotates Omega."""
    p = FilamentParams(f=45)
    fil = Filament(p)
    q = perturbed(fil, fil.upright(), 0.15, seed=7)
    alpha = 0.7
    rz = qexp(np.array([0.0, 0.0, alpha]))
    qr = qmul(rz, q)
    t = ref.frames(qr)[0]
    qr = qmul(qr, np.broadcast_to(qexp(np.array([-alpha, 0.0, 0.0])), qr.shape))  # turn back about body t
    assert np.allclose(ref.frames(qr)[0], t)
    qr[0] = q[0]
    R = ref.rotmat(rz)
    w, wr = fil.rhs(q).reshape(-1, 3), fil.rhs(qr).reshape(-1, 3)
    assert np.max(np.abs(wr - w @ R.T)) <= 1e-12 * np.max(np.abs(w))


def test_barriers_zero_unless_touching():
    p = FilamentParams(kappa0=3 * np.pi / 4)
    q = geometry.arc(p)
    assert np.all(ref.barrier_forces(p, ref.positions(p, q)) == 0)
    Y = ref.positions(p, q)
    Y[5, 2] = 0.9                                                   # a centre pushed below 1.1 a
    assert ref.barrier_forces(p, Y)[5, 2] > 0


def test_tau_is_the_slowest_bending_mode():
    p = FilamentParams()
    tau = relaxation_time(p)
    fil = Filament(p)
    ev = np.linalg.eigvals(rhs_jacobian(fil, fil.upright())) * tau
    ev = ev[np.argsort(-ev.real)]
    assert ev[0].real == pytest.approx(-1.0, rel=1e-9)
    assert ev[1].real == pytest.approx(-1.0, rel=1e-6)          # the two bending planes are degenerate
    assert np.all(ev.real < 0)


def rightmost(f, beta=1.0):
    fil = Filament(FilamentParams(f=f, beta=beta))
    ev = np.linalg.eigvals(rhs_jacobian(fil, fil.upright())) * relaxation_time(fil.p)
    return ev[np.argmax(ev.real)].real


def test_published_critical_force_of_upright_state():
    """Upright, kappa0 = 0, beta = 1: the rightmost pair crosses at f* ~ 35.3 (the paper, docs/published_values.md, 1%)."""
    a, b = 34.0, 37.0
    ra, rb = rightmost(a), rightmost(b)
    assert ra < 0 < rb
    for _ in range(4):                                           # secant steps on Re lambda(f)
        c = b - rb * (b - a) / (rb - ra)
        a, ra, b, rb = b, rb, c, rightmost(c)
    assert b == pytest.approx(35.3, rel=0.01)


@pytest.mark.parametrize("kw, name", [({"N": 1}, "N"), ({"a": 0.0}, "a"), ({"beta": -1.0}, "beta"),
                                      ({"mobility": "oseen"}, "mobility"), ({"frame": "body"}, "frame"),
                                      ({"dL": 1.0}, "dL")])
def test_bad_parameters_name_the_parameter(kw, name):
    # the model names its parameter (the command line maps it to -fil_<name>: tests/test_cli.py)
    with pytest.raises(ParameterError, match=f"^{name} "):
        FilamentParams(**kw)
