#!/usr/bin/env bash
# Make a Python environment for fila_petsc and install the package into it (idempotent). The last line
# on stdout is the environment's python; everything else goes to stderr.
#
# Where PETSc/SLEPc/MPI come from (the route), in this order:
#   FILA_PYTHON=/path/python  an existing installation (e.g. a cluster module's python with petsc4py...)
#   (nothing set)             /usr/bin/python3 if it already imports the stack, else Debian's packages
#                             (apt-get), else a pip build from source
#   FILA_INSTALL=apt          Debian's packages (PETSc/SLEPc 3.18 on Debian 12)
#   FILA_INSTALL=pip          a pip build from source of pinned versions, in a venv that sees no system
#                             site-packages. Prerequisites are checked first and installed with apt-get
#                             where it is available (FILA_APT=0: never; then the missing packages are
#                             named). Pins, overridable: FILA_PETSC_VERSION, FILA_PETSC4PY_VERSION,
#                             FILA_SLEPC_VERSION, FILA_SLEPC4PY_VERSION, FILA_PIP_PACKAGES (the rest);
#                             FILA_PIP_BASE: the python that makes the venv (default /usr/bin/python3);
#                             PETSC_CONFIGURE_OPTIONS (default --with-fc=0 --with-debugging=0).
# The environment is $FILA_VENV (default .venv). An existing one is reused when nothing is asked or when
# it was made by the route asked (and, for pip, imports the pinned versions); otherwise it is rebuilt,
# and bootstrap says why. FILA_LINK=DIR also links DIR/fila to the environment's fila (e.g. ~/.local/bin).
# Making the environment also installs ffmpeg (MP4 animations) with apt-get where allowed (FILA_APT=0:
# never); without it, animations are GIF.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${FILA_VENV:-$root/.venv}
say() { echo "bootstrap: $*" >&2; }
die() { echo "bootstrap: error: $*" >&2; exit 1; }

# The pip route's pins: versions that build here and pass the test suite (docs/install.md).
petsc_version=${FILA_PETSC_VERSION:-3.26.1}
petsc4py_version=${FILA_PETSC4PY_VERSION:-$petsc_version}
slepc_version=${FILA_SLEPC_VERSION:-3.26.1}
slepc4py_version=${FILA_SLEPC4PY_VERSION:-$slepc_version}
pip_build_tools=${FILA_PIP_BUILD_TOOLS:-setuptools==80.9.0 wheel==0.45.1 Cython==3.2.2 numpy==1.26.4}
pip_packages=${FILA_PIP_PACKAGES:-mpi4py==4.1.1 h5py==3.15.1 scipy==1.16.3 matplotlib==3.10.7 pytest==8.4.2}

debian_packages="python3-petsc4py python3-slepc4py python3-mpi4py python3-h5py python3-numpy python3-scipy
  python3-matplotlib python3-pytest python3-dev python3-venv python3-setuptools python3-wheel python3-pip
  gcc openmpi-bin"
