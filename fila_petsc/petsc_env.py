"""Import petsc4py/slepc4py wherever they are: on sys.path, under $PETSC_DIR/$SLEPC_DIR, or in
Debian's layout (/usr/lib/petscdir/..., whose .pth files need PETSC_DIR unless petsc-dev is installed)."""
import ctypes
import ctypes.util
import gc
import glob
import importlib.machinery
import os
import sys


def _add_candidates(env, pattern):
    roots = [os.environ[env]] if os.environ.get(env) else []
    roots += sorted(glob.glob(pattern), reverse=True)
    for root in roots:
        site = os.path.join(root, "lib", "python3", "dist-packages")
        if os.path.isdir(site) and site not in sys.path:
            sys.path.append(site)


def _import_petsc4py():
    try:
        import petsc4py
    except ImportError:
        _add_candidates("PETSC_DIR", "/usr/lib/petscdir/petsc*/*-real")
        import petsc4py
    return petsc4py


def petsc_extension():
    """The path of petsc4py's compiled PETSc module, the one initialize() would load (not loaded here),
    or None without petsc4py."""
    try:
        _import_petsc4py()
        from petsc4py.lib import getPathArchPETSc
    except ImportError:
        return None
    path, arch = getPathArchPETSc()
    name = os.path.join(path, arch, "PETSc" + importlib.machinery.EXTENSION_SUFFIXES[0])
    return name if os.path.isfile(name) else None


def initialize(argv):
    """Initialise petsc4py with argv (the PETSc options) and return the PETSc module: the entry point's
    first step, before any solver exists. The first initialisation decides."""
    petsc4py = _import_petsc4py()
    petsc4py.init(argv)
    from petsc4py import PETSc
    return PETSc


def petsc():
    """The PETSc module; initialised without options if no entry point did (library use: call
    initialize(sys.argv) first to pass options)."""
    PETSc = sys.modules.get("petsc4py.PETSc")
    return PETSc if PETSc is not None else initialize(sys.argv[:1])


def slepc():
    """The SLEPc module, initialised after PETSc (which holds the options)."""
    SLEPc = sys.modules.get("slepc4py.SLEPc")
    if SLEPc is not None:
        return SLEPc
    petsc()
    try:
        import slepc4py
    except ImportError:
        _add_candidates("SLEPC_DIR", "/usr/lib/slepcdir/slepc*/*-real")
        import slepc4py
    slepc4py.init(sys.argv[:1])
    from slepc4py import SLEPc
    return SLEPc


def finalize(world, collect=True):
    """Finalise SLEPc and PETSc on every rank together, in that order, after freeing the run's objects.

    Left to the interpreter's exit, petsc4py's garbage cleanup (a collective duplicate of COMM_WORLD) ran
    on some ranks only when the ranks' work differed (e.g. SLEPc initialised on the ranks that computed
    spectra), and the others waited in MPI_Finalize forever. petsc4py's and slepc4py's own finalizers
    then find the work done. collect=False leaves Python's garbage alone: after a failed write, freeing
    the HDF5 objects of the file abandoned would crash in HDF5 (the process exits without freeing them)."""
    PETSc = petsc()
    if collect:
        gc.collect()
    PETSc.garbage_cleanup(PETSc.COMM_WORLD)
    PETSc.garbage_cleanup(PETSc.COMM_SELF)
    world.Barrier()
    if "slepc4py.SLEPc" in sys.modules:
        sys.modules["slepc4py.SLEPc"]._finalize()
    PETSc._finalize()


def petsc_message(err):
    """The reason of a PETSc error in one line: petsc4py's message is 'error code N' followed by
    PETSc's traceback, whose last line says what went wrong."""
    lines = [ln.split("]", 1)[-1].strip() for ln in str(err).splitlines() if ln.startswith("[")]
    return lines[-1] if lines else str(err)


def unused_options():
    """Names of the options in PETSc's database that nothing has read so far.

    PetscOptionsLeftGet is called through ctypes: petsc4py 3.18 has no wrapper for it, while the C
    function has the same signature from PETSc 3.7 to current releases."""
    PETSc = petsc()
    lib = ctypes.CDLL(_loaded_library("libpetsc"))
    int_t = ctypes.c_int64 if PETSc.IntType().itemsize == 8 else ctypes.c_int32
    n, names, values = int_t(), ctypes.POINTER(ctypes.c_char_p)(), ctypes.POINTER(ctypes.c_char_p)()
    if lib.PetscOptionsLeftGet(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values)):
        raise RuntimeError("PetscOptionsLeftGet failed")
    left = [names[i].decode() for i in range(n.value)]
    lib.PetscOptionsLeftRestore(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values))
    return left


def _loaded_library(stem):
    """The path of the shared library `stem` (e.g. libpetsc) that this process has loaded: from
    /proc/self/maps on Linux, else the linker's search."""
    if os.path.exists("/proc/self/maps"):
        with open("/proc/self/maps") as fh:
            for line in fh:
                path = line.split()[-1]
                if os.path.basename(path).startswith(stem) and ".so" in path:
                    return path
    found = ctypes.util.find_library(stem[3:])
    if not found:
        raise RuntimeError(f"cannot find the loaded {stem} shared library")
    return found
