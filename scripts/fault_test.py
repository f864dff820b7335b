#!/usr/bin/env python3
"""Fault injection: fila commands killed at random moments, rerun until they finish, compared bit for bit.

  python scripts/fault_test.py [--json benchmarks/fault_test.json] [--kills 32] [--seed 1] [--workdir DIR]
  python scripts/fault_test.py --contention [--json benchmarks/contention_test.json]
  python scripts/fault_test.py --storage [--json benchmarks/storage_test.json]

Fault test. For each case (ivp; continue on 1 and 2 ranks; sweep on 2 ranks; spectrum over 7 points) an
uninterrupted reference run is made first, then a second uninterrupted run (the control: two clean runs
must agree bit for bit, else no resume can), then about kills/4 interrupted runs. Each is killed at a
moment uniform in [0.3, 0.95] x the reference wall time, signals alternating SIGKILL and SIGTERM; every
third kill is timed on the output instead: armed at a random moment, it fires right after a .partial or
.tmp file changes (mid-flush). The killed run is rerun (a rerun is never killed) until it exits 0, at most
5 times; the final result is compared with the reference, files h5py cannot open are listed, and so are
files left behind (*.claim, *.partial, *.tmp*). --ivp-sigkills more IVP runs are killed by SIGKILL alone and
the checkpoint each leaves is checked against the reference frame of its step. Then the "truncated partial" cases: an ivp and a continue
run stopped by SIGTERM, their .partial cut to half its size, rerun (must be refused, naming the file),
the .partial removed, rerun (must succeed and match).

Signals under mpiexec: SIGKILL goes to mpiexec and every rank (a node or a job lost at once); SIGTERM
goes either to every rank (as a batch system signals every task; mpiexec then reports the ranks' status,
143) or to mpiexec alone (Open MPI 4.1 forwards it to the ranks, which stop cleanly, and exits 1 itself).

Contention test (--contention): (a) one sweep of 10 small points on 8 ranks (each point computed once,
every point file complete, the map complete, no claim left), and two 4-rank jobs on the same sweep 0.5 s
apart; (b) two jobs 0.5 s apart on the same `fila continue` output (one branch) and on the same
`fila ivp -o` output, with HDF5_USE_FILE_LOCKING=FALSE and with it unset: the second must exit 75 with one
line naming the holder of the claim, the first must finish, and its file must equal a reference.

Storage test (--storage): for ivp, continue, sweep, spectrum, bisect and torus (small problems), a
reference run under tests/full_disk.c (preloaded) counts the bytes it writes; then the disk is full from
the start (ENOSPC) and full or failing half way through those bytes (ENOSPC, EDQUOT, EIO; ENOSPC at the
start and half way under sweep, spectrum and ivp on 2 ranks too), and full at the start and half way under
commands whose 2 ranks share one output (an array's ivp, continue -cont_ranks_per_branch 2, orbit, torus;
their reference and rerun on 2 ranks too): each run must exit 1, no rank aborted, with one line naming the
file and the errno, leave no claim, temporary file or last good copy, rename nothing and mark nothing
complete that differs from the reference, leave every .partial readable in full, and its rerun with room
must end bit for bit as the reference. For ivp and continue, the disk also fails (EIO, ENOSPC) under the
.partial's first last good copy, and fails (EIO) at each of the 12 writes, metadata among them, that end
one flush making the .partial longer (only the .partial's writes counted, the place found from a logged
unfaulted run), with the same requirements. A job SIGSTOPped past its claim's staleness limit (ivp,
continue, and on 2 ranks an array's ivp and a branch shared by its 2 ranks; HDF5_USE_FILE_LOCKING FALSE
and TRUE) while a second job takes over must stop with 75 once woken, every rank with one line and none
aborted, without writing, the output equal to the reference. Bytes changed in each kind of file (an IVP's and a
branch's .partial, a finished IVP, branch, sweep point, spectrum point, a start file) must be refused by
name; an output naming an input must be refused before any work.

The code under test is, by default, a snapshot of fila_petsc/ copied at the start into the work
directory (the working tree may be edited while this runs, and a resumable output's fingerprint holds a
hash of the sources: an edit between a kill and its rerun would be refused, rightly, as other settings);
--live runs .venv/bin/fila of the working tree instead.
"""
import argparse
import ctypes
import datetime
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time

import h5py
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV_PY = os.path.join(REPO, ".venv", "bin", "python")
LIVE_FILA = os.path.join(REPO, ".venv", "bin", "fila")
MPI = ["mpiexec", "--oversubscribe", "-n"]
KAPPA = "2.356194490192345"
BUSY = 75
STOPPED = 143
MAX_RERUNS = 5
SENTINEL = ".fault_test_workdir"


# ----------------------------------------------------------------------------------------------------
# processes

def set_subreaper():
    """Orphaned ranks (mpiexec killed first) are re-parented to this process, which reaps them: an
    unreaped zombie keeps its PID 'alive' for kill(pid, 0) and so its claims live."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)      # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        pass


def _proc_table():
    """{pid: (ppid, state)} of every process."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                text = fh.read()
        except OSError:
            continue
        rest = text[text.rfind(")") + 2:].split()
        table[int(name)] = (int(rest[1]), rest[0])
    return table


def descendants(pid):
    table = _proc_table()
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, (pp, _) in table.items() if pp == p]
        out += kids
        todo += kids
    return out


