#!/usr/bin/env bash
# fila under a real single-node Slurm (run by tests/test_slurm.py): installs slurm-wlm, munge and
# libpmix-dev (Debian) where missing, starts a private munged, slurmctld and slurmd (their own
# configuration, key, socket, ports and state in $FILA_SLURM_STATE, default /var/tmp/fila_slurm,
# wiped at the start: no job, node or daemon of an earlier run survives into this one; the system's
# /etc/slurm and /etc/munge are not touched), submits through scripts/slurm_continue.sh
#   1. a steady continuation on 2 tasks from another directory, with an option overriding the file's;
#   2. the same with a 1-minute limit: stopped by the script's lead (FILA_STOP_LEAD=40 s), requeued,
#      resumed until complete, and compared point by point with an uninterrupted run;
#   3. one branch on 3 tasks (two ranks without work): it must end, and leave no claim;
#   4. a job array (--array=0-1 --ntasks=1) on one small sweep: both tasks complete, every point is
#      computed once, the map is complete and equal to an uninterrupted run's, no claim is left;
# prints the job records and stops the daemons (always, by their PIDs).
#   scripts/test_slurm.sh [WORKDIR]          (about 3-4 minutes on 2 cores)
# Exit status: 0 all checks passed, 1 a check failed (fila or the batch script), 77 this machine
# cannot host Slurm (not root, no apt-get, the packages do not install, the daemons do not come up).
# A requeued job may start again only after its BeginTime, which Slurm sets to the requeue time plus
# AuthInfo's cred_expire (default 120 s): the slurmd revokes the credentials of the job's old
# allocation, and a credential made in the same second is refused too ("Job credential revoked": the
# job then FAILS). The harness releases it (`scontrol update JobId=J StartTime=now`) 3 s after it is
# first seen pending for BeginTime, so that the test measures fila rather than the wait.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${1:-$(mktemp -d /tmp/fila_slurm.XXXXXX)}
state=${FILA_SLURM_STATE:-/var/tmp/fila_slurm}
fila=$root/.venv/bin/fila
py=$root/.venv/bin/python
SKIP=77
say() { echo "test_slurm: $*"; }
skip() { say "SKIP: $*"; exit $SKIP; }
[ "$(id -u)" = 0 ] || skip "needs root (it starts slurmctld, slurmd and munged)"
command -v apt-get >/dev/null || skip "needs apt-get (Debian's slurm-wlm, munge, libpmix-dev)"

# packages: only what is missing; on failure once more after apt-get update
packages="slurm-wlm munge libpmix-dev"
missing=$(for p in $packages; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || echo "$p"; done)
if [ -n "$missing" ]; then
  say "installing $(echo $missing)"
  install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null; }
  install || { apt-get update -qq >/dev/null && install; } || skip "apt-get install $(echo $missing) failed"
fi
for b in /usr/sbin/munged /usr/sbin/slurmctld /usr/sbin/slurmd; do [ -x $b ] || skip "$b is missing"; done
[ -x "$fila" ] || "$root/scripts/bootstrap.sh" >/dev/null

# daemons of this harness: their PID files in $state/run, checked by name before any signal
pid_of() { cat "$state/run/$1.pid" 2>/dev/null; }
alive() { local pid; pid=$(pid_of "$1"); [[ $pid =~ ^[0-9]+$ ]] && [ "$(cat /proc/"$pid"/comm 2>/dev/null)" = "$1" ]; }
daemon_pids() { local d; for d in slurmd slurmctld munged; do alive $d && pid_of $d; done; return 0; }
stop_daemons() {
  local pids _
  if alive slurmctld && alive munged; then      # the jobs of this controller (only ours) first
    timeout 10 squeue -h -o %A 2>/dev/null | xargs -r timeout 10 scancel 2>/dev/null || true
    for _ in $(seq 40); do    # until no job runs (a requeued one may stay pending: no process)
      timeout 5 squeue -h -t RUNNING,COMPLETING,CONFIGURING 2>/dev/null | grep -q . || break
      sleep 1
    done
  fi
  pids=$(daemon_pids)
  [ -n "$pids" ] || return 0
  kill $pids 2>/dev/null || true
  for _ in $(seq 30); do
    daemon_pids | grep -q . || return 0
    sleep 0.5
  done
  kill -KILL $(daemon_pids) 2>/dev/null || true
}
environment_failure() {      # the daemons would not come up: their logs, then a skip
  local f
  for f in "$state"/log/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -n 15 "$f"; }; done
  skip "$*"
}

