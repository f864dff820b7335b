"""State solvers: steady states (and, later, periodic orbits) of the filament ODE."""
