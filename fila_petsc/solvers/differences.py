"""Matrix-free Jacobian products by finite differences: MatPython contexts for PETSc shells."""
import numpy as np


class CentralDifferenceJacobian:
    """J v by central differences of F along v/|v| with step h, at the base point x.

    order 2: (F(x+hu) - F(x-hu)) / 2h; order 4: (8 [F(x+hu) - F(x-hu)] - [F(x+2hu) - F(x-2hu)]) / 12h,
    whose O(h^4) truncation lets h be large enough that round-off stays near 1e-12 (spectra)."""

    def __init__(self, function, h, order=2):
        if order not in (2, 4):
            raise ValueError("finite-difference order must be 2 or 4")
        self.function = function
        self.h = h
        self.order = order
        self.x = None

    def set_base(self, x):
        self.x = np.array(x)

    def apply(self, v):
        nv = np.linalg.norm(v)
        if nv == 0:
            return np.zeros_like(v)
        d = (self.h / nv) * v
        first = self.function(self.x + d) - self.function(self.x - d)
        if self.order == 2:
            return first * (nv / (2 * self.h))
        second = self.function(self.x + 2 * d) - self.function(self.x - 2 * d)
        return (8 * first - second) * (nv / (12 * self.h))

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)


class ForwardDifferenceJacobian(CentralDifferenceJacobian):
    """J v = |v| (F(x + h v/|v|) - F(x)) / h, F(x) kept from the Newton point: one evaluation per product
    (for residuals that cost a time-T map)."""

    def set_base(self, x):
        super().set_base(x)
        self.f0 = self.function(self.x)

    def apply(self, v):
        nv = np.linalg.norm(v)
        if nv == 0:
            return np.zeros_like(v)
        return (self.function(self.x + (self.h / nv) * v) - self.f0) * (nv / self.h)


class CyclicOperator:
    """MatPython context of the block-cyclic operator C of blocks A_0..A_{M-1} (contexts with apply, each
    n x n): (C x)_{j+1 mod M} = A_j x_j. Its eigenvalues lambda are the M-th roots of those of the product
    A_{M-1} ... A_0, each product eigenvalue giving M of them, and the first block of an eigenvector is the
    product's eigenvector."""

    def __init__(self, blocks, n, over_blocks=None):
        # over_blocks(compute) -> [compute(j) for each block j], e.g. spread over MPI ranks
        self.blocks, self.n = list(blocks), n
        self.over_blocks = over_blocks or (lambda compute: [compute(j) for j in range(len(self.blocks))])
        self.largest_growth = 0.0            # the largest |A_j x_j| / |x_j| seen: how far products reach

    def apply(self, x):
        M, n = len(self.blocks), self.n
        parts = self.over_blocks(lambda j: self.blocks[j].apply(x[j * n:(j + 1) * n]))
        y = np.empty_like(x)
        for j, part in enumerate(parts):
            k = (j + 1) % M
            y[k * n:(k + 1) * n] = part
            size = np.linalg.norm(x[j * n:(j + 1) * n])
            if size > 0:
                self.largest_growth = max(self.largest_growth, float(np.linalg.norm(part) / size))
        return y

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)