# one run at a time on this machine (a second one waits): the state, ports and daemons are shared
exec 9> "$state.lock"
flock -w 600 9 || skip "another scripts/test_slurm.sh held $state.lock for 10 minutes"
while read -r v; do unset "$v"; done < <(compgen -e | grep '^SLURM_' || true)   # run inside an allocation
export SLURM_CONF=$state/slurm.conf
stop_daemons                                   # left over by an earlier run that was killed
trap 'set +e; stop_daemons' EXIT
trap 'exit 143' TERM INT                       # the EXIT trap stops the daemons on these too
rm -rf "$state"
mkdir -p "$state"/{run,log,ctld,slurmd,munge} "$work"
chmod 755 "$state"
host=$(hostname -s)
dd if=/dev/urandom bs=1024 count=1 of="$state/munge/munge.key" 2>/dev/null
chown -R munge:munge "$state/munge"
chmod 700 "$state/munge"; chmod 400 "$state/munge/munge.key"
touch "$state/run/munged.pid" "$state/log/munged.log"; chown munge:munge "$state/run/munged.pid" "$state/log/munged.log"
cat > "$SLURM_CONF" <<EOF
ClusterName=filatest
SlurmctldHost=$host
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$state/munge/munge.socket.2
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/slurmd
SlurmctldPidFile=$state/run/slurmctld.pid
SlurmdPidFile=$state/run/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
PlugStackConfig=$state/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
MpiDefault=none
ReturnToService=2
NodeName=$host CPUs=4 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
EOF
: > "$state/plugstack.conf"
runuser -u munge -- /usr/sbin/munged --force --socket="$state/munge/munge.socket.2" \
  --key-file="$state/munge/munge.key" --pid-file="$state/run/munged.pid" \
  --log-file="$state/log/munged.log" --seed-file="$state/munge/munged.seed" 9>&- \
  || environment_failure "munged did not start"
/usr/sbin/slurmctld -c -f "$SLURM_CONF" 9>&- || environment_failure "slurmctld did not start"
/usr/sbin/slurmd -f "$SLURM_CONF" 9>&- || environment_failure "slurmd did not start"
idle=
t0=$SECONDS
while (( SECONDS - t0 < 60 )); do
  timeout 5 sinfo -h -o %T 2>/dev/null | grep -q '^idle' && { idle=1; break; }
  if (( SECONDS - t0 >= 3 )); then
    for d in munged slurmctld slurmd; do alive $d || environment_failure "$d exited (its log above)"; done
  fi
  sleep 1
done
[ -n "$idle" ] || environment_failure "the node never became idle ($(timeout 5 sinfo -h -o '%N %T' 2>&1 | head -n 1))"
say "$(sinfo --version), node $(sinfo -h -o '%N %T'), state in $state, jobs in $work"

export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
cd "$work"
opts=$root/options/study3_steady.opts
batch=$root/scripts/slurm_continue.sh
field() { scontrol show job -o "$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n 1; }
record() { echo "JobState=$(field "$1" JobState) ExitCode=$(field "$1" ExitCode) Restarts=$(field "$1" Restarts)"; }
releaser() {            # all along: a job pending for its requeue BeginTime is released, 3 s after
  local j reason now begin    # it is first seen pending (not sooner: see the header)
  local -A seen=()
  set +e
  trap - EXIT TERM INT
  while sleep 1 && kill -0 $$ 2>/dev/null; do     # ends with the harness, even a killed one
    now=$(date +%s)
    while read -r j reason; do
      [ "$reason" = BeginTime ] || continue
      [ -n "${seen[$j]:-}" ] || seen[$j]=$now
      (( now - seen[$j] >= 3 )) || continue
      begin=$(field "$j" EligibleTime)
      if scontrol update JobId="$j" StartTime=now 2>/dev/null; then
        echo "$j $(date -d "@${seen[$j]}" +%T) $begin $(date +%T)" >> released; unset "seen[$j]"
      fi
    done < <(squeue -h -t PENDING -o '%i %r' 2>/dev/null)
  done
}
: > released
releaser & releaser_pid=$!
trap 'set +e; kill $releaser_pid 2>/dev/null; stop_daemons' EXIT
wait_job() {            # until the job ends, requeues included
  local t0=$SECONDS
  while (( SECONDS - t0 < 600 )); do
    case $(field "$1" JobState) in
      COMPLETED|FAILED|CANCELLED|TIMEOUT|OUT_OF_MEMORY|NODE_FAIL|BOOT_FAIL|DEADLINE|PREEMPTED) return 0 ;;
    esac
    sleep 1
  done
  say "job $1 still $(field "$1" JobState) after 600 s"
}
running_here() {        # fila processes left in this directory
  local p
  for p in /proc/[0-9]*; do
    [ "$(readlink "$p/cwd" 2>/dev/null)" = "$PWD" ] && tr '\0' ' ' 2>/dev/null < "$p/cmdline" | grep -q "$fila" \
      && echo "${p#/proc/}"
  done
  return 0
}
fail=0
check() {               # check DESCRIPTION COMMAND...: the command's status decides
  local what=$1; shift
  if "$@"; then say "ok: $what"; else say "FAILED: $what"; fail=1; fi
}
nothing_left() {        # no claim, no partial file, no fila process in this directory
  ! compgen -G "$1/*.claim" >/dev/null && ! compgen -G "$1/*.partial" >/dev/null && [ -z "$(running_here)" ]
}
completed() { [ "$(field "$1" JobState)" = COMPLETED ] && [ "$(field "$1" ExitCode)" = 0:0 ]; }
log_of() { echo "fila-fila-$(field "$1" JobId).out"; }
tail_if_failed() {      # the end of a job's log unless it completed
  completed "$1" && return 0
  echo "    --- the last lines of $(log_of "$1"):"
  tail -n 25 "$(log_of "$1")" 2>&1 | sed 's/^/    /'
}
cat > same_files.py <<'PY'
"""same_files.py A B: every dataset and every attribute of HDF5 files A and B equal, bit for bit,
except what tells the run rather than the result: creation times, versions, wall-clock times and
the -o line of the recorded options."""
import json
import sys
import h5py
import numpy as np