def alive(pid):
    """False once the process is gone. A zombie counts as alive until it is reaped (here, if it is this
    process's child, else by its parent): a thread-group leader shows 'Z' while its other threads still
    exit and hold its files, and an unreaped zombie keeps kill(pid, 0), which claims test, succeeding."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            text = fh.read()
    except OSError:
        return False
    if text[text.rfind(")") + 2:].split()[0] in ("Z", "X"):
        try:
            reaped, _ = os.waitpid(pid, os.WNOHANG)
            return reaped == 0
        except ChildProcessError:
            return True
    return True


def wait_gone(pids, timeout=120.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        left = [p for p in pids if alive(p)]
        if not left:
            return []
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def send(pid, sig):
    try:
        os.kill(pid, sig)
        return True
    except ProcessLookupError:
        return False


class Fila:
    """How to invoke the code under test."""

    def __init__(self, workdir, live, source=REPO):
        self.live = live
        if live:
            self.exe = LIVE_FILA
            self.code_dir = os.path.join(REPO, "fila_petsc")
        else:
            snap = os.path.join(workdir, "code")
            self.snapshot(snap, source)
            self.exe = os.path.join(snap, "fila")
            self.code_dir = os.path.join(snap, "fila_petsc")
        self.env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
        self.env.pop("HDF5_USE_FILE_LOCKING", None)

    @staticmethod
    def snapshot(snap, source):
        if os.path.exists(snap):
            shutil.rmtree(snap)
        shutil.copytree(os.path.join(source, "fila_petsc"), os.path.join(snap, "fila_petsc"),
                        ignore=shutil.ignore_patterns("__pycache__"))
        with open(os.path.join(snap, "fila"), "w") as fh:
            fh.write(f"#!{VENV_PY}\nimport sys\nsys.path.insert(0, {snap!r})\n"
                     "from fila_petsc.cli.main import main\nsys.exit(main())\n")
        os.chmod(os.path.join(snap, "fila"), 0o755)

    def code_version(self):
        out = subprocess.run([VENV_PY, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                              "from fila_petsc.io.identity import code_version; print(code_version())",
                              os.path.dirname(self.code_dir)], capture_output=True, text=True)
        return out.stdout.strip() or ("unknown: " + last_line(out.stderr))

    def smoke(self):
        """'' if the code imports and runs a tiny IVP, else the error line."""
        import tempfile
        with tempfile.TemporaryDirectory() as d:
            out = subprocess.run([self.exe, "ivp", "-ivp_t_final", "0.01", "-ivp_dt", "0.002", "-quiet",
                                  "-o", "x.h5"], cwd=d, env=self.env, capture_output=True, text=True, timeout=300)
        return "" if out.returncode == 0 else f"rc {out.returncode}: {last_line(out.stderr)}"

    def argv(self, args, ranks=None):
        cmd = [self.exe] + list(args)
        return MPI + [str(ranks)] + cmd if ranks else cmd


def last_line(text):
    lines = [l.strip() for l in (text or "").splitlines() if l.strip() and set(l.strip()) - set("-")]
    fila = [l for l in lines if l.startswith("fila")]
    return (fila or lines or [""])[-1]


class Job:
    """One launched command, its output in log files, killable as a whole."""

    def __init__(self, fila, argv, cwd, logbase, env=None, mpi=False):
        self.mpi, self.logbase = mpi, logbase
        self.out = open(logbase + ".out", "w")
        self.err = open(logbase + ".err", "w")
        self.t0 = time.monotonic()
        self.p = subprocess.Popen(argv, cwd=cwd, env=env or fila.env, stdout=self.out, stderr=self.err,
                                  start_new_session=True)
        self.known = set()

    def elapsed(self):
        return time.monotonic() - self.t0

    def ranks(self):
        if not self.mpi:
            return []
        kids = descendants(self.p.pid)
        self.known.update(kids)
        return kids

    def kill(self, sig, target, ranks=None):
        """target: 'process' (the command), 'all' (mpiexec and every rank), 'ranks', 'mpiexec'."""
        if target == "process" or target == "mpiexec":
            send(self.p.pid, sig)
            return
        ranks = self.ranks() if ranks is None else ranks
        self.known.update(ranks)
        for r in ranks:
            send(r, sig)
        if target == "all":
            send(self.p.pid, sig)

    def wait(self, timeout):
        try:
            rc = self.p.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            self.kill(signal.SIGKILL, "all" if self.mpi else "process")
            rc = self.p.wait()
            timed_out = True
        left = wait_gone(sorted(self.known), 60)
        self.out.close()
        self.err.close()
        return rc, timed_out, left

    def stdout(self):
        with open(self.logbase + ".out") as fh:
            return fh.read()

    def stderr(self):
        with open(self.logbase + ".err") as fh:
            return fh.read()


def run_to_end(fila, argv, cwd, logbase, timeout, env=None, mpi=False):
    job = Job(fila, argv, cwd, logbase, env, mpi)
    job.ranks() if mpi else None
    rc, timed_out, left = job.wait(timeout)
    return {"rc": rc, "wall_s": job.elapsed(), "timed_out": timed_out, "stderr_last": last_line(job.stderr()),
            "leftover_processes": left}


# ----------------------------------------------------------------------------------------------------
# files

def walk(folder):
    for root, _, files in os.walk(folder):
        for name in files:
            yield os.path.join(root, name)


def unreadable(folder, whole=False):
    """HDF5 files (results, .partial) under `folder` that h5py cannot open (whole: or read in full, every
    dataset through its checksum: a .partial whose metadata a failed flush half wrote may open)."""
    bad = []
    for path in walk(folder):
        name = os.path.basename(path)
        if name.endswith((".h5", ".partial")):
            try:
                with h5py.File(path, "r") as fh:
                    if whole:
                        fh.visititems(lambda _, node: node[()] if isinstance(node, h5py.Dataset) else None)
            except Exception as err:                     # noqa: BLE001 -- any failure to open counts
                bad.append(f"{os.path.relpath(path, folder)}: {str(err).splitlines()[0][:160]}")
    return bad


def leftovers(folder):
    out = []
    for path in walk(folder):
        name = os.path.basename(path)
        if name.endswith((".claim", ".partial", ".claim.break", ".good")) or ".tmp" in name:
            out.append(os.path.relpath(path, folder))
    return sorted(out)


def listing(folder):
    return {os.path.relpath(p, folder): os.path.getsize(p) for p in sorted(walk(folder))}


def flushing_signature(folder):
    """What is being written: the .partial and .tmp files, their sizes and modification times."""
    sig = []
    try:
        for root, _, files in os.walk(folder):
            for name in files:
                if name.endswith(".partial") or ".tmp" in name:
                    path = os.path.join(root, name)
                    try:
                        st = os.stat(path)
                    except FileNotFoundError:
                        continue
                    sig.append((path, st.st_size, st.st_mtime_ns))
    except FileNotFoundError:
        pass
    return tuple(sorted(sig))


# ----------------------------------------------------------------------------------------------------
# comparisons: (equal, points_lost or None, detail)

def _datasets(group):
    return {k: group[k][()] for k in group if isinstance(group[k], h5py.Dataset)}


def compare_ivp(ref, got, out="F.h5"):
    a, b = os.path.join(ref, out), os.path.join(got, out)
    if not os.path.exists(b):
        return False, None, f"{out} missing"
    try:
        with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
            diff = [k for k in fa["trajectory"] if k not in fb["trajectory"]
                    or not np.array_equal(fa["trajectory"][k][()], fb["trajectory"][k][()])]
            if not bool(fb.attrs.get("complete")):
                diff.append("attrs complete")
    except OSError as err:
        return False, None, f"unreadable: {err}"
    n = None
    with h5py.File(b, "r") as fb:
        n = len(fb["trajectory/t"])
    return not diff, None, ("frames %d" % n) if not diff else "differ: " + ", ".join(diff)


def ivp_checkpoint_check(ref, got, out="F.h5"):
    """Is the checkpoint a killed IVP left one state? The newest intact slot's q (fila_petsc.io.hdf5:
    two slots, each with its SHA-256) against the reference frame at its step, when that step is on
    the frame grid; a torn slot is reported too (the resume must not use it)."""
    from fila_petsc.io.hdf5 import intact_checkpoint
    path = os.path.join(got, out + ".partial")
    if not os.path.exists(path):
        return "no .partial"
    try:
        with h5py.File(path, "r") as fh:
            if "checkpoint" not in fh:
                return "no checkpoint"
            slots = len(fh["checkpoint"])
            ck, _ = intact_checkpoint(fh)
    except (OSError, KeyError) as err:
        return f"unreadable ({str(err)[:80]})"
    if ck is None:
        return f"no intact slot of {slots}"
    n, q = int(ck["n"]), ck["q"]
    with h5py.File(os.path.join(ref, out), "r") as fr:
        steps, rq = fr["trajectory/step"][()], fr["trajectory/q"][()]
    k = int(np.searchsorted(steps, n))
    if k >= len(steps) or steps[k] != n:
        return f"step {n} off the frame grid"
    if np.array_equal(q, rq[k]):
        return f"consistent (step {n})"
    later = [int(steps[j]) for j in range(len(steps)) if np.array_equal(q, rq[j])]
    return f"TORN: the slot says step {n}, q is the state of step {later[0] if later else '?'}"


def _branch(path):
    with h5py.File(path, "r") as fh:
        pts = {k: (float(fh["points"][k].attrs["lam"]), fh["points"][k]["q"][()]) for k in fh["points"]}
        sp = {k: (float(fh["special"][k].attrs["lam"]), str(fh["special"][k].attrs["type"]))
              for k in fh["special"]}
        complete = bool(fh.attrs.get("complete"))
    return pts, sp, complete


def compare_branches(outs):
    def compare(ref, got):
        equal, lost, notes = True, 0, []
        for out in outs:
            rp, rs, _ = _branch(os.path.join(ref, out))
            path = os.path.join(got, out)
            if not os.path.exists(path):
                return False, len(rp) + lost, f"{out} missing"
            try:
                gp, gs, complete = _branch(path)
            except OSError as err:
                return False, len(rp) + lost, f"{out} unreadable: {err}"
            missing = [k for k in rp if k not in gp]
            lost += len(missing)
            bad = [k for k in rp if k in gp and (gp[k][0] != rp[k][0] or not np.array_equal(gp[k][1], rp[k][1]))]
            if missing or bad or len(gp) != len(rp) or gs != rs or not complete:
                equal = False
                notes.append(f"{out}: {len(gp)}/{len(rp)} points, {len(bad)} differ, special "
                             f"{'equal' if gs == rs else f'{list(gs.values())} vs {list(rs.values())}'}"
                             + ("" if complete else ", not complete"))
            else:
                notes.append(f"{out}: {len(gp)} points, {len(gs)} special")
        return equal, lost, "; ".join(notes)
    return compare


def compare_sweep(ref, got, out="F.h5"):
    folder = out + ".points"
    names = sorted(os.listdir(os.path.join(ref, folder)))
    lost, bad = 0, []
    for name in names:
        b = os.path.join(got, folder, name)
        if not os.path.exists(b):
            lost += 1
            continue
        try:
            with h5py.File(os.path.join(ref, folder, name), "r") as fa, h5py.File(b, "r") as fb:
                if not bool(fb.attrs.get("complete")) or any(
                        k not in fb["trajectory"] or not np.array_equal(fa["trajectory"][k][()], fb["trajectory"][k][()])
                        for k in fa["trajectory"]):
                    bad.append(name)
        except OSError:
            bad.append(name + " (unreadable)")
    try:
        with h5py.File(os.path.join(ref, out), "r") as fa, h5py.File(os.path.join(got, out), "r") as fb:
            labels_equal = np.array_equal(fa["label"][()], fb["label"][()])
            map_complete = bool(fb.attrs.get("complete"))
            labels = [s.decode() for s in fb["label"][()]]
    except (OSError, KeyError) as err:
        labels_equal, map_complete, labels = False, False, f"map: {err}"
    equal = not lost and not bad and labels_equal and map_complete
    return equal, lost, (f"{len(names) - lost}/{len(names)} point files, {len(bad)} differ; map labels "
                         f"{'equal' if labels_equal else 'DIFFER'} {labels}" + ("" if map_complete else ", map incomplete"))


def compare_spectrum(ref, got, out="F.h5"):
    with h5py.File(os.path.join(ref, out), "r") as fa:
        ref_ev = {k: fa["points"][k]["eigenvalues"][()] for k in fa["points"]}
    path = os.path.join(got, out)
    if not os.path.exists(path):
        return False, len(ref_ev), f"{out} missing"
    try:
        with h5py.File(path, "r") as fb:
            got_ev = {k: fb["points"][k]["eigenvalues"][()] for k in fb["points"]}
    except OSError as err:
        return False, len(ref_ev), f"unreadable: {err}"
    lost = sum(k not in got_ev for k in ref_ev)
    bad = [k for k in ref_ev if k in got_ev and not np.array_equal(ref_ev[k], got_ev[k])]
    return (not lost and not bad and len(got_ev) == len(ref_ev)), lost, \
        f"{len(got_ev)}/{len(ref_ev)} points, {len(bad)} with other eigenvalues"


# ----------------------------------------------------------------------------------------------------
# cases

IVP_ARGS = ["ivp", "-fil_f", "40", "-ivp_t_final", "3", "-ivp_dt", "0.002", "-ivp_output_dt", "0.02", "-quiet",
            "-o", "F.h5"]
CONT1_ARGS = ["continue", "-fil_kappa0", KAPPA, "-fil_f", "0", "-cont_end", "19", "-cont_ds_max", "0.2", "-quiet",
              "-o", "F.h5"]
CONT2_ARGS = ["continue", "-fil_kappa0", "0," + KAPPA, "-fil_f", "10", "-cont_end", "19", "-quiet", "-o", "F.h5"]
SWEEP_ARGS = ["sweep", "-fil_f", "20,40", "-fil_kappa0", "0", "-sweep_t_min", "8", "-sweep_window", "4",
              "-sweep_check", "2", "-sweep_t_max", "16", "-quiet", "-o", "F.h5"]
SPECTRUM_ARGS = ["spectrum", "-fil_f", "0:30:5", "-quiet", "-o", "F.h5"]

CASES = {
    "ivp": {"args": IVP_ARGS, "resume": IVP_ARGS + ["-ivp_resume"], "ranks": None, "compare": compare_ivp,
            "after_kill": ivp_checkpoint_check},
    "continue-1": {"args": CONT1_ARGS, "resume": CONT1_ARGS, "ranks": None,
                   "compare": compare_branches(["F.h5"])},
    "continue-2": {"args": CONT2_ARGS, "resume": CONT2_ARGS, "ranks": 2,
                   "compare": compare_branches(["F_k000.h5", "F_k001.h5"])},
    "sweep": {"args": SWEEP_ARGS, "resume": SWEEP_ARGS, "ranks": 2, "compare": compare_sweep},
    "spectrum": {"args": SPECTRUM_ARGS, "resume": SPECTRUM_ARGS, "ranks": None, "compare": compare_spectrum},
}


def command_text(args, ranks):
    return ("mpiexec --oversubscribe -n %d " % ranks if ranks else "") + "fila " + " ".join(args)


def fresh(folder):
    if os.path.exists(folder):
        shutil.rmtree(folder)
    os.makedirs(folder)
    return folder


class Harness:
    def __init__(self, fila, workdir, rng, log=print):
        self.fila, self.workdir, self.rng, self.log = fila, workdir, rng, log

    # references ------------------------------------------------------------------------------------
    def reference(self, name, case):
        base = fresh(os.path.join(self.workdir, name))
        os.makedirs(os.path.join(base, "logs"))
        ref = fresh(os.path.join(base, "ref"))
        r = run_to_end(self.fila, self.fila.argv(case["args"], case["ranks"]), ref,
                       os.path.join(base, "logs", "ref"), 600, mpi=bool(case["ranks"]))
        r["command"] = command_text(case["args"], case["ranks"])
        r["leftovers"] = leftovers(ref)
        if r["rc"] != 0:
            r["ok"] = False
            return r
        ctl = fresh(os.path.join(base, "control"))
        c = run_to_end(self.fila, self.fila.argv(case["args"], case["ranks"]), ctl,
                       os.path.join(base, "logs", "control"), 600, mpi=bool(case["ranks"]))
        r["control_rc"] = c["rc"]
        r["control_wall_s"] = c["wall_s"]
        if c["rc"] == 0:
            eq, _, detail = case["compare"](ref, ctl)
            r["control_equal"], r["control_detail"] = eq, detail
        else:
            r["control_equal"], r["control_detail"] = False, c["stderr_last"]
        r["ok"] = True
        return r

    # one interrupted run ---------------------------------------------------------------------------
    def trial(self, name, case, i, ref_wall, series=None):
        """Interrupted run i of case `name`; series 'sigkill': SIGKILL at a random moment, whatever i."""
        base = os.path.join(self.workdir, name)
        d = fresh(os.path.join(base, f"t{i:02d}"))
        logs = os.path.join(base, "logs", f"t{i:02d}")
        mpi = bool(case["ranks"])
        sig = signal.SIGKILL if i % 2 == 0 or series == "sigkill" else signal.SIGTERM
        flush = i % 3 == 2 and series != "sigkill"
        if not mpi:
            target = "process"
        elif sig == signal.SIGKILL:
            target = "all"
        else:
            target = "ranks" if (i // 2) % 2 == 0 else "mpiexec"
        label = sig.name + ("@mpiexec" if target == "mpiexec" else "")
        rec = {"case": name + ("-" + series if series else ""), "trial": i, "signal": sig.name, "target": target, "label": label,
               "timing": "flush" if flush else "random", "command": command_text(case["args"], case["ranks"])}
        job = Job(self.fila, self.fila.argv(case["args"], case["ranks"]), d, logs + "_run0", mpi=mpi)
        if flush:
            delay = self.rng.uniform(0.2, 0.7) * ref_wall
        else:
            delay = self.rng.uniform(0.3, 0.95) * ref_wall
        rec["planned_s"] = round(delay, 3)
        finished_first = False
        while job.elapsed() < delay:
            if job.p.poll() is not None:
                finished_first = True
                break
            time.sleep(0.005)
        ranks = job.ranks() if mpi else []
        if flush and not finished_first:
            base_sig = flushing_signature(d)
            fired = False
            while job.p.poll() is None:
                now = flushing_signature(d)
                if now != base_sig and now:
                    if mpi:
                        job.kill(sig, target, ranks)
                    else:
                        job.kill(sig, target)
                    fired = True
                    rec["flush_event"] = [(os.path.relpath(p, d), s) for p, s, _ in now][:4]
                    break
                base_sig = now
                time.sleep(0.0003)
            finished_first = not fired
        elif not finished_first:
            if mpi:
                ranks = job.ranks()
                job.kill(sig, target, ranks)
            else:
                job.kill(sig, target)
        rec["kill_s"] = round(job.elapsed(), 3)
        rc, timed_out, left = job.wait(600)
        rec["killed_rc"] = rc
        rec["killed_stderr_last"] = last_line(job.stderr())
        rec["finished_before_kill"] = finished_first
        rec["processes_left_after_kill"] = left
        rec["files_after_kill"] = listing(d)
        shutil.copytree(d, logs + "_after_kill")            # for a post-mortem of what the kill left
        try:                                                # was the work already done when the signal came?
            rec["complete_at_kill"] = bool(case["compare"](os.path.join(base, "ref"), logs + "_after_kill")[0])
        except Exception:                                   # noqa: BLE001 -- missing or partial files
            rec["complete_at_kill"] = False
        if finished_first:
            rec["exit_as_expected"] = None
        elif sig == signal.SIGKILL:
            rec["exit_as_expected"] = rc == -9
        elif target == "mpiexec":                           # Open MPI 4.1: 1 after forwarding SIGTERM
            rec["exit_as_expected"] = rc in (1, STOPPED) or (rc == 0 and rec["complete_at_kill"])
        else:                                               # 0 only if the signal came after the last work
            rec["exit_as_expected"] = rc == STOPPED or (rc == 0 and rec["complete_at_kill"])
        if "after_kill" in case:
            rec["checkpoint_check"] = case["after_kill"](os.path.join(base, "ref"), d)
        rec["unreadable_after_kill"] = unreadable(d)
        reruns = []
        while len(reruns) < MAX_RERUNS and (not reruns or reruns[-1]["rc"] != 0) and \
                not (finished_first and rc == 0 and not reruns):
            if reruns and reruns[-1]["rc"] == BUSY:
                time.sleep(2.0)
            r = run_to_end(self.fila, self.fila.argv(case["resume"], case["ranks"]), d,
                           logs + f"_run{len(reruns) + 1}", max(120.0, 10 * ref_wall), mpi=mpi)
            reruns.append({k: r[k] for k in ("rc", "wall_s", "timed_out", "stderr_last")})
            if r["leftover_processes"]:
                reruns[-1]["leftover_processes"] = r["leftover_processes"]
        rec["reruns"] = reruns
        rec["reruns_needed"] = len(reruns)
        ok = (reruns[-1]["rc"] == 0) if reruns else rc == 0
        rec["recovered"] = ok
        rec["failed_reruns"] = [r["stderr_last"] or f"rc {r['rc']}" for r in reruns if r["rc"] not in (0,)]
        if ok:
            eq, lost, detail = case["compare"](os.path.join(base, "ref"), d)
        else:
            eq, lost, detail = False, None, "not recovered"
            try:
                eq2, lost, detail2 = case["compare"](os.path.join(base, "ref"), d)
                detail += f" ({detail2})"
            except Exception as err:                                   # noqa: BLE001
                detail += f" ({err})"
        rec["bit_for_bit"] = bool(eq)
        rec["points_lost"] = lost
        rec["detail"] = detail
        rec["unreadable_final"] = unreadable(d)
        rec["leftovers_final"] = leftovers(d)
        return rec

    # truncated partial -----------------------------------------------------------------------------
    def truncated(self, name, case, ref_wall):
        base = os.path.join(self.workdir, name)
        d = fresh(os.path.join(base, "truncated"))
        logs = os.path.join(base, "logs", "truncated")
        partial = os.path.join(d, "F.h5.partial")
        rec = {"case": name, "command": command_text(case["args"], case["ranks"])}
        job = Job(self.fila, self.fila.argv(case["args"], case["ranks"]), d, logs + "_run0")
        target = self.rng.uniform(0.5, 0.8) * ref_wall
        while job.p.poll() is None and (job.elapsed() < target or not os.path.exists(partial)):
            time.sleep(0.01)
        job.kill(signal.SIGTERM, "process")
        rec["kill_s"] = round(job.elapsed(), 3)
        rc, _, _ = job.wait(600)
        rec["killed_rc"] = rc
        if not os.path.exists(partial):
            rec["error"] = f"no .partial after the kill (rc {rc})"
            return rec
        size = os.path.getsize(partial)
        with open(partial, "r+b") as fh:
            fh.truncate(size // 2)
        rec["partial_bytes"], rec["truncated_to"] = size, size // 2
        r = run_to_end(self.fila, self.fila.argv(case["resume"], case["ranks"]), d, logs + "_run1", 300)
        rec["truncated_rerun_rc"] = r["rc"]
        rec["truncated_rerun_message"] = r["stderr_last"]
        with open(logs + "_run1.err") as fh:
            rec["truncated_rerun_stderr_lines"] = len([l for l in fh.read().splitlines() if l.strip()])
        rec["refused_naming_file"] = r["rc"] != 0 and "F.h5.partial" in r["stderr_last"]
        rec["leftovers_after_refusal"] = [x for x in leftovers(d) if x != "F.h5.partial"]
        if os.path.exists(partial):
            os.remove(partial)
        r = run_to_end(self.fila, self.fila.argv(case["resume"], case["ranks"]), d, logs + "_run2",
                       max(120.0, 10 * ref_wall))
        rec["after_removal_rc"] = r["rc"]
        rec["after_removal_stderr_last"] = r["stderr_last"]
        eq, lost, detail = case["compare"](os.path.join(base, "ref"), d) if r["rc"] == 0 else (False, None, "failed")
        rec["after_removal_bit_for_bit"], rec["detail"] = bool(eq), detail
        rec["leftovers_final"] = leftovers(d)
        rec["ok"] = bool(rec["refused_naming_file"] and r["rc"] == 0 and eq)
        return rec


# ----------------------------------------------------------------------------------------------------
# fault test

def tally(trials):
    kills = [t for t in trials if not t["finished_before_kill"]]
    return {
        "trials": len(trials),
        "kills": len(kills),
        "finished_before_kill": len(trials) - len(kills),
        "flush_timed_kills": sum(t["timing"] == "flush" for t in kills),
        "exit_as_expected": sum(bool(t["exit_as_expected"]) for t in kills),
        "recovered": sum(t["recovered"] for t in trials),
        "bit_for_bit": sum(t["bit_for_bit"] for t in trials),
        "reruns": sum(t["reruns_needed"] for t in trials),
        "max_reruns": max([t["reruns_needed"] for t in trials] or [0]),
        "busy_reruns": sum(r["rc"] == BUSY for t in trials for r in t["reruns"]),
        "failed_reruns": sum(r["rc"] not in (0, BUSY) for t in trials for r in t["reruns"]),
        "unreadable_after_kill": sum(len(t["unreadable_after_kill"]) for t in trials),
        "unreadable_final": sum(len(t["unreadable_final"]) for t in trials),
        "points_lost": sum(t["points_lost"] or 0 for t in trials),
        "leftover_files": sum(len(t["leftovers_final"]) for t in trials if t["recovered"]),
    }


def print_table(trials, header=True, out=sys.stdout):
    head = (f"{'case':<11} {'#':>2} {'signal':<16} {'timing':<6} {'kill s':>6} {'rc':>4} {'exp':>3} "
            f"{'reruns':>6} {'b4b':>3} {'lost':>4} {'unread':>6} {'left':>4}  note")
    if header:
        print(head, file=out)
        print("-" * len(head), file=out)
    for t in trials:
        exp = "-" if t["exit_as_expected"] is None else "yes" if t["exit_as_expected"] else "NO"
        note = "; ".join(t["failed_reruns"])[:100] or ("finished before the kill" if t["finished_before_kill"] else "")
        if not t["bit_for_bit"] and not t["failed_reruns"]:
            note = (note + " " + t["detail"]).strip()
        if str(t.get("checkpoint_check", "")).startswith("TORN"):
            note = (note + "; checkpoint " + t["checkpoint_check"]).strip("; ")
        lost = "-" if t["points_lost"] is None else str(t["points_lost"])
        unread = f"{len(t['unreadable_after_kill'])}/{len(t['unreadable_final'])}"
        print(f"{t['case']:<11} {t['trial']:>2} {t['label']:<16} {t['timing']:<6} {t['kill_s']:>6.2f} "
              f"{t['killed_rc']:>4} {exp:>3} {t['reruns_needed']:>6} {'yes' if t['bit_for_bit'] else 'NO':>3} "
              f"{lost:>4} {unread:>6} {len(t['leftovers_final']):>4}  {note}", file=out, flush=True)


def fault_test(args, fila, rng, meta):
    h = Harness(fila, args.workdir, rng)
    per_case = max(1, int(round(args.kills / 4)))
    names = [c for c in CASES if not args.cases or c in args.cases]
    result = {"meta": meta, "per_case": per_case, "references": {}, "trials": [], "truncated": []}
    for name in names:
        case = CASES[name]
        print(f"== {name}: reference and control: {command_text(case['args'], case['ranks'])}", flush=True)
        ref = h.reference(name, case)
        result["references"][name] = ref
        if not ref["ok"]:
            print(f"   reference FAILED (rc {ref['rc']}): {ref['stderr_last']}", flush=True)
            continue
        print(f"   reference {ref['wall_s']:.2f} s, control {ref['control_wall_s']:.2f} s, control equal: "
              f"{ref['control_equal']} ({ref['control_detail']})", flush=True)
        for i in range(per_case):
            t = h.trial(name, case, i, ref["wall_s"])
            result["trials"].append(t)
            print_table([t], header=(i == 0))
        if name == "ivp" and args.ivp_sigkills:
            print(f"== ivp: {args.ivp_sigkills} more runs, each killed by SIGKILL at a random moment", flush=True)
            for i in range(args.ivp_sigkills):
                t = h.trial(name, case, 100 + i, ref["wall_s"], series="sigkill")
                result["trials"].append(t)
                print_table([t], header=(i == 0))
        if name in ("ivp", "continue-1"):
            tr = h.truncated(name, case, ref["wall_s"])
            result["truncated"].append(tr)
            print(f"   truncated partial: rerun rc {tr.get('truncated_rerun_rc')}: "
                  f"{tr.get('truncated_rerun_message', tr.get('error'))!r}; after removal rc "
                  f"{tr.get('after_removal_rc')}, bit for bit {tr.get('after_removal_bit_for_bit')}", flush=True)
    by = {}
    for t in result["trials"]:
        by.setdefault(t["case"], {}).setdefault(t["label"], []).append(t)
    result["by_case_signal"] = {c: {s: tally(ts) for s, ts in d.items()} for c, d in by.items()}
    result["by_case"] = {c: tally([t for t in result["trials"] if t["case"] == c]) for c in by}
    result["totals"] = tally(result["trials"])
    result["totals"]["truncated_cases_ok"] = sum(bool(t.get("ok")) for t in result["truncated"])
    result["totals"]["truncated_cases"] = len(result["truncated"])
    result["totals"]["references_failed"] = [n for n, r in result["references"].items() if not r["ok"]]
    print("\nall runs:")
    print_table(result["trials"])
    print("\nper case:")
    for c, s in result["by_case"].items():
        print(f"  {c:<11} {s}")
    print("\ntotals:", json.dumps(result["totals"]))
    return result


# ----------------------------------------------------------------------------------------------------
# contention

CONT_SWEEP_ARGS = ["sweep", "-fil_f", "5:50:5", "-fil_kappa0", "0", "-sweep_t_min", "2", "-sweep_window", "1",
                   "-sweep_check", "1", "-sweep_t_max", "4", "-o", "F.h5"]
CONT_IVP_ARGS = ["ivp", "-fil_f", "40", "-ivp_t_final", "8", "-ivp_dt", "0.002", "-ivp_output_dt", "0.02", "-o", "F.h5"]
CONT_CONT_ARGS = [a for a in CONT1_ARGS if a != "-quiet"]


def point_lines(text):
    """{point index: count} of the sweep's '[rank r] point k:' lines."""
    import re
    counts = {}
    for m in re.finditer(r"^\[rank (\d+)\] point (\d+):", text, re.M):
        counts[int(m.group(2))] = counts.get(int(m.group(2)), 0) + 1
    return counts


