#!/usr/bin/env bash
# fila under a real single-node Slurm: installs slurm-wlm, munge and libpmix-dev (Debian), starts munged,
# slurmctld and slurmd with a minimal configuration, submits through scripts/slurm_continue.sh
#   1. a steady continuation on 2 tasks from another directory, with an option overriding the file's;
#   2. the same with a 1-minute limit: stopped before the limit, requeued, resumed until complete, and
#      compared point by point with an uninterrupted run;
#   3. one branch on 3 tasks (two ranks without work): it must end, and leave no claim;
# then stops the daemons by their PIDs. Needs root and apt-get; prints the job records.
#   scripts/test_slurm.sh [WORKDIR]          (about 10 minutes: requeued jobs wait 2 minutes to restart)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${1:-$(mktemp -d /tmp/fila_slurm.XXXXXX)}
fila=$root/.venv/bin/fila
say() { echo "test_slurm: $*"; }
[ "$(id -u)" = 0 ] && command -v apt-get >/dev/null || { say "needs root and apt-get: skipped"; exit 0; }
[ -x "$fila" ] || "$root/scripts/bootstrap.sh" >/dev/null
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge libpmix-dev >/dev/null
host=$(hostname)
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge "$work"
[ -f /etc/munge/munge.key ] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge
chmod 400 /etc/munge/munge.key
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=fila
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
MpiDefault=none
ReturnToService=2
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$host CPUs=4 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
EOF
runuser -u munge -- /usr/sbin/munged --force
/usr/sbin/slurmctld
/usr/sbin/slurmd
stop_daemons() {
  for f in /run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid; do
    [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
  done
}
trap stop_daemons EXIT
for _ in $(seq 30); do sinfo -h -o %T 2>/dev/null | grep -q idle && break; sleep 1; done
say "$(sinfo --version), node $(sinfo -h -o '%N %T')"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
cd "$work"
opts=$root/options/study3_steady.opts
state() { scontrol show job "$1" | tr ' ' '\n' | grep -E '^(JobState|ExitCode|Restarts)=' | tr '\n' ' '; }
wait_job() {            # until the job is complete or failed (requeues included)
  for _ in $(seq 900); do
    case $(scontrol show job "$1" | grep -o 'JobState=[A-Z]*') in
      *COMPLETED|*FAILED|*CANCELLED|*TIMEOUT) return 0 ;;
    esac
    sleep 1
  done
}
fail=0
check() { if eval "$2"; then say "ok: $1"; else say "FAILED: $1"; fail=1; fi; }

j1=$(sbatch --parsable --ntasks=2 --time=5 "$root/scripts/slurm_continue.sh" "$opts" a/s.h5 continue -cont_end 20)
wait_job "$j1"; say "job $j1: $(state "$j1")"
check "steady job completed with 4 branch files" \
  "scontrol show job $j1 | grep -q 'JobState=COMPLETED' && [ \$(ls a/s_k00?.h5 | wc -l) = 4 ]"

j2=$(sbatch --parsable --ntasks=2 --time=1 "$root/scripts/slurm_continue.sh" "$opts" b/r.h5 continue -cont_ds_max 0.1)
mpiexec -n 2 "$fila" continue -options_file "$opts" -cont_ds_max 0.1 -o ref/r.h5 -quiet
wait_job "$j2"; say "job $j2: $(state "$j2")"
check "time-limited job requeued and completed" \
  "scontrol show job $j2 | grep -q 'JobState=COMPLETED' && ! scontrol show job $j2 | grep -q 'Restarts=0'"
check "its branches equal an uninterrupted run, point for point" "$root/.venv/bin/python - <<'PY'
import glob, h5py, sys
ok = True
for ref in sorted(glob.glob('ref/r_k*.h5')):
    got = ref.replace('ref/', 'b/')
    with h5py.File(ref) as a, h5py.File(got) as b:
        la = [a['points'][k].attrs['lam'] for k in a['points']]
        lb = [b['points'][k].attrs['lam'] for k in b['points']]
        ok &= la == lb
sys.exit(0 if ok else 1)
PY"

j3=$(sbatch --parsable --ntasks=3 --time=5 "$root/scripts/slurm_continue.sh" "$opts" c/one.h5 continue \
     -fil_kappa0 0 -cont_end 10)
wait_job "$j3"; say "job $j3: $(state "$j3")"
check "one branch on 3 tasks completed, nothing left claimed or running" \
  "scontrol show job $j3 | grep -q 'JobState=COMPLETED' && [ -f c/one.h5 ] && ! ls c/*.claim 2>/dev/null && ! pgrep -f 'fila continue'"
exit $fail
