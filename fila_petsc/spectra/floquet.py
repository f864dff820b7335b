"""Floquet multipliers of a periodic orbit: eigenvalues of the monodromy matrix D Phi_T(x0).

The monodromy is the PeriodicProblem's operator (tangent-linear products, or central differences in the
chart at x0). SLEPc Krylov-Schur returns the largest |mu| (prefix eps_ as for steady spectra); the
dense path builds every column (spread over MPI ranks) for LAPACK. Exponents are log(mu)/T in 1/tau.
One multiplier is 1 (the flow direction); the isotropic case has a second for orbits that are not
rotating waves (the problem's symmetry_directions)."""
import time

import numpy as np

from ..petsc_env import petsc
from ..problems.periodic import FourierBlock, OffPlaneBlock
from ..solvers.eigen import eigensolve
from ..solvers.newton import SolveFailure, make_shell
from .dense import dense_jacobian, sorted_eig


class NotResolved(SolveFailure):
    """Multipliers that the difference products cannot resolve."""


def multipliers(problem, point, h=1e-4, nev=6, method="slepc", prefix="", comm=None, column_comm=None, strict=True):
    """Floquet multipliers of the orbit `point` (a Point, with its stations for multiple shooting),
    sorted by decreasing |mu|, their vectors, and timing info. SLEPc stops at the accuracy rule's
    absolute residual: the products carry finite-difference noise of ~ inner_tol / h + h^2.
    Multiple shooting: info["resolved"] says whether every multiplier's ring of roots agreed; if not,
    NotResolved is raised (strict) or the agreeing ones are returned."""
    fil = problem.filament(point.lam)
    maps0 = problem.maps
    t0 = time.perf_counter()
    M, n = problem.segments, problem.monodromy_dimension(fil)
    if method == "slepc":
        ctx = problem.monodromy_operator(fil, point, h)
        op = make_shell(ctx, M * n, comm or petsc().COMM_SELF)
        # multiple shooting: a ring of M roots per multiplier, and two rings more than asked, so that the
        # rings of the multipliers reported are whole
        want = nev if M == 1 else M * (nev + 2)
        lam, W, info = eigensolve(op, want, "magnitude", tol=problem.accuracy.floquet_eigen_tol, prefix=prefix)
        op.destroy()
        failed_tangent(ctx.blocks if M > 1 else [ctx])
        if M > 1:
            info["segment_growth"] = ctx.largest_growth
            mu, V = roots_to_multipliers(lam, W, M, n)
            info["resolved"] = len(mu) >= min(nev, n - 2)
            if strict and not info["resolved"]:
                raise NotResolved(f"the segment monodromies are not linear: a perturbation grows by up to "
                                  f"{ctx.largest_growth:.3g} over one segment, to {ctx.largest_growth * h:.2g} rad "
                                  f"from the difference step {h:g}, and the multipliers' rings of roots disagree "
                                  f"(a smaller difference step or more segments)")
        else:
            mu, V = lam, W
    else:
        eye = np.eye(n)
        contexts = problem.segment_monodromies(fil, point, h)
        blocks = [dense_jacobian(lambda j, c=c: c.apply(eye[j]), n, column_comm) for c in contexts]
        failed_tangent(contexts)
        mu, V = product_eigenvalues(blocks)
        info = {}
    info.update(method=method, wall_s=time.perf_counter() - t0, time_maps=problem.maps - maps0)
    return mu, V, info