def check_sweep_folder(d, n):
    folder = os.path.join(d, "F.h5.points")
    files = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
    points = [f for f in files if f.endswith(".h5")]
    incomplete = []
    for f in points:
        try:
            with h5py.File(os.path.join(folder, f), "r") as fh:
                if not bool(fh.attrs.get("complete")) or len(fh["trajectory/t"]) == 0:
                    incomplete.append(f)
        except OSError:
            incomplete.append(f + " (unreadable)")
    try:
        with h5py.File(os.path.join(d, "F.h5"), "r") as fh:
            map_rows, map_complete = len(fh["label"]), bool(fh.attrs.get("complete"))
    except (OSError, KeyError):
        map_rows, map_complete = 0, False
    return {"point_files": len(points), "expected": n, "incomplete_point_files": incomplete, "map_rows": map_rows,
            "map_complete": map_complete, "leftovers": leftovers(d), "unreadable": unreadable(d)}


def contention_sweep8(fila, workdir):
    d = fresh(os.path.join(workdir, "sweep8"))
    logs = os.path.join(workdir, "logs")
    r = run_to_end(fila, fila.argv(CONT_SWEEP_ARGS, 8), d, os.path.join(logs, "sweep8"), 900, mpi=True)
    with open(os.path.join(logs, "sweep8.out")) as fh:
        counts = point_lines(fh.read())
    rec = {"test": "sweep, 8 ranks, 10 points", "command": command_text(CONT_SWEEP_ARGS, 8), "rc": r["rc"],
           "wall_s": r["wall_s"], "stderr_last": r["stderr_last"], "computed": counts,
           "computed_twice": sorted(k for k, c in counts.items() if c > 1),
           "not_computed": sorted(set(range(10)) - set(counts)), **check_sweep_folder(d, 10)}
    rec["ok"] = (r["rc"] == 0 and not rec["computed_twice"] and not rec["not_computed"] and rec["point_files"] == 10
                 and not rec["incomplete_point_files"] and rec["map_rows"] == 10 and rec["map_complete"]
                 and not rec["leftovers"] and not rec["unreadable"])
    return rec