stack_ok() { "$1" -c 'import petsc4py, slepc4py, mpi4py, h5py, numpy' >/dev/null 2>&1; }
# Debian's petsc4py/slepc4py .pth files look under $PETSC_DIR/$SLEPC_DIR when petsc-dev is absent: only
# for the routes that use Debian's (or the caller's) PETSc, never for the pip build.
debian_petsc_dirs() {
  local d
  for d in /usr/lib/petscdir/petsc*/x86_64-linux-gnu-real; do
    if [ -d "$d" ] && [ -z "${PETSC_DIR:-}" ]; then export PETSC_DIR=$d; fi
  done
  for d in /usr/lib/slepcdir/slepc*/x86_64-linux-gnu-real; do
    if [ -d "$d" ] && [ -z "${SLEPC_DIR:-}" ]; then export SLEPC_DIR=$d; fi
  done
}
can_apt() {
  [ "${FILA_APT:-1}" != 0 ] && command -v apt-get >/dev/null 2>&1 \
    && { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null 2>&1; }
}
apt_install() {   # quiet unless it fails
  local sudo="" out
  [ "$(id -u)" = 0 ] || sudo=sudo
  out=$(mktemp)
  if ! { $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@"; } > "$out" 2>&1; then
    tail -n 20 "$out" >&2; rm -f "$out"; return 1
  fi
  rm -f "$out"
}

# `fila plot animation` writes MP4 through ffmpeg, else a GIF: ffmpeg is installed with apt-get when the
# environment is made (any route) where that is allowed, and its absence is never fatal. Non-root only
# with passwordless sudo: an optional package must not stop an unattended set-up at a password prompt.
ffmpeg_for_animations() {
  local why
  if command -v ffmpeg >/dev/null 2>&1; then return; fi
  if [ "${FILA_APT:-1}" = 0 ]; then
    why="FILA_APT=0: not installed"
  elif ! command -v apt-get >/dev/null 2>&1; then
    why="no apt-get here"
  elif [ "$(id -u)" != 0 ] && ! sudo -n true 2>/dev/null; then
    why="neither root nor passwordless sudo"
  else
    say "installing ffmpeg with apt-get (MP4 animations)"
    if apt_install ffmpeg && command -v ffmpeg >/dev/null 2>&1; then
      say "ffmpeg $(ffmpeg -version | awk 'NR == 1 {print $3}') installed"; return
    fi
    why="apt-get install ffmpeg failed (above)"
  fi
  say "no ffmpeg ($why): fila plot animation writes GIF instead of MP4; apt-get install ffmpeg for MP4"
}

# ---- which route is asked, and which made the existing environment ----
if [ -n "${FILA_PYTHON:-}" ] && [ -n "${FILA_INSTALL:-}" ]; then
  die "FILA_PYTHON and FILA_INSTALL are both set: set one"
fi
case "${FILA_INSTALL:-}" in
  "") want=""; [ -z "${FILA_PYTHON:-}" ] || want="python $FILA_PYTHON" ;;
  apt) want="apt" ;;
  pip) want="pip petsc $petsc_version petsc4py $petsc4py_version slepc $slepc_version slepc4py $slepc4py_version" ;;
  *) die "FILA_INSTALL=$FILA_INSTALL: the routes are apt and pip" ;;
esac
have=""
if [ -e "$venv" ] && [ ! -f "$venv/pyvenv.cfg" ] && { [ ! -d "$venv" ] || [ -n "$(ls -A "$venv")" ]; }; then
  die "$venv exists and is not a virtual environment: move it away or set FILA_VENV to another path"
elif [ -f "$venv/.fila_route" ]; then
  have=$(cat "$venv/.fila_route")
elif [ -f "$venv/.fila_source" ]; then                   # made by an earlier bootstrap.sh
  case "$(cat "$venv/.fila_source")" in
    "Debian packages"*) have="apt" ;;
    "existing system packages"*) have="system" ;;
    "existing installation ("*) have="python $(sed 's/^existing installation (\(.*\))$/\1/' "$venv/.fila_source")" ;;
    *) have="pip (versions not recorded)" ;;
  esac
elif [ -f "$venv/pyvenv.cfg" ]; then
  have="unknown (no record: an unfinished bootstrap or made by hand)"
fi

# A pip environment is what it claims only if it imports the pinned versions from itself, with no
# system site-packages and no other PETSc/SLEPc library loaded. Prints the versions; the reason last.
# verify_pip [ROUTE]: the versions that ROUTE (default: the asked one) names.
verify_pip() {
  local r=${1:-$want}
  set -- $r
  "$venv/bin/python" - "$3" "$5" "$7" "$9" <<'EOF'
import os, sys
want = dict(zip(("PETSc", "petsc4py", "SLEPc", "slepc4py"), sys.argv[1:5]))
prefix = os.path.realpath(sys.prefix) + os.sep
cfg = open(os.path.join(sys.prefix, "pyvenv.cfg")).read().replace(" ", "").lower()
if "include-system-site-packages=true" in cfg:
    sys.exit("%s sees the system site-packages (it could import another PETSc)" % sys.prefix)
try:
    import petsc4py, slepc4py, mpi4py, h5py, numpy
    petsc4py.init([])
    from petsc4py import PETSc
    slepc4py.init([])
    from slepc4py import SLEPc
except Exception as err:
    sys.exit("%s cannot import the PETSc stack: %s: %s" % (sys.prefix, type(err).__name__, err))
got = {"PETSc": "%d.%d.%d" % PETSc.Sys.getVersion(), "petsc4py": petsc4py.__version__,
       "SLEPc": "%d.%d.%d" % SLEPc.Sys.getVersion(), "slepc4py": slepc4py.__version__}
print("PETSc %(PETSc)s, petsc4py %(petsc4py)s, SLEPc %(SLEPc)s, slepc4py %(slepc4py)s" % got
      + ", mpi4py %s, h5py %s, NumPy %s" % (mpi4py.__version__, h5py.__version__, numpy.__version__),
      file=sys.stderr)
problems = ["%s is %s, not %s" % (k, got[k], want[k]) for k in want if got[k] != want[k]]
for mod in (petsc4py, slepc4py, mpi4py, h5py, numpy):
    if not os.path.realpath(mod.__file__).startswith(prefix):
        problems.append("%s is imported from %s, outside %s" % (mod.__name__, mod.__file__, sys.prefix))
with open("/proc/self/maps") as maps:
    libs = {ln.split()[-1] for ln in maps if "/libpetsc" in ln or "/libslepc" in ln}
problems += ["%s is loaded from outside %s" % (lib, sys.prefix)
             for lib in sorted(libs) if not os.path.realpath(lib).startswith(prefix)]
if problems:
    sys.exit("; ".join(problems))
EOF
}