def split_multipliers(in_plane, model, point, nev=6, **solve):
    """Multipliers of a planar orbit of the 3D model from its two blocks: `in_plane`, the planar model's
    problem, and the off-plane block of `model`, the 3D problem (problems.periodic.OffPlaneBlock); the
    nev largest in |mu| of both, their vectors in the 3D chart, and info with each block's own."""
    off_plane = OffPlaneBlock(model)
    mu_in, V_in, info_in = multipliers(in_plane, point, nev=nev, **solve)
    mu_off, V_off, info_off = multipliers(off_plane, point, nev=nev, **solve)
    mu_in, V_in, mu_off, V_off = mu_in[:nev], V_in[:, :nev], mu_off[:nev], V_off[:, :nev]
    fil = off_plane.filament(point.lam)
    vectors = np.zeros((fil.ndof, len(mu_in) + len(mu_off)), dtype=complex)
    vectors[1::3, :len(mu_in)] = V_in                                    # rotations about y
    vectors[off_plane.components(fil), len(mu_in):] = V_off
    values = np.concatenate([mu_in, mu_off])
    order = np.lexsort((-values.imag, -np.abs(values)))[:nev]
    blocks = np.array(["in_plane"] * len(mu_in) + ["off_plane"] * len(mu_off))
    info = {"method": info_in["method"], "wall_s": info_in["wall_s"] + info_off["wall_s"],
            "time_maps": info_in["time_maps"] + info_off["time_maps"], "in_plane": mu_in, "off_plane": mu_off,
            "blocks": blocks[order], "resolved": info_in.get("resolved", True) and info_off.get("resolved", True)}
    return values[order], vectors[:, order], info


PURE_BLOCK = 1e-8     # a vector's share outside its block, at most: round-off in the products


def symmetry_blocks(vectors, three_d):
    """The symmetry block of each multiplier told by its vector (columns of `vectors`, the model's chart):
    in the 3D model, "in_plane" where it rotates about y only (a planar orbit's in-plane perturbations),
    "off_plane" where it has no such part, and "whole" for all of them once any vector is neither (an
    orbit that is not planar couples them); the planar model's are all "in_plane"."""
    V = np.asarray(vectors)
    if not three_d:
        return np.array(["in_plane"] * V.shape[1])
    total = np.maximum(np.sum(np.abs(V) ** 2, axis=0), 1e-300)
    share = np.sum(np.abs(V[1::3]) ** 2, axis=0) / total
    blocks = np.where(share >= 1 - PURE_BLOCK, "in_plane", np.where(share <= PURE_BLOCK, "off_plane", "whole"))
    return np.array(["whole"] * V.shape[1]) if np.any(blocks == "whole") else blocks


def failed_tangent(contexts):
    """Raise NotResolved with the reason where a tangent-linear product failed (it gave NaN)."""
    for c in contexts:
        if getattr(c, "failure", None):
            raise NotResolved(f"a monodromy product failed: {c.failure}")


def product_eigenvalues(blocks):
    """Eigenvalues (sorted by decreasing |mu|) and vectors of the product A_{M-1} ... A_0 without forming
    it: the block-cyclic matrix C with blocks A_j below the diagonal (A_{M-1} in the corner) has the
    eigenvalues lambda with lambda^M = mu, each mu M times, and eigenvectors whose first block is the
    product's eigenvector. LAPACK on C keeps the small multipliers that a formed product of huge and
    tiny factors would lose (a lifted form of the periodic Schur decomposition)."""
    M, n = len(blocks), blocks[0].shape[0]
    if M == 1:
        return sorted_eig(blocks[0], key="abs")
    C = np.zeros((M * n, M * n))
    for j, A in enumerate(blocks):
        k = (j + 1) % M
        C[k * n:(k + 1) * n, j * n:(j + 1) * n] = A
    lam, W = np.linalg.eig(C)
    return roots_to_multipliers(lam, W, M, n)


def roots_to_multipliers(lam, W, M, n):
    """Multipliers mu = lambda^M from eigenpairs of the block-cyclic operator, one per ring of M roots
    (the M members nearest each other in mu), with the first blocks of the eigenvectors as the
    multipliers' vectors; sorted by decreasing |mu|. A ring whose members disagree by more than half of
    |mu| ends the list: that is no ring of one multiplier but roots of several, from an eigensolve whose
    products left the linear range or stopped inside a ring (noise leaves a ring's members ~1e-5 apart,
    and close multipliers, near a bifurcation, may share members harmlessly)."""
    mu = np.asarray(lam) ** M
    order = list(np.argsort(-np.abs(mu)))
    values, vectors = [], []
    while len(order) >= M:
        i = order.pop(0)
        near = sorted(order, key=lambda k: abs(mu[k] - mu[i]))[:M - 1]
        if any(abs(mu[k] - mu[i]) > 0.5 * max(abs(mu[i]), 1e-300) for k in near):
            break
        order = [k for k in order if k not in near]
        values.append(mu[i])
        v = W[:n, i]
        vectors.append(v / np.linalg.norm(v))
    values, vectors = np.array(values, dtype=complex), np.array(vectors).T.reshape(n, len(values))
    order = np.lexsort((-values.imag, -np.abs(values)))
    return values[order], vectors[:, order]


