"""A phase map as a text table (rows: the non-f axis, columns: f), a star marking unsettled points; the
grid's points only where -sweep_refine added others (those are listed by the study reports).

  python scripts/phase_table.py results/study2_phase.h5
"""
import sys

import numpy as np

from fila_petsc.io.sweep_file import read_map

SHORT = {"steady": "S", "whirling": "W", "in-plane beating": "I", "off-plane beating": "O", "P1": "P1",
         "P2": "P2", "quasi-periodic": "QP", "other": "?", "failed": "x"}


def table(path):
    d, attrs = read_map(path)
    grid = d["level"] == 0
    d = {name: column[grid] for name, column in d.items()}
    other = [k for k in attrs["swept"] if k != "f"] or ["kappa0"]
    key = other[0]
    fs = sorted(set(d["f"]))
    lines = [f"| {key} \\ f | " + " | ".join(f"{f:g}" for f in fs) + " |", "|---" * (len(fs) + 1) + "|"]
    for y in sorted(set(d[key])):
        cells = []
        for f in fs:
            m = np.flatnonzero((d[key] == y) & (d["f"] == f))
            cells.append(SHORT[d["label"][m[0]]] + ("" if d["settled"][m[0]] else "*") if len(m) else "")
        lines.append(f"| {y:.4g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    for path in sys.argv[1:]:
        print(table(path))