# Nothing asked: keep the route that made the environment if it names its installation (a pip build or
# FILA_PYTHON), so that a later scripts/run-tests.sh never swaps it for another PETSc.
if [ -z "$want" ] && [ -f "$venv/.fila_stamp" ]; then
  case "$have" in "pip petsc "*|"python "*) want=$have ;; esac
fi
core_ok() { "$venv/bin/python" -c 'import fila_petsc._core' 2>/dev/null && [ "$venv/.fila_stamp" -nt "$root/fila_petsc/_core.c" ]; }
if [ -x "$venv/bin/python" ] && [ -f "$venv/.fila_stamp" ] && { [ -z "$want" ] || [ "$want" = "$have" ]; }; then
  case "$have" in
    pip*) if verify_pip "$have" 2>/dev/null && core_ok; then say "reusing $venv ($(cat "$venv/.fila_source"))"; echo "$venv/bin/python"; exit 0; fi ;;
    *) debian_petsc_dirs
       if stack_ok "$venv/bin/python" && core_ok; then say "reusing $venv ($(cat "$venv/.fila_source"))"; echo "$venv/bin/python"; exit 0; fi ;;
  esac
fi
if [ -n "$have" ] && [ ! -f "$venv/.fila_stamp" ]; then
  say "rebuilding $venv: its set-up by route '$have' did not finish"
elif [ -n "$have" ] && [ -n "$want" ] && [ "$want" != "$have" ]; then
  say "rebuilding $venv: it was made by route '$have', and '$want' is asked"
fi