def normal(key, value):
    if isinstance(value, bytes):
        value = value.decode()
    if key == "options" and isinstance(value, str):
        return "\n".join(line for line in value.splitlines() if not line.startswith("-o "))
    if isinstance(value, str) and value.startswith("{"):
        try:
            d = json.loads(value)
        except ValueError:
            return value
        d.pop("wall_s", None)
        return json.dumps(d, sort_keys=True)
    return np.asarray(value)

def items(path):
    out = {}
    with h5py.File(path) as fh:
        def visit(name, obj):
            for k, v in obj.attrs.items():
                if k not in ("created", "versions"):
                    out[f"{name}@{k}"] = normal(k, v)
            if isinstance(obj, h5py.Dataset) and name.rsplit("/", 1)[-1] != "wall_s":
                out[name] = obj[()]
        visit("/", fh)
        fh.visititems(visit)
    return out

def equal(x, y):
    if isinstance(x, str) or isinstance(y, str):
        return x == y
    x, y = np.asarray(x), np.asarray(y)
    return x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind in "fc")

a, b = items(sys.argv[1]), items(sys.argv[2])
bad = sorted(set(a) ^ set(b)) + [k for k in sorted(set(a) & set(b)) if not equal(a[k], b[k])]
if bad:
    print(f"    {sys.argv[1]} and {sys.argv[2]} differ in {len(bad)} item(s): {bad[:5]}")
sys.exit(1 if bad else 0)
PY
same_branches() {       # same_branches REFDIR DIR: the same branch files, all equal
  local n=0 f
  for f in "$1"/*.h5; do
    [ -f "$2/${f##*/}" ] && "$py" same_files.py "$f" "$2/${f##*/}" || return 1
    n=$((n + 1))
  done
  [ "$n" -gt 0 ] && [ "$n" = "$(ls "$2"/*.h5 | wc -l)" ]
}
t_start=$SECONDS

# 1. a steady continuation on 2 tasks; -cont_end after the options file overrides its 200
j1=$(sbatch --parsable --ntasks=2 --time=10 "$batch" "$opts" a/s.h5 continue -cont_end 10)
wait_job "$j1"; say "job $j1 (steady, 2 tasks): $(record "$j1")"; tail_if_failed "$j1"
ends_at_10() {         # 4 complete branch files, each ended by leaving [0, 10] (the file says 200)
  "$py" -c 'import glob, h5py, sys
ends = []
for name in sorted(glob.glob("a/s_k00?.h5")):
    with h5py.File(name) as fh:
        ends.append(bool(fh.attrs["complete"]) and fh.attrs["end_reason"] == "left [0, 10]")
sys.exit(0 if len(ends) == 4 and all(ends) else 1)'
}
check "steady job completed: 4 complete branches ending at f = 10, the default lead min(120 s, a quarter of the limit)" \
  eval 'completed $j1 && ends_at_10 && nothing_left a && grep -q "stopped 120 s before it" "$(log_of $j1)"'

# 2. a 1-minute limit and FILA_STOP_LEAD=40: each allocation is stopped 40 s before its limit,
#    requeues itself and the next resumes; compared with an uninterrupted run
cont2="-cont_end 20 -cont_ds_max 0.1"
j2=$(sbatch --parsable --ntasks=2 --time=1 --export=ALL,FILA_STOP_LEAD=40 "$batch" "$opts" b/r.h5 continue $cont2)
mpiexec -n 2 "$fila" continue -options_file "$opts" $cont2 -o ref/r.h5 > ref-continue.log 2>&1 \
  || { say "FAILED: the uninterrupted run"; tail -n 20 ref-continue.log; fail=1; }
