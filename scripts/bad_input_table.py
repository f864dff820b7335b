"""Every bad input we know of, run for real: the exit status, the message and what is left on disk.

    python scripts/bad_input_table.py [--markdown results/bad_input_table.md] [--json benchmarks/bad_input_table.json]

Each case runs in a fresh temporary folder; 'left' lists the files there afterwards (beyond the inputs
the case made). The table in docs/reliability.md is this script's output."""
import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

K3 = "2.356194490192345"
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
FILA = [sys.executable, "-m", "fila_petsc"]


def inputs(d):
    """The input files the cases use, made in folder d."""
    with open(os.path.join(d, "garbage.opts"), "w") as fh:
        fh.write("-fil_f 5\nthis is not an option\n")
    with open(os.path.join(d, "binary.opts"), "wb") as fh:
        fh.write(bytes(range(256)))
    with h5py.File(os.path.join(d, "foreign.h5"), "w") as fh:
        fh["x"] = np.zeros(3)
    with open(os.path.join(d, "truncated.h5"), "wb") as fh:
        fh.write(b"\x89HDF\r\n\x1a\n" + bytes(40))
    q = np.tile([1.0, 0, 0, 0], (20, 1))
    q[3, 2] = np.nan
    np.save(os.path.join(d, "nan.npy"), q)
    np.save(os.path.join(d, "small.npy"), np.tile([1.0, 0, 0, 0], (5, 1)))
    os.mkdir(os.path.join(d, "adir"))


CASES = [  # (what, fila arguments)
    ("unknown option", ["ivp", "-fil_kapa0", "1"]),
    ("value out of range", ["ivp", "-fil_beta", "-2"]),
    ("not a number", ["ivp", "-fil_f", "forty"]),
    ("unknown choice", ["ivp", "-fil_mobility", "oseen"]),
    ("misspelt solver option", ["steady", "-fil_f", "5", "-steady_snes_typ", "newtontr"]),
    ("bad solver option value", ["steady", "-fil_f", "5", "-steady_snes_type", "newtonxx"]),
    ("missing options file", ["steady", "-options_file", "missing.opts"]),
    ("garbage line in options file", ["steady", "-options_file", "garbage.opts"]),
    ("binary options file", ["steady", "-options_file", "binary.opts"]),
    ("output directory unwritable", ["ivp", "-ivp_t_final", "0.1", "-o", "/proc/nowhere/x.h5"]),
    ("output path is a directory", ["ivp", "-ivp_t_final", "0.1", "-o", "adir"]),
    ("summary directory unwritable", ["ivp", "-ivp_t_final", "0.1", "-summary", "/proc/nowhere/x.json"]),
    ("spectrum -o unwritable", ["spectrum", "-fil_f", "5", "-o", "/proc/nowhere/s.h5"]),
    ("continue -o unwritable", ["continue", "-fil_f", "0", "-cont_end", "5", "-o", "/proc/nowhere/b.h5"]),
    ("missing start file", ["ivp", "-ivp_init", "file", "-ivp_init_file", "missing.h5"]),
    ("truncated start file", ["ivp", "-ivp_init", "file", "-ivp_init_file", "truncated.h5"]),
    ("NaN in a .npy state", ["ivp", "-ivp_init", "file", "-ivp_init_file", "nan.npy"]),
    ("state of another N", ["ivp", "-ivp_init", "file", "-ivp_init_file", "small.npy"]),
    ("continue: missing start file", ["continue", "-fil_f", "0", "-cont_end", "5", "-cont_init_file", "missing.h5",
                                      "-o", "b.h5"]),
    ("continue: truncated start file", ["continue", "-fil_f", "0", "-cont_end", "5", "-cont_init_file",
                                        "truncated.h5", "-o", "b.h5"]),
    ("continue: foreign HDF5 start", ["continue", "-fil_f", "0", "-cont_end", "5", "-cont_init_file", "foreign.h5",
                                      "-o", "b.h5"]),
    ("continue: special point of a non-branch", ["continue", "-cont_branch", "periodic", "-fil_f", "35",
                                                 "-cont_end", "40", "-cont_init_file", "foreign.h5",
                                                 "-cont_special", "0", "-o", "b.h5"]),
    ("orbit: foreign start file", ["orbit", "-orbit_init_file", "foreign.h5"]),
    ("bisect: missing end state", ["bisect", "-fil_f", "40", "-bisect_a", "upright", "-bisect_b", "missing.h5",
                                   "-o", "e.h5"]),
    ("orbit: negative start time", ["orbit", "-orbit_init_file", "foreign.h5", "-orbit_init_time", "-2"]),
    ("huge N", ["ivp", "-fil_N", "100000"]),
    ("huge swept range", ["spectrum", "-fil_f", "0:1e12:1", "-o", "s.h5"]),
    ("huge grid", ["sweep", "-fil_f", "0:300:0.01", "-fil_kappa0", "0:2:0.01", "-o", "m.h5"]),
    ("continue without -cont_end", ["continue", "-fil_f", "30", "-o", "x.h5"]),
    ("plot: foreign file", ["plot", "bifurcation", "foreign.h5"]),
]


