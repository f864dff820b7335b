"""The start of an initial-value problem and its integrator: what `fila ivp` and `fila sweep` share."""
from ..integrate.bdf import BDFIntegrator
from ..io.hdf5 import read_state
from ..problems.steady import SteadyProblem
from ..states.steady import steady_from_rest

INITS = ("upright", "arc", "steady", "file")
# start steps of a higher-order trajectory: a start's fast transients decay under the extrapolated
# backward Euler (strongly damping) before the formula takes over (docs/numerics.md)
IVP_START_STEPS = 10


def ivp_integrator(fil, dt, order, start_steps=IVP_START_STEPS, **solver):
    """The integrator of `fila ivp -ivp_order order`: BDF2 with its one backward-Euler step, or above
    order 2 with start_steps extrapolated backward-Euler steps (None: the fewest, order - 1)."""
    return BDFIntegrator(fil, dt, order, start_steps=start_steps if order > 2 else None, **solver)


def initial_state(fil, init="upright", init_file=""):
    """The IVP's first state: the last frame of `init_file` if given, else the upright state, the rest arc
    or the steady state (SNES, continued from the rest arc), as `init` says (one of INITS)."""
    if init_file:
        return fil.canonical(read_state(init_file, fil.p.N))
    if init == "arc":
        return fil.arc()
    if init == "steady":
        return steady_from_rest(SteadyProblem(fil.p))[0]
    return fil.upright()
