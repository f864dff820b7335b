"""The matrix-free PETSc/SLEPc toolkit: Newton-Krylov, difference Jacobians, eigensolves, and the one
accuracy rule every solver takes its tolerances from. Knows nothing of filaments."""
