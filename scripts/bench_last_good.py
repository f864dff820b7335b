"""What the last good copies of a .partial cost (io/storage.py LastGood): runs with and without them.

  python scripts/bench_last_good.py [--repeats 3] [--json benchmarks/bench_last_good.json]

Cases: a default `fila ivp` (30 tau of N = 20) and a short `fila continue` (the N = 20 steady branch of
kappa0 = 3 pi / 4 from f = 0 to 60). Each is run `repeats` times with the copies and as many without
(LastGood.due made False in the child process), alternately, each run in a fresh folder; the runs with
copies also report how many were taken and how long they took. Reports the medians of the wall times,
their ratio, and the copies' share of the wall time.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CASES = {
    "ivp": ["ivp"],
    "continue": ["continue", "-fil_kappa0", "2.356194490192345", "-fil_f", "0", "-cont_end", "60"],
}
# the child: fila's command line, with the copies counted and timed, or never due
CHILD = """
import json, sys, time
from fila_petsc.io import storage
copies, take = [], storage.LastGood.take
def timed(self, fence):
    start = time.perf_counter()
    take(self, fence)
    copies.append(time.perf_counter() - start)
storage.LastGood.take = timed
if sys.argv[1] == "without":
    storage.LastGood.due = lambda self: False
from fila_petsc.cli.main import main
status = main(sys.argv[3:])
with open(sys.argv[2], "w") as fh:
    json.dump(copies, fh)
sys.exit(status)
"""


def run(name, copies, folder):
    out, report = os.path.join(folder, "F.h5"), os.path.join(folder, "copies.json")
    cmd = [sys.executable, "-c", CHILD, "with" if copies else "without", report, *CASES[name], "-o", out, "-quiet"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - start
    with open(report) as fh:
        taken = json.load(fh)
    return {"wall_s": wall, "copies": len(taken), "copy_s": sum(taken), "file_bytes": os.path.getsize(out)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    commit = subprocess.run(["git", "-C", repo, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    result = {"git": commit.stdout.strip(), "cases": {}, "load_before": os.getloadavg()}
    for name in CASES:
        runs = {"with": [], "without": []}
        for _ in range(a.repeats):
            for kind in ("with", "without"):
                with tempfile.TemporaryDirectory() as folder:
                    runs[kind].append(run(name, kind == "with", folder))
        w, wo = (statistics.median(r["wall_s"] for r in runs[k]) for k in ("with", "without"))
        share = statistics.median(r["copy_s"] / r["wall_s"] for r in runs["with"])
        result["cases"][name] = {"command": " ".join(["fila", *CASES[name]]), "runs": runs, "median_with_s": w,
                                 "median_without_s": wo, "ratio": w / wo, "copy_share": share}
        print(f"{name}: with copies {w:.2f} s, without {wo:.2f} s (medians of {a.repeats}), ratio {w / wo:.3f}; "
              f"{statistics.median(r['copies'] for r in runs['with']):.0f} copies of "
              f"{runs['with'][0]['file_bytes'] / 1e6:.2f} MB at most, {100 * share:.1f}% of the wall time", flush=True)
    result["load_after"] = os.getloadavg()
    print(f"load average {result['load_before'][0]:.1f} before, {result['load_after'][0]:.1f} after")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(result, fh, indent=1)


if __name__ == "__main__":
    main()