wait_job "$j2"
say "job $j2 (1-minute limit): $(record "$j2"), released from its requeue BeginTime $(grep -c "^$j2 " released) time(s)"
sed 's/^\([0-9]*\) \(.*\) \(.*\) \(.*\)/    job \1 pending since \2 with BeginTime \3: released at \4/' released
log2=$(log_of "$j2")
grep -E '^slurm_continue: (job|time limit|stopped|done)|resuming|CANCELLED|TIME LIMIT' "$log2" | sed 's/^/    /' || true
tail_if_failed "$j2"
stopped_by_lead() {     # every allocation but the last stopped by the lead: as many stops as restarts
  local restarts stops
  restarts=$(field "$j2" Restarts)
  stops=$(grep -c 'stopped before the time limit: requeueing' "$log2")
  [ "$restarts" -gt 0 ] && [ "$stops" = "$restarts" ] && grep -q 'the ranks are stopped 40 s before it' "$log2" \
    && ! grep -q 'DUE TO TIME LIMIT' "$log2" && [ "$(grep -c 'resuming at point' "$log2")" -gt 0 ]
}
check "time-limited job stopped by the lead, requeued (Restarts > 0) and completed" \
  eval 'completed $j2 && stopped_by_lead && nothing_left b'
check "its branch files equal an uninterrupted run's, bit for bit" same_branches ref b

# 3. one branch on 3 tasks: two ranks without work
j3=$(sbatch --parsable --ntasks=3 --time=5 "$batch" "$opts" c/one.h5 continue -fil_kappa0 0 -cont_end 10)
wait_job "$j3"; say "job $j3 (one branch, 3 tasks): $(record "$j3")"; tail_if_failed "$j3"
check "one branch on 3 tasks completed, nothing left claimed or running" \
  eval 'completed $j3 && [ -f c/one.h5 ] && nothing_left c'

# 4. a job array on one sweep (the batch script's second form): 2 x 2 points, cheap settling
phase=$root/options/study2_phase.opts
grid="-fil_kappa0 0,0.7853981633974483 -fil_f 20,40 -sweep_t_min 6 -sweep_window 3 -sweep_check 1.5 -sweep_t_max 20"
j4=$(sbatch --parsable --array=0-1 --ntasks=1 --time=5 "$batch" "$phase" d/map.h5 sweep $grid)
"$fila" sweep -options_file "$phase" $grid -o ref/map.h5 > ref-sweep.log 2>&1 \
  || { say "FAILED: the uninterrupted sweep"; tail -n 20 ref-sweep.log; fail=1; }
wait_job "${j4}_0"; wait_job "${j4}_1"
for t in 0 1; do
  say "job ${j4}_$t (array task $t, JobId $(field "${j4}_$t" JobId), sweep): $(record "${j4}_$t")"
  grep -E '^\[rank|^slurm_continue: (job|the rest|done)|^fila sweep' "$(log_of "${j4}_$t")" | sed 's/^/    /' || true
  tail_if_failed "${j4}_$t"
done
each_point_once() {     # the progress lines of both tasks name every point exactly once
  cat "$(log_of "${j4}_0")" "$(log_of "${j4}_1")" | sed -n 's/^\[rank [0-9]*\] point \([0-9]*\):.*/\1/p' \
    | sort | uniq -c | awk '{ n++; if ($1 != 1) bad = 1 } END { exit (n == 4 && !bad) ? 0 : 1 }'
}
map_complete() {
  "$py" -c 'import sys
from fila_petsc.io.sweep_file import read_map
data, attrs = read_map(sys.argv[1])
sys.exit(0 if attrs["complete"] and len(data["label"]) == 4 else 1)' d/map.h5
}
check "both array tasks completed" eval 'completed ${j4}_0 && completed ${j4}_1'
same_points() {
  local k
  "$py" same_files.py ref/map.h5 d/map.h5 || return 1
  for k in 0 1 2 3; do "$py" same_files.py ref/map.h5.points/p0000$k.h5 d/map.h5.points/p0000$k.h5 || return 1; done
}
check "every point computed exactly once; the map complete and, with its point files, equal to an uninterrupted run's" \
  eval 'each_point_once && map_complete && same_points'
check "nothing left claimed or running, no job left in the queue" \
  eval 'nothing_left d/map.h5.points && [ -z "$(squeue -h)" ]'
say "checks done in $(( SECONDS - t_start )) s"
exit $fail