def contention_sweep_two_jobs(fila, workdir):
    d = fresh(os.path.join(workdir, "sweep2x4"))
    logs = os.path.join(workdir, "logs")
    a = Job(fila, fila.argv(CONT_SWEEP_ARGS, 4), d, os.path.join(logs, "sweep2x4_a"), mpi=True)
    time.sleep(0.5)
    b = Job(fila, fila.argv(CONT_SWEEP_ARGS, 4), d, os.path.join(logs, "sweep2x4_b"), mpi=True)
    while a.p.poll() is None or b.p.poll() is None:
        a.ranks(), b.ranks()
        time.sleep(0.2)
    ra, _, _ = a.wait(900)
    rb, _, _ = b.wait(900)
    ca, cb = point_lines(a.stdout()), point_lines(b.stdout())
    both = {k: ca.get(k, 0) + cb.get(k, 0) for k in set(ca) | set(cb)}
    rec = {"test": "sweep, two 4-rank jobs 0.5 s apart, 10 points", "command": command_text(CONT_SWEEP_ARGS, 4),
           "rc": [ra, rb], "stderr_last": [last_line(a.stderr()), last_line(b.stderr())],
           "computed_by": [sorted(ca), sorted(cb)], "computed_twice": sorted(k for k, c in both.items() if c > 1),
           "not_computed": sorted(set(range(10)) - set(both)), **check_sweep_folder(d, 10)}
    rec["ok"] = (set(rec["rc"]) <= {0, BUSY} and 0 in rec["rc"] and not rec["computed_twice"]
                 and not rec["not_computed"] and rec["point_files"] == 10 and not rec["incomplete_point_files"]
                 and rec["map_complete"] and not rec["leftovers"] and not rec["unreadable"])
    return rec