def exponents(mu, T):
    """log(mu)/T (1/tau), principal branch."""
    return np.log(np.asarray(mu, dtype=complex)) / T


TRIVIAL_ALIGNMENT = 0.9     # |cos| between a symmetry direction and its multiplier's vector, at least


def trivial_indices(mu, vectors, directions):
    """Indices of the multipliers that symmetry pins to 1, told by their vectors: for each symmetry
    direction (unit vectors in the chart at the orbit's point: problems' symmetry_directions), the
    multiplier whose vector is most nearly parallel to it (|cos| >= TRIVIAL_ALIGNMENT; else the one
    nearest 1 left), each once. Not by |mu - 1| alone: a fixed-step map's time-shift multiplier is
    1 + O(dt^2), and near a bifurcation the critical multiplier can be nearer 1 than it (in-plane beating
    at (0, 1.2, 45.84), 100 steps: 0.99926 against 1.0003), which then hid the crossing."""
    mu, V = np.asarray(mu), np.asarray(vectors)
    norms = np.linalg.norm(V, axis=0)
    out = []
    for d in directions:
        free = [k for k in range(len(mu)) if k not in out]
        if not free:
            break
        cos = np.abs(np.asarray(d) @ V[:, free]) / np.where(norms[free] > 0, norms[free], 1.0)
        best = int(np.argmax(cos))
        out.append(free[best] if cos[best] >= TRIVIAL_ALIGNMENT else free[int(np.argmin(np.abs(mu[free] - 1)))])
    return sorted(out)


def split_trivial(mu, count, trivial=None):
    """(trivial, non-trivial) multipliers: those at the indices `trivial` (trivial_indices), or without
    them (files written before the vectors told) the `count` nearest 1."""
    mu = np.asarray(mu)
    if trivial is None:
        trivial = np.argsort(np.abs(mu - 1))[:count]
    mask = np.zeros(len(mu), dtype=bool)
    mask[np.asarray(trivial, dtype=int)] = True
    return mu[mask], mu[~mask]


def wave_multipliers(problem, point, nev=6, **solve):
    """Multipliers of a wave orbit (a PeriodicProblem with symmetry "wave") from the blocks of its
    monodromy (problems.periodic.FourierBlock): each block's nev, as the orbit's (WaveShift.multiplier),
    with their vectors over every filament and each one's block; the nev largest in |mu| of all, their
    vectors, and info with each one's block ("blocks": the block numbers p as strings, the labels a
    spectrum's blocks carry), every block's multipliers ("block_multipliers": {p: [mu, ...]}) and the
    summed cost."""
    wave, fil = problem.wave, problem.filament(point.lam)
    c, n = wave.blocks, wave.parts * fil.p.ndof
    values, vectors, labels, info = [], [], [], {"wall_s": 0.0, "time_maps": 0.0, "block_multipliers": {}}
    for p in range(c // 2 + 1):
        block = FourierBlock(problem, p)
        mu_h, W, binfo = multipliers(block, point, nev=nev if block.real else 2 * nev, **solve)
        for key in ("wall_s", "time_maps"):
            info[key] += binfo[key]
        info["method"] = binfo["method"]
        for z, w in zip(mu_h, W.T):
            if block.real:
                q, v = p, w
            else:           # (a, b) of v = a + i b in block p, or of its conjugate in block c - p
                up, down = w[:n] + 1j * w[n:], w[:n] - 1j * w[n:]
                q, v = (p, up) if np.linalg.norm(up) >= np.linalg.norm(down) else (c - p, down)
            phase = np.exp(2j * np.pi * q * np.arange(c) / c)
            values.append(wave.multiplier(z, q))
            vectors.append(np.concatenate([v * e for e in phase]))
            labels.append(q)
            info["block_multipliers"].setdefault(q, []).append(values[-1])
    order = np.lexsort((-np.imag(values), -np.abs(values)))[:nev]
    info["blocks"] = np.array([str(labels[k]) for k in order])
    return np.asarray(values)[order], np.array(vectors).T[:, order], info