# ---- the pip route ----
pip_route() {
  local base=${FILA_PIP_BASE:-}
  if [ -z "$base" ]; then
    if [ -x /usr/bin/python3 ]; then base=/usr/bin/python3; else base=$(command -v python3 || true); fi
  fi
  if [ -z "$base" ]; then die "no python3 to make the environment with: set FILA_PIP_BASE"; fi
  if [ ! -x "$base" ]; then die "FILA_PIP_BASE=$base is not an executable python"; fi
  check_prerequisites "$base"
  # Another installation's PETSc/SLEPc (Debian's /usr/lib/petscdir/..., a module's) must not reach the build.
  unset PETSC_DIR PETSC_ARCH SLEPC_DIR
  export PETSC_CONFIGURE_OPTIONS=${PETSC_CONFIGURE_OPTIONS:---with-fc=0 --with-debugging=0}
  if [ "$want" = "$have" ] && [ -x "$venv/bin/python" ] && verify_pip 2>/dev/null; then
    say "keeping the PETSc/SLEPc build in $venv"
    return
  fi
  say "making $venv from $base (no system site-packages)"
  "$base" -m venv --clear "$venv" || die "$base -m venv failed"
  echo "$want" > "$venv/.fila_route"
  log=$venv/bootstrap-pip.log
  : > "$log"
  say "building from source with pip: PETSc $petsc_version, petsc4py $petsc4py_version, SLEPc $slepc_version," \
      "slepc4py $slepc4py_version (measured: 25 min of CPU, 75 min on 2 cores shared with other jobs; PETSC_CONFIGURE_OPTIONS=$PETSC_CONFIGURE_OPTIONS; log: $log)"
  local pip="$venv/bin/python -m pip --no-input --no-cache-dir"
  # numpy is fixed from here on: petsc4py is built against it, and nothing may replace it.
  pip_step "the build tools ($pip_build_tools)" $pip install $pip_build_tools
  "$venv/bin/python" -c 'import numpy; print("numpy==" + numpy.__version__)' > "$venv/constraints.txt"
  local nbi="--no-build-isolation -c $venv/constraints.txt"
  pip_step "PETSc $petsc_version (the longest step)" $pip install $nbi "petsc==$petsc_version"
  pip_step "petsc4py $petsc4py_version" $pip install $nbi "petsc4py==$petsc4py_version"
  pip_step "SLEPc $slepc_version" $pip install $nbi "slepc==$slepc_version"
  pip_step "slepc4py $slepc4py_version" $pip install $nbi "slepc4py==$slepc4py_version"
  pip_step "$pip_packages" $pip install $nbi $pip_packages
  verify_pip || die "the pip build does not import what it installed (see above); $venv is not usable"
}
# pip_step WHAT COMMAND...: run it into the log; on failure, the log's end and the cause on the last line.
pip_step() {
  local what=$1 t0=$SECONDS; shift
  say "installing $what"
  echo "+ $*" >> "$log"
  if ! "$@" >> "$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "installing $what failed after $((SECONDS - t0)) s: $(cause_of "$log") (whole log: $log)"
  fi
  say "  done in $((SECONDS - t0)) s"
}
# The first line that says why: PETSc's configure box, a compiler's or a tool's error, else the last line.
cause_of() {
  local c
  c=$(awk '/UNABLE to CONFIGURE/ {f = 1; next} f && /^[[:space:]]*-----/ {g = 1; next} g && NF {print; exit}' "$1" || true)
  [ -n "$c" ] || c=$(grep -E '(fatal error|[Ee]rror:|No such file|not found)' "$1" \
                      | grep -v -E 'subprocess-exited-with-error|^ *(note|hint):' | head -n 1 || true)
  [ -n "$c" ] || c=$(grep -v '^[[:space:]]*$' "$1" | tail -n 1 || true)
  echo "$c" | sed 's/^[[:space:]]*//' | cut -c 1-300
}