def contention_pair(fila, workdir, name, args, compare, ref_dir, locking, repeat):
    tag = f"{name}_{'nolock' if locking == 'FALSE' else 'lockunset'}_{repeat}"
    d = fresh(os.path.join(workdir, tag))
    logs = os.path.join(workdir, "logs")
    env = dict(fila.env)
    if locking is not None:
        env["HDF5_USE_FILE_LOCKING"] = locking
    a = Job(fila, fila.argv(args), d, os.path.join(logs, tag + "_a"), env=env)
    time.sleep(0.5)
    b = Job(fila, fila.argv(args), d, os.path.join(logs, tag + "_b"), env=env)
    ra, _, _ = a.wait(900)
    rb, _, _ = b.wait(900)
    outs = {"first": (ra, a.stdout(), a.stderr()), "second": (rb, b.stdout(), b.stderr())}
    rec = {"test": f"{name}: two jobs 0.5 s apart on one -o", "command": "fila " + " ".join(args),
           "HDF5_USE_FILE_LOCKING": locking if locking is not None else "(unset)", "rc_first": ra, "rc_second": rb}
    busy = [k for k, (rc, _, _) in outs.items() if rc == BUSY]
    done = [k for k, (rc, _, _) in outs.items() if rc == 0]
    rec["finished"], rec["busy"] = done, busy
    if busy:
        rc, so, se = outs[busy[0]]
        lines = [l for l in se.splitlines() if l.strip()]
        rec["busy_message"] = lines[-1] if lines else ""
        rec["busy_stderr_lines"] = len(lines)
        msg = rec["busy_message"]
        rec["names_holder"] = ("pid" in msg and socket.gethostname() in msg and ".claim" in msg)
        rec["busy_printed_wrote"] = "wrote" in so + se
    rec["finisher_printed_wrote"] = [k for k in done if "wrote" in outs[k][1]]
    rec["unreadable"] = unreadable(d)
    rec["leftovers"] = leftovers(d)
    eq, _, detail = compare(ref_dir, d) if os.path.exists(os.path.join(d, "F.h5")) else (False, None, "F.h5 missing")
    rec["equal_to_reference"], rec["detail"] = bool(eq), detail
    rec["ok"] = (ra == 0 and rb == BUSY and rec.get("busy_stderr_lines") == 1 and rec.get("names_holder")
                 and not rec.get("busy_printed_wrote") and not rec["unreadable"] and not rec["leftovers"] and eq)
    return rec


def contention_test(args, fila, meta):
    workdir = fresh(os.path.join(args.workdir, "contention"))
    os.makedirs(os.path.join(workdir, "logs"))
    result = {"meta": meta, "tests": []}
    print("== (a) sweep on 8 ranks", flush=True)
    rec = contention_sweep8(fila, workdir)
    result["tests"].append(rec)
    print("  ", json.dumps({k: rec[k] for k in ("rc", "wall_s", "computed_twice", "not_computed", "point_files",
                                                 "map_rows", "map_complete", "leftovers", "ok")}), flush=True)
    print("== (a2) sweep, two 4-rank jobs 0.5 s apart", flush=True)
    rec = contention_sweep_two_jobs(fila, workdir)
    result["tests"].append(rec)
    print("  ", json.dumps({k: rec[k] for k in ("rc", "computed_by", "computed_twice", "not_computed", "map_complete",
                                                 "leftovers", "ok")}), flush=True)
    refs = {}
    for name, a, cmp in (("ivp", CONT_IVP_ARGS, compare_ivp), ("continue", CONT_CONT_ARGS, compare_branches(["F.h5"]))):
        ref = fresh(os.path.join(workdir, f"ref_{name}"))
        r = run_to_end(fila, fila.argv(a), ref, os.path.join(workdir, "logs", f"ref_{name}"), 900)
        refs[name] = (a, cmp, ref, r)
        result.setdefault("references", {})[name] = {"command": "fila " + " ".join(a), "rc": r["rc"],
                                                     "wall_s": r["wall_s"], "stderr_last": r["stderr_last"]}
        print(f"== reference {name}: rc {r['rc']}, {r['wall_s']:.1f} s", flush=True)
    print("== (b) two jobs on one output", flush=True)
    for repeat in range(args.repeats):
        for name, (a, cmp, ref, r) in refs.items():
            for locking in ("FALSE", None):
                rec = contention_pair(fila, workdir, name, a, cmp, ref, locking, repeat)
                result["tests"].append(rec)
                print(f"   {name:<8} HDF5_USE_FILE_LOCKING={rec['HDF5_USE_FILE_LOCKING']:<8} rc {rec['rc_first']}/"
                      f"{rec['rc_second']}  equal {rec['equal_to_reference']}  ok {rec['ok']}  "
                      f"{rec.get('busy_message', '')!r}", flush=True)
    result["totals"] = {"tests": len(result["tests"]), "ok": sum(bool(t["ok"]) for t in result["tests"]),
                        "failed": [t["test"] + (f" [{t.get('HDF5_USE_FILE_LOCKING')}]" if "HDF5_USE_FILE_LOCKING" in t
                                                else "") for t in result["tests"] if not t["ok"]]}
    print("\ntotals:", json.dumps(result["totals"]))
    return result


# ----------------------------------------------------------------------------------------------------
# storage: full disks, suspended jobs, changed bytes, outputs that are inputs

ERRNOS = {"ENOSPC": 28, "EDQUOT": 122, "EIO": 5}
N10 = ["-fil_N", "10"]
# command -> (arguments before -o F.h5, the flag that resumes it or None); the torus case's start file
# (START) is made by storage_test
STORAGE_CASES = {
    "ivp": (["ivp", *N10, "-fil_f", "40", "-ivp_t_final", "1", "-ivp_dt", "0.002", "-ivp_output_dt", "0.02"],
            "-ivp_resume"),
    "continue": (["continue", *N10, "-fil_kappa0", KAPPA, "-fil_f", "0", "-cont_end", "10", "-cont_ds_max", "0.5"],
                 None),
    "sweep": (["sweep", *N10, "-fil_f", "10,20,30", "-sweep_t_max", "3", "-sweep_t_min", "1", "-sweep_window", "0.5",
               "-sweep_check", "0.25"], None),
    "spectrum": (["spectrum", *N10, "-fil_f", "0:30:10"], None),
    "bisect": (["bisect", *N10, "-fil_f", "60", "-bisect_a", "upright", "-bisect_b", "START", "-bisect_horizon", "3",
                "-bisect_window", "1", "-bisect_delta", "1e-2", "-bisect_segment", "0.2", "-bisect_time", "0.4",
                "-bisect_orbit", "false"], "-bisect_resume"),
    "torus": (["torus", "-fil_f", "138", "-torus_init_file", "START", "-torus_nodes", "5", "-torus_tail_max", "0.5",
               "-torus_stability", "0", "-cont_ds", "0.01", "-cont_end", "139", "-cont_max_points", "2"], None),
}
# under mpiexec, commands whose ranks share one output that rank 0 writes: an array's IVP, a branch on 2
# ranks (its segments shared), an orbit in 2 segments, the torus's nodes: their reference, trial and
# rerun on 2 ranks (the parts of a product are summed in another order than on one); START files made by
# storage_starts
SHARED_CASES = {
    "ivp-array": (["ivp", *N10, "-fil_f", "40", "-array_layout", "line", "-array_count", "2", "-array_spacing", "11",
                   "-ivp_t_final", "0.3", "-ivp_output_dt", "0.01"], "-ivp_resume"),
    "continue-shared": (["continue", *N10, "-fil_f", "35.3", "-cont_branch", "periodic", "-cont_init_file", "START",
                         "-cont_special", "0", "-cont_hopf_mode", "rotating", "-cont_end", "40", "-cont_max_points",
                         "5", "-orbit_steps", "60", "-orbit_segments", "2", "-cont_ranks_per_branch", "2"], None),
    "orbit": (["orbit", *N10, "-fil_f", "35.4", "-orbit_init_file", "START", "-orbit_steps", "60", "-orbit_segments",
               "2"], None),
    "torus-2ranks": STORAGE_CASES["torus"],
}
VARYING = ("wall_s", "point_file")       # a phase map's wall times and paths: no two runs alike


