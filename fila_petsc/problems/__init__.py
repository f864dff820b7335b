"""The problems: what a state of each type is, independent of how it is solved.

A problem owns the chart (unknowns u about a base state: Lie-algebra increments w, and the period T for
orbits), the residual with its guard against unphysical trials, the Jacobian or monodromy operator, the
one-period integration and the measures stored with a state. Solvers (states/), spectra and
continuation use problems through these methods only. A point is {"q", "T", "lam"}: the state, the
period in tau (None for steady states) and the value of the problem's parameter `param`. The interface is
declared in interface.py (Problem, NewtonProblem)."""