# What a pip build needs on the machine: each check with the Debian package that provides it.
check_prerequisites() {
  local base=$1 tmp missing=() what=() i
  tmp=$(mktemp -d)
  printf 'int main(void) { return 0; }\n' > "$tmp/c.c"
  printf '#include <mpi.h>\nint main(int c, char **v) { MPI_Init(&c, &v); MPI_Finalize(); return 0; }\n' > "$tmp/mpi.c"
  printf 'void dgesv_(int *, int *, double *, int *, int *, double *, int *, int *);\nvoid dgemm_(void);\n'\
'int main(void) { int n = 1, o = 0; double a = 2, b = 4; dgesv_(&n, &n, &a, &n, &o, &b, &n, &o); return 0; }\n' > "$tmp/la.c"
  local checks=(
    "gcc|a C compiler (cc)|cc $tmp/c.c -o $tmp/c"
    "make|make|make --version"
    "libopenmpi-dev|an MPI compiler wrapper and headers (mpicc, mpi.h)|mpicc $tmp/mpi.c -o $tmp/mpi"
    "openmpi-bin|mpiexec|command -v mpiexec"
    "libopenblas-dev|BLAS/LAPACK development files (-llapack -lblas)|cc $tmp/la.c -o $tmp/la -llapack -lblas"
    "patchelf|patchelf|patchelf --version"
    "python3-venv|venv with pip for $base|$base -m venv $tmp/venv"
    "python3-dev|Python headers for $base (Python.h)|$base -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()[\"include\"], \"Python.h\")))'"
  )
  run_checks() {
    missing=(); what=()
    for i in "${checks[@]}"; do
      if ! bash -c "${i##*|}" >/dev/null 2>&1; then
        missing+=("${i%%|*}"); i=${i#*|}; what+=("${i%%|*}")
      fi
    done
  }
  run_checks
  if [ ${#missing[@]} -gt 0 ] && can_apt; then
    say "installing the pip build's prerequisites with apt-get: ${missing[*]}"
    apt_install "${missing[@]}" || die "apt-get install ${missing[*]} failed"
    run_checks
  fi
  rm -rf "$tmp"
  if [ ${#missing[@]} -gt 0 ]; then
    local list=""
    for i in "${!missing[@]}"; do list+="${list:+, }${what[$i]} (${missing[$i]})"; done
    die "the pip build needs what is missing here: $list$(if [ "${FILA_APT:-1}" = 0 ]; then echo " (FILA_APT=0: not installed)"; fi); on Debian/Ubuntu: apt-get install ${missing[*]}"
  fi
  say "prerequisites present: C compiler, make, mpicc with mpi.h, mpiexec, BLAS/LAPACK, patchelf, venv and Python.h"
}

# ---- choose the route and make the environment ----
case "$want" in
  "python "*)
    debian_petsc_dirs
    base=${want#python }; source="existing installation ($base)"; route=$want
    stack_ok "$base" || die "FILA_PYTHON=$base cannot import petsc4py, slepc4py, mpi4py, h5py, numpy" ;;
  "pip "*)
    set -- $want; petsc_version=$3; petsc4py_version=$5; slepc_version=$7; slepc4py_version=$9
    say "pip route ($( [ -n "${FILA_INSTALL:-}" ] && echo "FILA_INSTALL=pip" || echo "the route that made $venv")): PETSc and SLEPc built by pip"
    pip_route
    base=$venv/bin/python; source="pip build from source (PETSc $petsc_version, SLEPc $slepc_version)"; route=$want ;;
  *)
    if [ -z "$want" ] && debian_petsc_dirs && stack_ok /usr/bin/python3 \
       && /usr/bin/python3 -c 'import pytest, matplotlib, venv' 2>/dev/null; then
      base=/usr/bin/python3; source="existing system packages (petsc4py in /usr/bin/python3)"; route="system"
    elif can_apt; then
      say "installing Debian packages: $(echo $debian_packages)"
      apt_install $debian_packages || die "apt-get install of Debian's PETSc stack failed"
      base=/usr/bin/python3; source="Debian packages (apt-get)"; route="apt"
      for d in /usr/lib/petscdir/petsc*/x86_64-linux-gnu-real; do if [ -d "$d" ]; then export PETSC_DIR=$d; fi; done
      for d in /usr/lib/slepcdir/slepc*/x86_64-linux-gnu-real; do if [ -d "$d" ]; then export SLEPC_DIR=$d; fi; done
    elif [ "$want" = apt ]; then
      die "FILA_INSTALL=apt needs apt-get and root (or sudo)$(if [ "${FILA_APT:-1}" = 0 ]; then echo ", and FILA_APT=0 forbids it"; fi)"
    else
      say "no Debian packages to use (no apt-get, or neither root nor sudo): building from source with pip"
      want="pip petsc $petsc_version petsc4py $petsc4py_version slepc $slepc_version slepc4py $slepc4py_version"
      pip_route
      base=$venv/bin/python; source="pip build from source (PETSc $petsc_version, SLEPc $slepc_version)"; route=$want
    fi ;;
esac

if [ "$base" != "$venv/bin/python" ]; then
  "$base" -m venv --system-site-packages --clear "$venv"
fi
echo "$route" > "$venv/.fila_route"
# --no-deps --no-build-isolation: never let pip replace the NumPy that petsc4py was built against.
"$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$root" >&2 \
  || die "installing fila_petsc into $venv failed (pip install -e $root)"
stack_ok "$venv/bin/python" || die "the environment $venv cannot import the PETSc stack"
echo "$source" > "$venv/.fila_source"; touch "$venv/.fila_stamp"
ffmpeg_for_animations
if [ -n "${FILA_LINK:-}" ]; then
  mkdir -p "$FILA_LINK" && ln -sfn "$venv/bin/fila" "$FILA_LINK/fila" || die "cannot link $FILA_LINK/fila"
  case ":$PATH:" in
    *":$FILA_LINK:"*) say "linked $FILA_LINK/fila -> $venv/bin/fila" ;;
    *) say "linked $FILA_LINK/fila -> $venv/bin/fila; $FILA_LINK is not on PATH: add it (export PATH=\"$FILA_LINK:\$PATH\")" ;;
  esac
fi
version=$("$venv/bin/python" -c 'import fila_petsc.petsc_env as e; P=e.initialize([""]); print("PETSc %d.%d.%d" % P.Sys.getVersion())') \
  || die "$venv/bin/python cannot initialise PETSc"
say "PETSc from $source; $version"
echo "$venv/bin/python"
