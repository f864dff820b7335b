"""Drivers: the workflows of fila as calls that return results held in memory (an IVP's Trajectory, a
SteadyResult, an OrbitResult with its multipliers, a Branch with its bifurcations), between the algorithms
below and the command line and Python API above, which only ask."""


def check_choices(settings, **allowed):
    """ValueError naming the field of a settings dataclass whose value is not among those allowed."""
    for name, choices in allowed.items():
        value = getattr(settings, name)
        if value not in choices:
            raise ValueError(f"{type(settings).__name__}.{name} = {value!r}: allowed {' | '.join(map(str, choices))}")
