#!/usr/bin/env python3
"""The size of each layer of fila_petsc (docs/architecture.md): lines of Python, modules, functions, and
functions longer than 80 lines. Prints a Markdown table; `--check FILE` instead compares the table in FILE
with the tree and exits 1 where a layer's line count is more than 15 % off (regenerate it then)."""
import argparse
import ast
import pathlib
import re
import sys

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "fila_petsc"
LAYERS = ("model", "integrate", "solvers", "problems", "states", "spectra", "continuation", "attractors", "io",
          "drivers", "cli")
LONG = 80
TOLERANCE = 0.15


def sizes():
    """{layer: (lines, modules, functions, long functions)}; the root modules as one row ("root")."""
    rows = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        layer = rel.parts[0] if len(rel.parts) > 1 else "root"
        text = path.read_text()
        functions = [n for n in ast.walk(ast.parse(text)) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        lines, modules, count, long = rows.get(layer, (0, 0, 0, 0))
        rows[layer] = (lines + len(text.splitlines()), modules + 1, count + len(functions),
                       long + sum(n.end_lineno - n.lineno + 1 > LONG for n in functions))
    core = PACKAGE / "_core.c"
    rows["_core.c"] = (len(core.read_text().splitlines()), 1, None, None)
    return rows


def table(rows):
    out = ["| layer | lines | modules | functions | longer than 80 lines |", "|---|---|---|---|---|"]
    for layer in LAYERS + ("root", "_core.c"):
        lines, modules, count, long = rows[layer]
        out.append(f"| {layer} | {lines} | {modules} | {'' if count is None else count} | "
                   f"{'' if long is None else long} |")
    return "\n".join(out)


def check(path, rows):
    stated = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\| (\S+) \| (\d+) \|", path.read_text(), re.M)}
    stale = [f"{layer}: {stated.get(layer)} stated, {rows[layer][0]} in the tree" for layer in rows
             if layer not in stated or abs(stated[layer] - rows[layer][0]) > TOLERANCE * rows[layer][0]]
    return stale


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", metavar="FILE", help="compare the table in FILE with the tree")
    args = parser.parse_args(argv)
    rows = sizes()
    if args.check:
        stale = check(pathlib.Path(args.check), rows)
        for line in stale:
            print(f"{args.check}: {line} (python scripts/layer_sizes.py prints the table)", file=sys.stderr)
        return 1 if stale else 0
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
