"""The tables the studies' reports share: a branch file's located bifurcations, one markdown row each
(type, f, bracket, unstable counts before and after, the period there), and a row of its points."""
import numpy as np

import fila_petsc

HEADER = "| branch | type | f | bracket | unstable before → after | period [τ] |"


def header(*lead):
    """The table's head, with columns `lead` (e.g. "β") before the branch's."""
    cells = "".join(f"| {c} " for c in lead)
    columns = HEADER.count("|") - 1 + len(lead)
    return "\n".join([cells + HEADER, "|---" * columns + "|"])


def special_rows(path, label, *lead):
    """The rows of the branch file `path`: each located bifurcation, then its points' range and how many
    are stable; `lead` the cells of the columns before the branch's."""
    cells = "".join(f"| {c} " for c in lead)
    branch = fila_petsc.open(path)
    rows = []
    for sp in branch.special:
        period = "–" if np.isnan(sp.T) else f"{sp.T:.5f}"
        rows.append(f"{cells}| {label} | {sp.type} | {sp.lam:.3f} | [{sp.lam_bracket[0]:.4f}, {sp.lam_bracket[1]:.4f}] "
                    f"| {sp.n_before} → {sp.n_after} | {period} |")
    lam, stable = branch.measures["lam"], branch.measures["stable"].astype(bool)
    rows.append(f"{cells}| {label} | (points: {len(lam)}, f from {lam.min():.2f} to {lam.max():.2f}; stable at "
                f"{int(stable.sum())}) | | | | |")
    return rows
