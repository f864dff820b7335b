"""State solvers: one steady state or periodic orbit of a problem (problems/), its start guess from a file,
the recurrence period of a trajectory, and the dense cross-check."""