def storage_starts(fila, workdir):
    """{case: its START file}: bisect's in-plane bent end (N = 10, f = 60); for the torus, 3 tau of an
    IVP on QP1 at f = 138 (tests/data); for the shared branch, the steady branch through its Hopf point
    (N = 10, f = 35.297), and for the orbit, 3 points of the whirling orbits' branch from there."""
    sys.path.insert(0, os.path.dirname(fila.code_dir))
    from fila_petsc.model.filament import Filament
    from fila_petsc.model.params import FilamentParams
    fil = Filament(FilamentParams(N=10, f=60.0))
    w = np.zeros(fil.ndof)
    w[1::3] = 0.05
    bent = os.path.join(workdir, "bent.npy")
    np.save(bent, fil.perturb(fil.upright(), w))
    qp1 = os.path.join(workdir, "qp1.h5")
    run_to_end(fila, fila.argv(["ivp", "-fil_f", "138", "-ivp_init", "file", "-ivp_init_file",
                                os.path.join(REPO, "tests", "data", "qp1_k0_f138_state.npy"), "-ivp_perturb", "0",
                                "-ivp_t_final", "3", "-ivp_output_dt", "0.002", "-quiet", "-o", qp1]),
               workdir, os.path.join(workdir, "qp1"), 600)
    steady, whirl = os.path.join(workdir, "steady.h5"), os.path.join(workdir, "whirl.h5")
    run_to_end(fila, fila.argv(["continue", *N10, "-fil_f", "30", "-cont_end", "40", "-quiet", "-o", steady]),
               workdir, os.path.join(workdir, "steady"), 600)
    branch, _ = SHARED_CASES["continue-shared"]
    branch = [steady if a == "START" else a for a in branch[:branch.index("-cont_max_points")]]
    run_to_end(fila, fila.argv(branch + ["-cont_max_points", "3", "-quiet", "-o", whirl]), workdir,
               os.path.join(workdir, "whirl"), 600)
    return {"bisect": bent, "torus": qp1, "torus-2ranks": qp1, "continue-shared": steady, "orbit": whirl}


def storage_args(name, starts):
    args, resume = {**STORAGE_CASES, **SHARED_CASES}[name]
    return [starts.get(name, a) if a == "START" else a for a in args] + ["-quiet", "-o", "F.h5"], resume


def build_full_disk(workdir):
    lib = os.path.join(workdir, "full_disk.so")
    subprocess.run(["cc", "-shared", "-fPIC", "-O1", "-o", lib, os.path.join(REPO, "tests", "full_disk.c"), "-ldl"],
                   check=True)
    return lib


def full_disk_env(fila, lib, folder, budget, code=28, report=None, files=None, log=None):
    """The preloaded disk under `folder` (tests/full_disk.c); files: only the files whose name matches this
    pattern count and fail; log: where each write that counts is logged."""
    env = dict(fila.env, LD_PRELOAD=lib, FULL_DISK_DIR=folder, FULL_DISK_BYTES=str(budget), FULL_DISK_ERRNO=str(code))
    for name, value in (("REPORT", report), ("FILES", files), ("LOG", log)):
        if value:
            env[f"FULL_DISK_{name}"] = value
    return env


def datasets_of(path):
    out = {}
    with h5py.File(path, "r") as fh:
        fh.visititems(lambda name, node: out.__setitem__(name, node[()]) if isinstance(node, h5py.Dataset)
                      and name not in VARYING else None)
    return out


def same_file_data(a, b):
    da, db = datasets_of(a), datasets_of(b)
    return sorted(da) == sorted(db) and all(
        np.array_equal(da[k], db[k], equal_nan=np.asarray(da[k]).dtype.kind in "fc") for k in da)


def results_in(folder):
    return sorted(os.path.relpath(p, folder) for p in walk(folder) if p.endswith(".h5"))


def same_results(ref, got):
    """Every finished file of `ref` is in `got` with the same datasets, bit for bit, and no other."""
    names = results_in(ref)
    return names == results_in(got) and all(same_file_data(os.path.join(ref, n), os.path.join(got, n)) for n in names)


def complete_and_wrong(ref, got, grows=False):
    """Files of `got` that say they are complete (or are finished point files) but differ from `ref`'s;
    grows: the output holds every point so far (a torus file): its points must be the reference's first."""
    wrong = []
    for name in results_in(got):
        path, theirs = os.path.join(got, name), os.path.join(ref, name)
        try:
            with h5py.File(path, "r") as fh:
                done = bool(fh.attrs.get("complete", True))
        except OSError:
            continue
        if grows and name == "F.h5":
            mine, whole = datasets_of(path), datasets_of(theirs)
            if not all(k in whole and np.array_equal(mine[k], whole[k]) for k in mine if k.startswith("points/")):
                wrong.append(name)
        elif done and not (os.path.exists(theirs) and same_file_data(theirs, path)):
            wrong.append(name)
    return wrong


def one_line_naming(stderr, errname):
    lines = [l for l in stderr.splitlines() if l.strip()]
    return (len(lines) == 1 and "Traceback" not in stderr and f": {errname} (" in lines[0] and "F.h5" in lines[0],
            lines[-1] if lines else "")


def disk_trial(fila, lib, workdir, name, starts, need, errname, when, ranks=None, rerun_ranks=None):
    """The disk full (or failing) at the start or half way through the bytes the command writes (on
    `ranks` ranks: each rank's writes counted on their own); then a rerun with room (on `rerun_ranks`),
    which must end as the reference."""
    args, resume = storage_args(name, starts)
    base = os.path.join(workdir, name)
    tag = f"{errname}_{when}" + (f"_{ranks}ranks" if ranks else "")
    d = fresh(os.path.join(base, tag))
    budget = 0 if when == "start" else need // 2
    env = full_disk_env(fila, lib, d, budget, ERRNOS[errname])
    r = run_to_end(fila, fila.argv(args, ranks), d, os.path.join(base, tag), 600, env=env, mpi=bool(ranks))
    with open(os.path.join(base, f"{tag}.err")) as fh:
        stderr = fh.read()
    if ranks:      # mpiexec's own note of a non-zero exit aside; no rank aborted
        one_line, message = one_line_naming("\n".join(l for l in stderr.splitlines() if l.startswith("fila")),
                                            errname)
        # the note says 'terminated normally' only where rank 0 exited past the barrier every rank reaches;
        # an aborting rank's MPI_ABORT banner can be lost as the others are killed
        one_line = one_line and "MPI_ABORT" not in stderr and "terminated normally" in stderr
    else:
        one_line, message = one_line_naming(stderr, errname)
    # sweep and spectrum keep their finished point files, a torus file every point so far: no .partial
    rec = {"test": f"{name}: {errname} {when}" + (f" on {ranks} ranks" if ranks else ""), "rc": r["rc"],
           "one_line": one_line, "message": message,
           "left": [f for f in leftovers(d) if not f.endswith(".partial")], "renamed": os.path.exists(
               os.path.join(d, "F.h5")) and name not in ("sweep", "spectrum", "torus", "torus-2ranks"),
           "complete_and_wrong": complete_and_wrong(os.path.join(base, "ref"), d, grows=name.startswith("torus")),
           "unreadable": unreadable(d, whole=True)}
    rerun = args + ([resume] if resume else [])
    r2 = run_to_end(fila, fila.argv(rerun, rerun_ranks), d, os.path.join(base, f"{tag}_rerun"), 600,
                    mpi=bool(rerun_ranks))
    rec["rerun_rc"], rec["rerun_message"] = r2["rc"], r2["stderr_last"]
    rec["bit_for_bit"] = r2["rc"] == 0 and same_results(os.path.join(base, "ref"), d)
    rec["left_after_rerun"] = leftovers(d)
    rec["ok"] = (r["rc"] == 1 and one_line and not rec["left"] and not rec["renamed"] and not rec["complete_and_wrong"]
                 and not rec["unreadable"] and rec["bit_for_bit"] and not rec["left_after_rerun"])
    return rec


# runs whose .partial grows at many flushes: a branch at every point, an IVP whose frames fill their first
# chunk of 64 and take a second
GROWING = {"ivp": (["ivp", *N10, "-fil_f", "40", "-ivp_t_final", "3", "-ivp_dt", "0.002", "-ivp_output_dt", "0.02",
                    "-quiet", "-o", "F.h5"], "-ivp_resume"),
           "continue": (storage_args("continue", {})[0], None)}
WINDOW = 12        # writes before the superblock's, and it: one whole flush of a branch point or of a new chunk


def metadata_flush(writes):
    """The indices of the WINDOW writes that end with the superblock's (offset 0) in the first flush past a
    third of the run that makes the file longer (new chunks or objects, the metadata pointing to them, the
    superblock recording the file's new end)."""
    end = 0
    for k, (offset, size) in enumerate(writes):
        if offset + size > end and k > len(writes) // 3:
            superblock = next(j for j in range(k, len(writes)) if writes[j][0] == 0)
            return range(superblock - WINDOW + 1, superblock + 1)
        end = max(end, offset + size)
    return range(0)