def run_case(what, args, holder=None, pre=None):
    with tempfile.TemporaryDirectory() as d:
        inputs(d)
        before = set(os.listdir(d))
        if pre:
            pre(d)
            before = set(os.listdir(d))
        t0 = time.perf_counter()
        res = subprocess.run(FILA + args, cwd=d, capture_output=True, text=True, env=ENV, timeout=600)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        left = sorted(set(os.listdir(d)) - before)
    return {"case": what, "command": "fila " + " ".join(args), "status": res.returncode,
            "message": lines[-1] if lines else "", "stderr_lines": len(lines),
            "traceback": "Traceback" in res.stderr, "left": left, "wall_s": round(time.perf_counter() - t0, 2)}


def held_output(d):
    """A live claim of b.h5 by another process on this host."""
    holder = subprocess.Popen(["sleep", "30"])
    with open(os.path.join(d, "b.h5.claim"), "w") as fh:
        json.dump({"host": socket.gethostname(), "pid": holder.pid, "token": "other-job", "started": "now"}, fh)


def stopped_partial(args):
    """Make b.h5.partial of `args` by a SIGTERM after a few points/frames."""
    def pre(d):
        proc = subprocess.Popen(FILA + args + ["-o", "b.h5", "-quiet"], cwd=d, env=ENV)
        time.sleep(4)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    return pre


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--markdown")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = [run_case(what, args) for what, args in CASES]
    ivp = ["ivp", "-fil_f", "40", "-ivp_t_final", "30", "-ivp_dt", "0.002"]
    cont = ["continue", "-fil_kappa0", K3, "-fil_f", "0", "-cont_end", "19", "-cont_ds_max", "0.2"]
    rows.append(run_case("output held by a live job", ivp[:4] + ["-ivp_t_final", "0.1", "-o", "b.h5"],
                         pre=held_output))
    rows.append(run_case("resume with another -ivp_dt", ivp[:-1] + ["0.001", "-ivp_resume", "-o", "b.h5"],
                         pre=stopped_partial(ivp)))
    rows.append(run_case("rerun of a stopped IVP without -ivp_resume", ivp + ["-o", "b.h5"],
                         pre=stopped_partial(ivp)))
    rows.append(run_case("-ivp_resume with nothing to resume", ivp[:4] + ["-ivp_t_final", "0.1", "-ivp_resume",
                                                                         "-o", "b.h5"]))
    rows.append(run_case("branch resume with another -fil_beta", cont + ["-fil_beta", "1.2", "-o", "b.h5"],
                         pre=stopped_partial(cont)))
    rows.append(run_case("branch resume with another -fil_mobility", cont + ["-fil_mobility", "local", "-o", "b.h5"],
                         pre=stopped_partial(cont)))
    rows.append(run_case("rerun of a stopped edge tracking without -bisect_resume",
                         ["bisect", "-fil_f", "40", "-bisect_a", "upright", "-bisect_b", "arc", "-o", "e.h5"],
                         pre=lambda d: open(os.path.join(d, "e.h5.partial"), "w").close()))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    table = ["| case | exit | message (stderr's last line) | left on disk |", "|---|---|---|---|"]
    for r in rows:
        msg = r["message"].replace("|", "\\|")
        if r["stderr_lines"] > 1 or r["traceback"]:
            msg += f" ({r['stderr_lines']} lines{', traceback' if r['traceback'] else ''})"
        table.append(f"| {r['case']} | {r['status']} | {msg} | {', '.join(r['left']) or '–'} |")
    text = "\n".join(table)
    print(text)
    if a.markdown:
        with open(a.markdown, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
