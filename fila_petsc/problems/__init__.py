"""The problems: what a state of each type is, independent of how it is solved.

A problem owns the chart (unknowns u about a base state: Lie-algebra increments w, and the period T for
orbits), the residual with its guard against unphysical trials, the Jacobian or monodromy operator, the
one-period integration and the measures stored with a state. Solvers (states/), spectra and
continuation use problems through these methods only. A point is a Point (point.py): the state q, the
period T in tau (None for steady states), the value lam of the problem's parameter `param`, an orbit's
stations, and what continuation attaches to it (its step, spectrum, unstable count, measures); a point of
a curve of special points is a CurvePoint, a torus's a TorusPoint. The interface is declared in interface.py
(Problem, NewtonProblem)."""
