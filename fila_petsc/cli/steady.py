"""`fila steady`: steady states by matrix-free SNES over parameter points (cli/steady_points.py does the work)."""
from .groups import ARRAY_OPTIONS
from .checks import OVERWRITE_OPTION
from .options import MODEL_OPTIONS, OUTPUT_OPTIONS
from .steady_points import APPENDS, INIT_FILE, SOLVER_PREFIXES, STEADY_OPTIONS, SWEEPABLE, output_identity, run, validate  # noqa: F401

OPTIONS = MODEL_OPTIONS + ARRAY_OPTIONS + STEADY_OPTIONS + OUTPUT_OPTIONS + [OVERWRITE_OPTION]
HELP_GROUPS = [("model (f, kappa0, beta take a:b:step or v1,v2 lists)", MODEL_OPTIONS),
               ("array of filaments", ARRAY_OPTIONS), ("steady state (SNES options under -steady_)", STEADY_OPTIONS), ("output", OUTPUT_OPTIONS + [OVERWRITE_OPTION])]