def metadata_trials(fila, lib, workdir, name):
    """EIO at each write of one whole flush that makes the .partial longer (its metadata among them), the
    disk failed from there on (only the .partial's writes counted and failed): each run must exit 1 with one
    line naming the .partial and EIO, leave the .partial alone and readable in full, and its rerun must end
    bit for bit as an unfaulted run."""
    args, resume = GROWING[name]
    base = fresh(os.path.join(workdir, "metadata", name))
    ref = fresh(os.path.join(base, "ref"))
    log = os.path.join(base, "writes")
    run_to_end(fila, fila.argv(args), ref, os.path.join(base, "ref"), 600,
               env=full_disk_env(fila, lib, ref, 10 ** 15, files="F.h5.partial", log=log))
    with open(log) as fh:
        writes = [tuple(map(int, line.split())) for line in fh]
    for k in metadata_flush(writes):
        d = fresh(os.path.join(base, f"w{k}"))
        env = full_disk_env(fila, lib, d, sum(size for _, size in writes[:k]), ERRNOS["EIO"], files="F.h5.partial")
        r = run_to_end(fila, fila.argv(args), d, os.path.join(base, f"w{k}"), 600, env=env)
        with open(os.path.join(base, f"w{k}.err")) as fh:
            one_line, message = one_line_naming(fh.read(), "EIO")
        rec = {"test": f"{name}: EIO at write {k} of {len(writes)} (offset {writes[k][0]}, {writes[k][1]} bytes), "
                       "inside a flush that makes the .partial longer", "rc": r["rc"],
               "one_line": one_line and "F.h5.partial:" in message, "message": message, "files": sorted(os.listdir(d)),
               "unreadable": unreadable(d, whole=True)}
        r2 = run_to_end(fila, fila.argv(args + ([resume] if resume else [])), d, os.path.join(base, f"w{k}_rerun"), 600)
        rec["rerun_rc"], rec["rerun_message"] = r2["rc"], r2["stderr_last"]
        rec["bit_for_bit"] = r2["rc"] == 0 and same_results(ref, d)
        rec["left_after_rerun"] = leftovers(d)
        rec["ok"] = (r["rc"] == 1 and rec["one_line"] and rec["files"] == ["F.h5.partial"] and not rec["unreadable"]
                     and rec["bit_for_bit"] and not rec["left_after_rerun"])
        yield rec


def good_copy_trial(fila, lib, workdir, name, starts, errname):
    """The disk fails (or is full) under the .partial's first last good copy: exit 1, one line naming the copy
    and the errno, the .partial alone left and readable in full, the rerun bit for bit."""
    args, resume = storage_args(name, starts)
    d = fresh(os.path.join(workdir, "good_copy", f"{name}_{errname}"))
    logs = os.path.join(workdir, "good_copy", f"{name}_{errname}")
    env = full_disk_env(fila, lib, d, 0, ERRNOS[errname], files="F.h5.partial.good.tmp.*")
    r = run_to_end(fila, fila.argv(args), d, logs, 600, env=env)
    with open(logs + ".err") as fh:
        one_line, message = one_line_naming(fh.read(), errname)
    rec = {"test": f"{name}: {errname} under the first last good copy", "rc": r["rc"],
           "one_line": one_line and "F.h5.partial.good:" in message, "message": message,
           "files": sorted(os.listdir(d)), "unreadable": unreadable(d, whole=True)}
    r2 = run_to_end(fila, fila.argv(args + ([resume] if resume else [])), d, logs + "_rerun", 600)
    rec["rerun_rc"], rec["bit_for_bit"] = r2["rc"], r2["rc"] == 0 and same_results(os.path.join(workdir, name, "ref"), d)
    rec["left_after_rerun"] = leftovers(d)
    rec["ok"] = (r["rc"] == 1 and rec["one_line"] and rec["files"] == ["F.h5.partial"] and not rec["unreadable"]
                 and rec["bit_for_bit"] and not rec["left_after_rerun"])
    return rec


def suspension_trial(fila, workdir, name, starts, locking, ranks=None):
    """A job SIGSTOPped after a few frames or points (on `ranks` ranks: mpiexec and every rank), its
    claim's heartbeat aged past the staleness limit, a second job on the same -o (resuming it, on as many
    ranks), then the first woken: it must stop (75 on every rank, one line) without writing; the output
    must end as the reference."""
    sys.path.insert(0, os.path.dirname(fila.code_dir))
    from fila_petsc.io.claims import STALE_S
    args, resume = storage_args(name, starts)
    rerun = args + ([resume] if resume else [])
    tag = f"{name}_{'nolock' if locking == 'FALSE' else 'lock'}"
    base = os.path.join(workdir, "suspend")
    os.makedirs(base, exist_ok=True)
    d = fresh(os.path.join(base, tag))
    env = dict(fila.env, HDF5_USE_FILE_LOCKING=locking)
    partial = os.path.join(d, "F.h5.partial")
    first = Job(fila, fila.argv(args, ranks), d, os.path.join(base, tag + "_first"), env=env, mpi=bool(ranks))
    frames, points = (10, 2) if ranks else (20, 3)          # the shared cases are shorter
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            with h5py.File(partial, "r", locking=False) as fh:
                if (len(fh["trajectory/t"]) >= frames) if "trajectory" in fh else int(fh.attrs["points_done"]) >= points:
                    break
        except (OSError, KeyError, RuntimeError):
            pass
        time.sleep(0.02)
    whole = "all" if ranks else "process"
    first.kill(signal.SIGSTOP, whole)
    then = time.time() - STALE_S - 60
    os.utime(os.path.join(d, "F.h5.claim"), (then, then))
    second = run_to_end(fila, fila.argv(rerun, ranks), d, os.path.join(base, tag + "_second"), 600, env=env,
                        mpi=bool(ranks))
    first.kill(signal.SIGCONT, whole)
    rc1, timed_out, _ = first.wait(300)
    said = [line for line in first.stderr().splitlines() if line.startswith("fila")]
    rec = {"test": f"{name}: suspended past the claim's limit, HDF5_USE_FILE_LOCKING={locking}"
                   + (f", {ranks} ranks" if ranks else ""), "rc_first": rc1,
           "first_message": last_line(first.stderr()), "rc_second": second["rc"],
           "second_message": second["stderr_last"]}
    if second["rc"] != 0:               # the .partial held locked by the suspended job: a third run finishes
        third = run_to_end(fila, fila.argv(rerun, ranks), d, os.path.join(base, tag + "_third"), 600, env=env,
                           mpi=bool(ranks))
        rec["rc_third"] = third["rc"]
    rec["equal_to_reference"] = same_results(os.path.join(workdir, name, "ref"), d)
    rec["leftovers"] = leftovers(d)
    in_use = "in use by another process" in second["stderr_last"] and "damaged" not in second["stderr_last"]
    together = not timed_out and "MPI_ABORT" not in first.stderr() and len(said) == 1
    rec["ok"] = (rc1 == BUSY and "no longer this job's" in rec["first_message"] and together
                 and rec["equal_to_reference"] and not rec["leftovers"]
                 and (second["rc"] == 0 if locking == "FALSE" else second["rc"] in (0, BUSY) and (second["rc"] == 0 or in_use)))
    return rec


def flip_dataset(path, dataset, count=64):
    """Random bytes over the middle of a dataset's first chunk, behind HDF5's back."""
    with h5py.File(path, "r") as fh:
        info = fh[dataset].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2 - count // 2)
        fh.write(np.random.default_rng(5).integers(0, 256, count, dtype=np.uint8).tobytes())


def flipped_trial(fila, workdir, kind, starts):
    """Bytes changed in one kind of file, then the run that would keep or read it: refused naming the file
    (and the dataset), nothing renamed complete with the changed bytes."""
    d = fresh(os.path.join(workdir, "flipped", kind.replace(" ", "_")))
    ivp, _ = storage_args("ivp", starts)
    branch, _ = storage_args("continue", starts)
    sweep, _ = storage_args("sweep", starts)
    spectrum, _ = storage_args("spectrum", starts)
    logs = os.path.join(d, "log")
    stop_after = {"ivp.partial": (ivp, "trajectory/q"), "branch.partial": (branch, "points/000000/q")}
    if kind in stop_after:
        args, dataset = stop_after[kind]
        job = Job(fila, fila.argv(args), d, logs + "_stopped")
        target = os.path.join(d, "F.h5.partial")
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                with h5py.File(target, "r", locking=False) as fh:
                    if (len(fh["trajectory/t"]) >= 30) if kind == "ivp.partial" else int(fh.attrs["points_done"]) >= 3:
                        break
            except (OSError, KeyError, RuntimeError):
                pass
            time.sleep(0.02)
        job.kill(signal.SIGTERM, "process")
        job.wait(120)
        rerun = args + (["-ivp_resume"] if kind == "ivp.partial" else [])
    else:
        args, dataset, rel, rerun = {
            "ivp": (ivp, "trajectory/q", "F.h5", ivp),
            "branch": (branch, "points/000000/q", "F.h5", branch),
            "sweep point": (sweep, "trajectory/q", "F.h5.points/p00000.h5", sweep),
            "spectrum point": (spectrum, "q", "F.h5.points/p00000.h5", spectrum),
            "start file": (ivp, "trajectory/q", "F.h5", ivp[:-1] + ["G.h5", "-ivp_init", "file", "-ivp_init_file",
                                                                      "F.h5"]),
        }[kind]
        run_to_end(fila, fila.argv(args), d, logs + "_made", 600)
        target = os.path.join(d, rel)
        if kind == "spectrum point":
            dataset = "points/000000/q"
    flip_dataset(target, dataset)
    r = run_to_end(fila, fila.argv(rerun), d, logs + "_rerun", 600)
    named = os.path.basename(target) in r["stderr_last"]
    renamed = os.path.exists(os.path.join(d, "F.h5")) and kind.endswith(".partial")
    rec = {"test": f"bytes changed in a {kind} file ({dataset})", "rc": r["rc"], "message": r["stderr_last"],
           "names_file": named, "renamed_complete": renamed}
    rec["ok"] = r["rc"] in (1, 2) and named and ("checksum" in r["stderr_last"] or kind == "start file") and not renamed
    return rec


