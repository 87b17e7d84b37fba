#!/usr/bin/env bash
# A one-node Slurm on this machine, for the tests: munged, slurmctld and slurmd as root, with a private
# configuration (never /etc/slurm) and private ports, so that it cannot meet a real Slurm installation.
#
#   tests/slurm/start-slurm.sh          start it (idempotent: does nothing if it already answers)
#   tests/slurm/start-slurm.sh stop     stop the daemons this script started
#
# Everything lives in $GRAINSHEAR_SLURM_DIR (default /tmp/grainshear-slurm): slurm.conf, the state and spool
# directories, the daemons' logs and pid files. Commands talking to this Slurm need SLURM_CONF set to
# $GRAINSHEAR_SLURM_DIR/slurm.conf (the last line of the output says so). Exit status: 0 Slurm is up
# (the output's first line is "started" or "already running"), 3 it could not be started (the reason on
# stderr, the daemons' logs quoted). No cgroup plugin is used (proctrack/linuxproc, task/none), so that it
# runs in a container; no accounting database.
set -euo pipefail

DIR=${GRAINSHEAR_SLURM_DIR:-/tmp/grainshear-slurm}
CONF=$DIR/slurm.conf
CTLD_PORT=${GRAINSHEAR_SLURMCTLD_PORT:-16817}
SLURMD_PORT=${GRAINSHEAR_SLURMD_PORT:-16818}
export SLURM_CONF=$CONF

fail() {
    echo "start-slurm.sh: $*" >&2
    exit 3
}

fail_quoting_logs() {  # once the daemons were started
    echo "start-slurm.sh: $*" >&2
    for log in "$DIR/slurmctld.log" "$DIR/slurmd.log"; do
        if [[ -s $log ]]; then
            echo "--- last lines of $log" >&2
            tail -n 15 "$log" >&2 || true
        fi
    done
    exit 3
}

stop() {
    for name in slurmd slurmctld; do
        local pidfile=$DIR/$name.pid pid
        pid=$(cat "$pidfile" 2>/dev/null || true)
        if [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null; then
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
        rm -f "$pidfile"
    done
    echo "stopped"
}

if [[ ${1:-start} == stop ]]; then
    stop
    exit 0
fi

[[ $(id -u) == 0 ]] || fail "needs root (slurmd starts jobs as their user); running as uid $(id -u)"
for cmd in munged munge unmunge slurmctld slurmd sbatch sinfo scontrol; do
    command -v "$cmd" >/dev/null 2>&1 || fail "$cmd not found (Debian: apt-get install slurm-wlm munge)"
done

# munge: a key if there is none, then the daemon (as the munge user, as Debian's service runs it)
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
    install -d -o munge -g munge -m 0755 /run/munge
    if [[ ! -s /etc/munge/munge.key ]]; then
        if command -v mungekey >/dev/null 2>&1; then
            mungekey --create --keyfile=/etc/munge/munge.key
        else
            dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
        fi
        chown munge:munge /etc/munge/munge.key
        chmod 0400 /etc/munge/munge.key
    fi
    runuser -u munge -- munged || fail "munged did not start"
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
    munge -n | unmunge >/dev/null || fail "munge does not work (munge -n | unmunge failed)"
fi

if [[ -s $DIR/slurmctld.pid && -s $DIR/slurmd.pid ]] && kill -0 "$(cat "$DIR/slurmctld.pid")" 2>/dev/null \
    && kill -0 "$(cat "$DIR/slurmd.pid")" 2>/dev/null \
    && sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo "already running"
    echo "SLURM_CONF=$CONF"
    exit 0
fi
stop >/dev/null  # half of it (one daemon, or a stale pid file): start again from scratch

HOST=$(hostname -s)
# this machine's CPUs and memory as slurmd sees them: "NodeName=vm CPUs=2 Boards=1 ... RealMemory=24105"
HW=$(slurmd -C | head -n 1 | sed -e 's/^NodeName=[^ ]* //')
[[ $HW == *CPUs=* ]] || fail "slurmd -C did not report the CPUs: $HW"
mkdir -p "$DIR/state" "$DIR/spool"
cat >"$CONF" <<EOF
# written by tests/slurm/start-slurm.sh: a one-node Slurm for grainshear's tests
ClusterName=grainshear-test
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
ReturnToService=2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=$HOST NodeAddr=127.0.0.1 $HW State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
rm -f "$DIR/slurmctld.log" "$DIR/slurmd.log"

slurmctld -f "$CONF" -c || fail_quoting_logs "slurmctld did not start"
slurmd -f "$CONF" -N "$HOST" || fail_quoting_logs "slurmd did not start"
for _ in $(seq 150); do
    if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
        echo "started"
        echo "SLURM_CONF=$CONF"
        exit 0
    fi
    sleep 0.2
done
fail_quoting_logs "the node is not idle after 30 s: sinfo says '$(sinfo -h -o '%N %T %E' 2>&1 || true)'"
