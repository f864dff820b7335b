"""Import petsc4py/slepc4py wherever they are: on sys.path, under $PETSC_DIR/$SLEPC_DIR, or in
Debian's layout (/usr/lib/petscdir/..., whose .pth files need PETSC_DIR unless petsc-dev is installed)."""
import glob
import os
import sys


def _add_candidates(env, pattern):
    roots = [os.environ[env]] if os.environ.get(env) else []
    roots += sorted(glob.glob(pattern), reverse=True)
    for root in roots:
        site = os.path.join(root, "lib", "python3", "dist-packages")
        if os.path.isdir(site) and site not in sys.path:
            sys.path.append(site)


def import_petsc(argv=None):
    """Initialise petsc4py with argv (PETSc options; none by default) and return the PETSc module.

    The first call decides: the `fila` command makes it with its options before importing any solver
    module; library users who want command-line options call import_petsc(sys.argv) first."""
    try:
        import petsc4py
    except ImportError:
        _add_candidates("PETSC_DIR", "/usr/lib/petscdir/petsc*/*-real")
        import petsc4py
    petsc4py.init(argv if argv is not None else sys.argv[:1])
    from petsc4py import PETSc
    return PETSc


def import_slepc():
    try:
        import slepc4py
    except ImportError:
        _add_candidates("SLEPC_DIR", "/usr/lib/slepcdir/slepc*/*-real")
        import slepc4py
    slepc4py.init(sys.argv[:1])    # PETSc is initialised first, with the options (import_petsc)
    from slepc4py import SLEPc
    return SLEPc
