#!/usr/bin/env bash
# A throwaway single-node Slurm on this machine, for trying scripts/slurm_bench.sh.
#
#   scripts/slurm-local.sh start     # prints the SLURM_CONF to export
#   export SLURM_CONF=/tmp/relaynet-slurm/slurm.conf
#   sbatch ... ; squeue ; scontrol show job ID
#   scripts/slurm-local.sh status
#   scripts/slurm-local.sh stop      # cancels its jobs, stops the daemons it started
#
# Needs root. If Slurm is not installed, `start` installs Debian's `slurm-wlm` (slurmctld,
# slurmd, sbatch and munge) with apt-get and says so first. The cluster is one node named
# `localhost` with this machine's CPUs and memory (as `slurmd -C` detects them) and one
# partition `debug`. Its configuration, state, spool and logs live in SLURM_LOCAL_DIR
# (default /tmp/relaynet-slurm); nothing is written to /etc/slurm. munge is the system's:
# a munged already running is used as it is, otherwise one is started. `stop` stops exactly
# the daemons `start` started, by the PIDs it recorded in SLURM_LOCAL_DIR/pids.
#
# Settings (environment): SLURM_LOCAL_DIR, SLURM_LOCAL_PORT (slurmctld's port, default
# 6817; slurmd uses the next one).
set -euo pipefail

DIR="${SLURM_LOCAL_DIR:-/tmp/relaynet-slurm}"
PORT="${SLURM_LOCAL_PORT:-6817}"
CONF="$DIR/slurm.conf"
PIDS="$DIR/pids"

say() { echo "slurm-local: $*" >&2; }
die() {
    say "error: $*"
    exit 1
}

alive() { [ -n "$1" ] && kill -0 "$1" 2>/dev/null; }

# The PID recorded for NAME in $PIDS (empty if none).
recorded() { if [ -f "$PIDS" ]; then awk -v n="$1" '$1 == n { print $2 }' "$PIDS"; fi; }

# Whether PID is still the process NAME (guards against a reused PID).
is_proc() { alive "$2" && [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ]; }

ensure_installed() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return
    fi
    [ "$(id -u)" = 0 ] || die "Slurm is not installed and installing it needs root"
    say "Slurm is not installed: installing Debian's slurm-wlm and munge (apt-get install -y slurm-wlm)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y slurm-wlm >"$DIR/apt-install.log" 2>&1 ||
        die "apt-get install -y slurm-wlm failed; see $DIR/apt-install.log (run apt-get update first?)"
    say "installed $(dpkg-query -W -f '${Package} ${Version}' slurm-wlm)"
}

munge_works() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
    if munge_works; then
        say "munge: using the munged already running (not started here, not stopped by stop)"
        return
    fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge
    [ -f /etc/munge/munge.key ] || die "no /etc/munge/munge.key (reinstall munge)"
    su -s /bin/sh munge -c /usr/sbin/munged
    local pid=""
    for _ in $(seq 50); do
        pid="$(cat /run/munge/munged.pid 2>/dev/null || true)"
        if is_proc munged "$pid" && munge_works; then
            echo "munged $pid" >>"$PIDS"
            say "munge: started munged (pid $pid)"
            return
        fi
        sleep 0.1
    done
    die "munged did not start; see /var/log/munge/munged.log"
}