def output_is_input_trial(fila, workdir, name, starts):
    """-o naming the command's start file (or -summary naming -o): refused before any work, exit 2, one line,
    the file unchanged."""
    d = fresh(os.path.join(workdir, "same", name.replace(" ", "_")))
    ivp, _ = storage_args("ivp", starts)
    run_to_end(fila, fila.argv(ivp), d, os.path.join(d, "log_start"), 600)
    start = os.path.join(d, "F.h5")
    with open(start, "rb") as fh:
        before = fh.read()
    args = {"ivp -summary": ivp + ["-summary", "F.h5"],
            "ivp": ivp + ["-ivp_init", "file", "-ivp_init_file", "F.h5"],
            "continue": ["continue", *N10, "-cont_init_file", "F.h5", "-cont_end", "3", "-o", "F.h5"],
            "orbit": ["orbit", *N10, "-orbit_init_file", "F.h5", "-o", "F.h5"],
            "spectrum": ["spectrum", *N10, "-steady_init", "file", "-steady_init_file", "F.h5", "-o", "F.h5"],
            "sweep": ["sweep", *N10, "-fil_f", "1,2", "-ivp_init", "file", "-ivp_init_file", "F.h5", "-o", "F.h5"],
            "bisect": ["bisect", *N10, "-bisect_a", "F.h5", "-bisect_b", "arc", "-o", "F.h5"],
            "torus": ["torus", *N10, "-torus_init_file", "F.h5", "-o", "F.h5"]}[name]
    r = run_to_end(fila, fila.argv(args), d, os.path.join(d, "log"), 120)
    with open(start, "rb") as fh:
        unchanged = fh.read() == before
    lines = [l for l in open(os.path.join(d, "log.err")).read().splitlines() if l.strip()]
    rec = {"test": f"{name}: an output that is an input", "rc": r["rc"], "message": r["stderr_last"],
           "unchanged": unchanged}
    rec["ok"] = r["rc"] == 2 and len(lines) == 1 and "F.h5" in lines[0] and unchanged
    return rec


def storage_test(args, fila, meta):
    workdir = fresh(os.path.join(args.workdir, "storage"))
    lib = build_full_disk(workdir)
    starts = storage_starts(fila, workdir)
    result = {"meta": meta, "tests": [], "references": {}}

    def add(rec):
        result["tests"].append(rec)
        print(f"   {'ok  ' if rec['ok'] else 'FAIL'} {rec['test']}: rc {rec.get('rc', rec.get('rc_first'))}"
              f"{'/' + str(rec['rc_second']) if 'rc_second' in rec else ''}; "
              f"{rec.get('message') or rec.get('first_message', '')!r}", flush=True)

    def reference(name, ranks=None):
        """The bytes the case's reference run writes (on `ranks` ranks), or None if it failed."""
        a, _ = storage_args(name, starts)
        base = fresh(os.path.join(workdir, name))
        ref = fresh(os.path.join(base, "ref"))
        report = os.path.join(base, "need")
        r = run_to_end(fila, fila.argv(a, ranks), ref, os.path.join(base, "ref"), 900,
                       env=full_disk_env(fila, lib, ref, 10 ** 15, report=report), mpi=bool(ranks))
        need = int(open(report).read()) if os.path.exists(report) else 0
        result["references"][name] = {"command": command_text(a, ranks), "rc": r["rc"], "wall_s": r["wall_s"],
                                      "bytes_written": need}
        print(f"   reference {name}: rc {r['rc']}, {r['wall_s']:.1f} s, {need} bytes written", flush=True)
        return need if r["rc"] == 0 else None

    print("== disk full or failing, at the start and half way", flush=True)
    for name in STORAGE_CASES:
        need = reference(name)
        if need is None:
            continue
        add(disk_trial(fila, lib, workdir, name, starts, need, "ENOSPC", "start"))
        for errname in ERRNOS:
            add(disk_trial(fila, lib, workdir, name, starts, need, errname, "mid-run"))
        # a farm, or one filament's IVP on rank 0 alone: every rank stops together
        if name in ("sweep", "spectrum", "ivp"):
            for when in ("start", "mid-run"):
                add(disk_trial(fila, lib, workdir, name, starts, need, "ENOSPC", when, ranks=2))
        if name in GROWING:
            for errname in ("EIO", "ENOSPC"):
                add(good_copy_trial(fila, lib, workdir, name, starts, errname))
    print("== disk full at the start and half way under ranks that share one output", flush=True)
    for name in SHARED_CASES:
        need = reference(name, ranks=2)
        if need is None:
            continue
        for when in ("start", "mid-run"):
            add(disk_trial(fila, lib, workdir, name, starts, need, "ENOSPC", when, ranks=2, rerun_ranks=2))
    print("== EIO at each write of a flush that makes the .partial longer", flush=True)
    for name in GROWING:
        for rec in metadata_trials(fila, lib, workdir, name):
            add(rec)
    print("== suspended past the claim's staleness limit", flush=True)
    for name in ("ivp", "continue"):
        for locking in ("FALSE", "TRUE"):
            add(suspension_trial(fila, workdir, name, starts, locking))
    for name in ("ivp-array", "continue-shared"):          # every rank stops together
        for locking in ("FALSE", "TRUE"):
            add(suspension_trial(fila, workdir, name, starts, locking, ranks=2))
    print("== bytes changed in each kind of file", flush=True)
    for kind in ("ivp.partial", "ivp", "branch.partial", "branch", "sweep point", "spectrum point", "start file"):
        add(flipped_trial(fila, workdir, kind, starts))
    print("== an output that is an input", flush=True)
    for name in ("ivp -summary", "ivp", "continue", "orbit", "spectrum", "sweep", "bisect", "torus"):
        add(output_is_input_trial(fila, workdir, name, starts))
    groups = {"disk": [t for t in result["tests"] if any(e in t["test"] for e in ERRNOS)
                       and "last good copy" not in t["test"] and "inside a flush" not in t["test"]],
              "last good copy": [t for t in result["tests"] if "last good copy" in t["test"]],
              "inside a flush": [t for t in result["tests"] if "inside a flush" in t["test"]],
              "suspended": [t for t in result["tests"] if "suspended" in t["test"]],
              "bytes changed": [t for t in result["tests"] if "bytes changed" in t["test"]],
              "output is input": [t for t in result["tests"] if "output that is an input" in t["test"]]}
    result["totals"] = {g: {"tests": len(ts), "ok": sum(bool(t["ok"]) for t in ts),
                            "failed": [t["test"] for t in ts if not t["ok"]]} for g, ts in groups.items()}
    print("\ntotals:", json.dumps(result["totals"]))
    return result


# ----------------------------------------------------------------------------------------------------

def git(*a):
    out = subprocess.run(["git", "-C", REPO] + list(a), capture_output=True, text=True)
    return out.stdout.strip()


def prepare_workdir(path):
    if os.path.exists(path) and os.listdir(path) and not os.path.exists(os.path.join(path, SENTINEL)):
        sys.exit(f"fault_test: --workdir {path} exists, is not empty and was not made by this script: give another")
    os.makedirs(path, exist_ok=True)
    open(os.path.join(path, SENTINEL), "w").close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default="", help="write the results here")
    ap.add_argument("--kills", type=int, default=32, help="sets the interrupted runs: about kills/4 per case")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workdir", default="/tmp/fila_fault_test")
    ap.add_argument("--cases", nargs="*", choices=list(CASES), help="only these cases (default all)")
    ap.add_argument("--ivp-sigkills", type=int, default=16,
                    help="ivp: this many more runs killed by SIGKILL at random moments (checkpoint integrity)")
    ap.add_argument("--contention", action="store_true", help="the contention test instead of the fault test")
    ap.add_argument("--storage", action="store_true",
                    help="the storage test instead: full disks, suspended jobs, changed bytes, outputs that are inputs")
    ap.add_argument("--repeats", type=int, default=1, help="contention (b): repeats of each pair")
    ap.add_argument("--live", action="store_true", help="run .venv/bin/fila of the working tree, not a snapshot")
    ap.add_argument("--code", default=REPO, help="snapshot fila_petsc/ from this folder (default: the repository)")
    ap.add_argument("--wait", type=float, default=180.0, help="if the code does not run, wait this long and retry")
    ap.add_argument("--tries", type=int, default=4, help="... this many times")
    args = ap.parse_args()
    args.workdir = os.path.abspath(args.workdir)
    prepare_workdir(args.workdir)
    set_subreaper()
    rng = random.Random(args.seed)
    for attempt in range(args.tries):
        fila = Fila(args.workdir, args.live, os.path.abspath(args.code))
        err = fila.smoke()
        if not err:
            break
        print(f"fault_test: the code under test does not run ({err}); retrying in {args.wait:.0f} s", flush=True)
        time.sleep(args.wait)
    else:
        sys.exit(f"fault_test: the code under test does not run: {err}")
    meta = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "host": socket.gethostname(), "cpus": os.cpu_count(), "git_head": git("rev-parse", "HEAD"),
            "git_dirty_files": len([l for l in git("status", "--porcelain").splitlines() if l.strip()]),
            "code": "working tree (live)" if args.live else f"snapshot of {os.path.abspath(args.code)}/fila_petsc "
                    "taken at the start",
            "code_version": fila.code_version(), "seed": args.seed, "kills": args.kills,
            "mpiexec": subprocess.run(["mpiexec", "--version"], capture_output=True, text=True).stdout.splitlines()[0],
            "argv": sys.argv[1:]}
    print(f"fault_test: code {meta['code_version']} ({meta['code']}), workdir {args.workdir}", flush=True)
    t0 = time.monotonic()
    result = (contention_test(args, fila, meta) if args.contention else storage_test(args, fila, meta) if args.storage
              else fault_test(args, fila, rng, meta))
    result["meta"]["wall_s"] = round(time.monotonic() - t0, 1)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1, default=str)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
