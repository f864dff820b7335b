"""`fila export xdmf FILE.h5 [FILE2.h5 ...] [-o OUT.xdmf]`: the XDMF 3 sidecar of a trajectory or branch
file, for ParaView and VisIt (the layout: fila_petsc/io/xdmf.py). No PETSc.

A bad input ends with one line on stderr, `fila export: ...`, and status 2; a sidecar that cannot be
written, status 1."""
import sys

from ..io.xdmf import XdmfError, sidecar_paths, write_xdmf
from .checks import output_path
from .options import OptionError

FORMATS = ("xdmf",)
USAGE = ("usage: fila export xdmf FILE.h5 [FILE2.h5 ...] [-o OUT.xdmf]\n"
         "  FILE.h5: a trajectory (fila ivp, sweep point, bisect) or a branch file (fila continue); writes\n"
         "  FILE.xdmf (or -o OUT.xdmf, one FILE only) and its data OUT.xdmf.h5; open the .xdmf in ParaView")


def main(argv):
    if not argv or argv[0] in ("-h", "-help", "--help"):
        print(USAGE)
        return 0
    try:
        files, out = _arguments(argv)
        if out:
            output_path("o", out)
    except OptionError as err:
        print(f"fila export: {err}", file=sys.stderr)
        return 2
    for path in files:
        try:
            xdmf, frames = write_xdmf(path, out)
        except XdmfError as err:
            print(f"fila export: {err}", file=sys.stderr)
            return 2
        except OSError as err:
            print(f"fila export: {err.filename or path}: {err.strerror or err}", file=sys.stderr)
            return 1
        print(f"fila export: wrote {xdmf} ({frames} frames; data in {sidecar_paths(path, out)[1]})")
    return 0


def _arguments(argv):
    """(input files, -o path or None) of `xdmf FILE... [-o OUT]`; bad usage is an OptionError."""
    if argv[0] not in FORMATS:
        raise OptionError(f"unknown format {argv[0]!r}: allowed {' | '.join(FORMATS)} (fila export -help)")
    files, out, rest = [], None, argv[1:]
    while rest:
        arg = rest.pop(0)
        if arg == "-o":
            if not rest:
                raise OptionError("-o needs a file path (OUT.xdmf)")
            out = rest.pop(0)
        elif arg.startswith("-"):
            raise OptionError(f"unknown option {arg}: allowed -o OUT.xdmf")
        else:
            files.append(arg)
    if not files:
        raise OptionError("no input file: fila export xdmf FILE.h5 [-o OUT.xdmf]")
    if out and not out.endswith(".xdmf"):
        raise OptionError(f"-o {out}: expected a file name ending in .xdmf (its data go to OUT.xdmf.h5)")
    if out and len(files) > 1:
        raise OptionError(f"-o {out} with {len(files)} input files: -o names the sidecar of one file")
    return files, out