write_conf() {
    # This machine's node line as slurmd detects it, named localhost (the machine's
    # hostname need not resolve; slurmd is started with -N localhost).
    local node
    node="$(slurmd -C 2>/dev/null | grep '^NodeName=' | head -1 | sed -E 's/^NodeName=[^ ]+ /NodeName=localhost /; s/ UpTime=.*//')"
    if [ -z "$node" ]; then
        local cpus
        cpus="$(nproc)"
        node="NodeName=localhost CPUs=$cpus Boards=1 SocketsPerBoard=1 CoresPerSocket=$cpus ThreadsPerCore=1 RealMemory=$(($(awk '/MemTotal/ { print $2 }' /proc/meminfo) / 1024))"
    fi
    cat >"$CONF" <<EOF
# Written by scripts/slurm-local.sh: a throwaway single-node cluster.
ClusterName=relaynet-local
SlurmctldHost=localhost
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=slurm
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmdSpoolDir=$DIR/spool/slurmd
StateSaveLocation=$DIR/spool/slurmctld
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$DIR/log/jobcomp.log
MinJobAge=3600
$node State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

port_busy() { ss -Hltn "sport = :$1" 2>/dev/null | grep -q .; }

# Starts a daemon detached from this shell (setsid) and records its PID.
launch() {
    local name="$1"
    shift
    setsid "$@" >"$DIR/log/$name.out" 2>&1 </dev/null &
    local pid=$!
    sleep 0.5
    is_proc "$name" "$pid" || die "$name exited at once; see $DIR/log/$name.out and $DIR/log/$name.log"
    echo "$name $pid" >>"$PIDS"
    say "started $name (pid $pid)"
}

cmd_start() {
    [ "$(id -u)" = 0 ] || die "start needs root (munge, and slurmd runs jobs as their users)"
    mkdir -p "$DIR"
    if is_proc slurmctld "$(recorded slurmctld)"; then
        say "already running (see $PIDS)"
        echo "export SLURM_CONF=$CONF"
        return
    fi
    ensure_installed
    for p in "$PORT" $((PORT + 1)); do
        port_busy "$p" && die "port $p is in use (another Slurm?); set SLURM_LOCAL_PORT"
    done
    rm -rf "$DIR/spool" "$DIR/run" "$DIR/log" "$PIDS"
    mkdir -p "$DIR/spool/slurmd" "$DIR/spool/slurmctld" "$DIR/run" "$DIR/log"
    chown -R slurm:slurm "$DIR/spool/slurmctld" "$DIR/log" "$DIR/run"
    write_conf
    : >"$PIDS"
    start_munge
    launch slurmctld slurmctld -D -f "$CONF"
    launch slurmd slurmd -D -N localhost -f "$CONF"
    export SLURM_CONF="$CONF"
    local state=""
    for _ in $(seq 60); do
        state="$(sinfo -h -n localhost -o %T 2>/dev/null || true)"
        [ "$state" = idle ] && break
        sleep 0.5
    done
    [ "$state" = idle ] || die "the node is '$state', not idle, after 30 s; see $DIR/log/"
    say "node localhost is idle: $(sinfo -h -N -o '%N %c CPUs %m MB %P' | head -1)"
    echo "export SLURM_CONF=$CONF"
}

cmd_status() {
    [ -f "$PIDS" ] || {
        say "not started (no $PIDS)"
        return 1
    }
    local name pid up=0
    while read -r name pid; do
        if is_proc "$name" "$pid"; then
            say "$name pid $pid running"
            up=1
        else
            say "$name pid $pid not running"
        fi
    done <"$PIDS"
    if [ "$up" = 1 ]; then
        SLURM_CONF="$CONF" sinfo || true
        SLURM_CONF="$CONF" squeue || true
    fi
}

stop_pid() {
    local name="$1" pid="$2"
    if ! is_proc "$name" "$pid"; then
        say "$name (pid $pid) was not running"
        return
    fi
    kill -TERM "$pid"
    for _ in $(seq 100); do
        is_proc "$name" "$pid" || {
            say "stopped $name (pid $pid)"
            return
        }
        sleep 0.1
    done
    kill -KILL "$pid" 2>/dev/null || true
    say "killed $name (pid $pid) after 10 s"
}

cmd_stop() {
    [ -f "$PIDS" ] || {
        say "nothing to stop (no $PIDS)"
        return
    }
    if is_proc slurmctld "$(recorded slurmctld)"; then
        export SLURM_CONF="$CONF"
        local jobs
        jobs="$(squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ')"
        if [ -n "${jobs// /}" ]; then
            say "cancelling jobs still queued or running: $jobs"
            # shellcheck disable=SC2086
            scancel $jobs || true
            for _ in $(seq 100); do
                [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
                sleep 0.2
            done
        fi
    fi
    # slurmd first (it ends its job steps), then slurmctld, then munged if started here.
    for name in slurmd slurmctld munged; do
        local pid
        pid="$(recorded "$name")"
        [ -n "$pid" ] && stop_pid "$name" "$pid"
    done
    rm -f "$PIDS"
    say "logs and job completions are kept in $DIR/log"
}

case "${1:-}" in
start) cmd_start ;;
stop) cmd_stop ;;
status) cmd_status ;;
*)
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
    ;;
esac
