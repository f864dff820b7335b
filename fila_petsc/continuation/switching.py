"""The start of a branch born at a bifurcation of another: a Hopf point's orbit, or the other branch at
a branch point, each with the first step's tangent, and for a Hopf orbit the phase vector that replaces
the vanishing flow."""
import numpy as np

from ..problems.point import Point
from .arclength import Start


class BranchSwitchError(ValueError):
    """No branch to switch to at this special point."""


def hopf_orbit(problem, special, rotating=False):
    """The periodic branch at a Hopf point starts at the steady state itself, a trivial orbit of period
    2 pi / omega, and leaves it along the critical mode u: the first step's tangent is the mode's
    amplitude, Re(u e^(i omega t_j)) at each station t_j = j T / M (Re(u) for single shooting), and its
    phase condition the mode's time derivative (F vanishes there). u = v for a standing wave; for the
    degenerate pairs of the isotropic case, u = v - i R v, R the rotation by 90 degrees about z that maps
    one pair onto the other, gives the rotating wave (whirling)."""
    k = int(np.argmin(np.abs(special["eigenvalues"].real)))
    omega = special["eigenvalues"][k].imag          # signed: the stored vector is this eigenvalue's
    vec = special["vector"] / np.linalg.norm(special["vector"])
    u = vec
    if rotating:
        if problem.params.planar:
            raise BranchSwitchError("a rotating wave needs the 3D model")
        r = vec.reshape(-1, 3)
        turned = np.stack([-r[:, 1], r[:, 0], r[:, 2]], 1).ravel()      # R_z(90 degrees) per segment
        u = vec - 1j * turned
    direction, phase = u.real, u.imag
    M = problem.segments
    if M > 1:
        direction = np.concatenate([(u * np.exp(2j * np.pi * np.sign(omega) * j / M)).real for j in range(M)])
    T = 2 * np.pi / abs(omega)
    stations = np.array([special["q"]] * M) if M > 1 else None     # the trivial orbit: the state itself
    point = Point(special["q"], T, float(special["lam"]), stations=stations)
    tangent = np.append(direction / np.linalg.norm(direction), [0.0, 0.0])
    return Start(point, tangent=tangent, phase_vector=phase / np.linalg.norm(phase),
                 bracket=(float(special["lam"]),) * 2)


def branch_switch(branch, special, side=1):
    """The new branch at a branch point leaves the old one along the critical (null) vector of the
    eigenvalue through 0 (steady) or multiplier through +1 (periodic): the first step's tangent is
    +-Re(v) in the state, with the period and the parameter held, so that the arclength row keeps the
    corrector off the old branch. At a symmetry breaking of a mirror orbit the critical vector is that of
    S Phi_{T/2} through -1, computed on the mirror problem: on the full-period map it is a second
    multiplier at +1 beside the time shift's, and the two vectors mix."""
    periodic = branch.problem.kind == "periodic"
    T = None if np.isnan(special["T"]) else float(special["T"])
    lam = float(special.get("lam_state", special["lam"]))           # files before lam_state: the bracket midpoint
    point = Point(special["q"], T, lam)
    if periodic and special["type"] == "symmetry breaking":
        mirror = type(branch)(branch.problem.with_(symmetry="mirror"), branch.nev, branch.fd_step)
        vec = null_direction(mirror, point, target=-1.0)
    else:
        vec = null_direction(branch, point) if periodic else np.real(special["vector"])
    vec = side * vec / np.linalg.norm(vec)
    extra = [0.0, 0.0] if periodic else [0.0]
    return Start(Point(special["q"], T, lam), tangent=np.append(vec, extra),
                 bracket=tuple(sorted(float(x) for x in special["lam_bracket"])))


def null_direction(branch, point, near=0.2, target=1.0):
    """The critical Floquet vector at a branch point of orbits: the real multiplier nearest `target` (1;
    -1 for a mirror orbit's symmetry breaking) whose vector does not lie along a symmetry direction (time
    shift, rotation), whose multipliers are 1 too; recomputed, since a stored vector may be a symmetry's.
    `near`: the bracket of a located branch point can be wide, and its stored state that far from the
    crossing."""
    pb = branch.problem
    mu, V = branch.spectrum(point, max(branch.nev, 8))
    trivial = pb.symmetry_directions(pb.filament(point.lam), point.q)
    for k in np.argsort(np.abs(mu - target)):
        if abs(mu[k] - target) > near:
            break
        if abs(mu[k].imag) > 1e-6 * abs(mu[k]):
            continue
        x = np.real(V[:, k]) if abs(np.real(V[:, k])).max() > abs(np.imag(V[:, k])).max() else np.imag(V[:, k])
        x = x / np.linalg.norm(x)
        if max(abs(d @ x) for d in trivial) <= 0.9:
            return x
    raise BranchSwitchError(f"every real multiplier within {near} of {target:+g} at this branch point belongs to a "
                            "symmetry (time shift, rotation about z): a drift along the symmetry, whose new state "
                            "is not periodic in the lab frame, so there is no periodic branch to switch to")
