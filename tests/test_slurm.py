"""Cluster batch jobs under a real Slurm: scripts/test_slurm.sh starts a private single-node Slurm
(slurmctld, slurmd, munged; Debian's slurm-wlm, installed with apt-get where missing) and checks
scripts/slurm_continue.sh on it: a continuation with an option override, a time-limited job stopped
before its limit, requeued and resumed bit for bit, one branch on 3 tasks, and a job array on one
sweep (docs/cluster.md). About 3-4 minutes on 2 cores.

Skipped, with the reason, where the machine cannot host Slurm: not root, no apt-get, the packages do
not install, the daemons do not come up (the script's exit status 77). Any failure of fila or of the
batch script fails the test, with the script's output."""
import os
import shutil
import signal
import subprocess

import pytest

from conftest import ROOT

SCRIPT = os.path.join(ROOT, "scripts", "test_slurm.sh")
SKIP = 77              # test_slurm.sh: this machine cannot host Slurm
TIMEOUT = 15 * 60      # s; a run takes 3-4 minutes, a second run on the machine waits for the first


@pytest.mark.slow
def test_slurm_batch_jobs(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("needs root: scripts/test_slurm.sh starts slurmctld, slurmd and munged")
    if shutil.which("apt-get") is None:
        pytest.skip("needs apt-get: scripts/test_slurm.sh installs Debian's slurm-wlm, munge, libpmix-dev")
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    # its own session: on a timeout the whole script gets SIGTERM, and its EXIT trap stops the daemons
    proc = subprocess.Popen(["bash", SCRIPT, str(tmp_path / "jobs")], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        pytest.fail(f"scripts/test_slurm.sh did not end in {TIMEOUT} s; its output:\n{out}", pytrace=False)
    if proc.returncode == SKIP:
        reasons = [line.split("SKIP:", 1)[1].strip() for line in out.splitlines() if "SKIP:" in line]
        pytest.skip(f"scripts/test_slurm.sh: {reasons[-1] if reasons else out.strip()[-300:]}")
    if proc.returncode != 0:
        pytest.fail(f"scripts/test_slurm.sh exited with {proc.returncode}; its output:\n{out}", pytrace=False)
    print(out)                    # the job records (shown with -rA or -s)
