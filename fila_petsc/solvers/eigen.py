"""SLEPc Krylov-Schur on shell operators: rightmost eigenvalues of a Jacobian, largest multipliers.

The operator is a MatPython shell (only products are available). Transforms, selected by `transform`:
- "sinvert": shift-and-invert about the target sigma (-eps_target, 1/tau), the
  inner solves by GMRES on the shell (st matmode shell), eigenvalues selected by real part closest to
  sigma, i.e. the rightmost when sigma lies to the right of the spectrum. The Jacobian is stiff
  (eigenvalues from -1 to -1e5 per tau at N = 20), so plain Krylov converges slowly to its right end.
- "plain": Krylov-Schur on the operator itself, largest real part (steady) or magnitude (Floquet).
Every SLEPc/PETSc knob stays available under the EPS prefix (-eps_nev, -eps_tol, -st_ksp_rtol, ...
for the empty prefix, the one eigensolver of a command).
"""
import time

import numpy as np

from ..petsc_env import petsc, slepc


def eigensolve(mat, nev, which, *, tol, prefix, transform="plain", target=10.0, comm=None):
    """Eigenpairs of the shell `mat`. Returns (values (complex), vectors (n, k) complex, info).

    Convergence is judged relative to |lambda| for "real" (spectra) and to the operator norm for
    "magnitude" absolutely (multipliers: most are ~0 for this stiff flow, the largest is 1)."""
    PETSc, SLEPc = petsc(), slepc()
    comm = comm or PETSc.COMM_SELF
    eps = SLEPc.EPS().create(comm=comm)
    if prefix:
        eps.setOptionsPrefix(prefix)
    eps.setOperators(mat)
    eps.setProblemType(SLEPc.EPS.ProblemType.NHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    n = mat.getSize()[0]
    # multipliers: a small basis suffices (the stiff flow leaves few of them away from 0)
    ncv = min(n, 2 * nev) if which == "magnitude" else PETSc.DECIDE
    eps.setDimensions(nev=min(nev, n - 2), ncv=ncv)
    eps.setTolerances(tol=tol, max_it=5000)
    if which == "magnitude":
        eps.setConvergenceTest(SLEPc.EPS.Conv.ABS)
    if transform == "sinvert":
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setMatMode(SLEPc.ST.MatMode.SHELL)
        ksp = st.getKSP()
        ksp.setType(PETSc.KSP.Type.GMRES)
        ksp.setGMRESRestart(min(n, 200))
        ksp.getPC().setType(PETSc.PC.Type.NONE)
        ksp.setTolerances(rtol=1e-13, max_it=20 * n)
        eps.setTarget(target)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_REAL)
    else:
        eps.setWhichEigenpairs({"real": SLEPc.EPS.Which.LARGEST_REAL,
                                "magnitude": SLEPc.EPS.Which.LARGEST_MAGNITUDE}[which])
    eps.setFromOptions()
    t0 = time.perf_counter()
    eps.solve()
    wall = time.perf_counter() - t0
    nconv = eps.getConverged()
    vr, vi = mat.createVecs()
    values, vectors, errors = [], [], []
    for i in range(nconv):
        lam = eps.getEigenpair(i, vr, vi)
        values.append(complex(lam))
        vectors.append(vr.array + 1j * vi.array)
        errors.append(eps.getErrorEstimate(i))      # computeError would cost an operator product
    its = eps.getIterationNumber()
    info = {"converged": nconv, "requested": nev, "iterations": its, "wall_s": wall,
            "transform": transform, "errors": errors}
    eps.destroy()
    if not values:
        return np.array([]), np.zeros((n, 0)), info
    values = np.array(values)
    vectors = np.array(vectors).T
    key = -values.real if which == "real" else -np.abs(values)
    order = np.lexsort((-values.imag, key))
    return values[order], vectors[:, order], info
