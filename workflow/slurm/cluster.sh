#!/usr/bin/env bash
# A single-node SLURM cluster on localhost with accounting, to run the workflow's SLURM path
# on one machine (CI, a laptop): munge, MariaDB, slurmdbd, slurmctld and slurmd.
#
#   workflow/slurm/cluster.sh up        start what is not running, register cluster/account
#   workflow/slurm/cluster.sh status    each daemon, sinfo, sacct; rc 0 only when all answer
#   workflow/slurm/cluster.sh down      stop what `up` started (by its pid files), nothing else
#   workflow/slurm/cluster.sh env       where the clients find the cluster (SLURM_CONF)
#
# Needs root and the Debian packages slurm-wlm slurmdbd munge mariadb-server. Everything lives
# under GIWT_SLURM_DIR (default /tmp/giwt-slurm): configs, logs, pid files, state, database;
# the configs are linked into /etc/slurm, SLURM's default path (see link_configs).
# Settings (environment): GIWT_SLURM_CLUSTER (giwt), GIWT_SLURM_ACCOUNT (giwt),
# GIWT_SLURM_PARTITION (debug), GIWT_SLURM_GPUS (generic GPU count the node advertises, 1;
# a count only, no device: it lets a GPU request be scheduled and accounted; 0 = CPU-only),
# GIWT_SLURM_TIMEOUT (seconds to wait for each daemon, 60).
set -euo pipefail

DIR=${GIWT_SLURM_DIR:-/tmp/giwt-slurm}
CLUSTER=${GIWT_SLURM_CLUSTER:-giwt}
ACCOUNT=${GIWT_SLURM_ACCOUNT:-giwt}
PARTITION=${GIWT_SLURM_PARTITION:-debug}
GPUS=${GIWT_SLURM_GPUS:-1}
TIMEOUT=${GIWT_SLURM_TIMEOUT:-60}
CTLD_PORT=6817 SLURMD_PORT=6818 DBD_PORT=6819 DB_PORT=${GIWT_SLURM_DB_PORT:-33061}
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
HOST=$(hostname -s)
MUNGE_SOCKET=/run/munge/munge.socket.2
ETC=/etc/slurm
export SLURM_CONF=$ETC/slurm.conf

die() { echo "cluster.sh: $*" >&2; exit 1; }
log() { echo "cluster.sh: $*" >&2; }

# A daemon is ours and alive when its pid file (written by `up`) names a live process.
alive() { local f=$DIR/run/$1.pid; [[ -s $f ]] && kill -0 "$(cat "$f")" 2>/dev/null; }

# Fail naming the daemon and its log, with the log's last lines.
fail() {
  local name=$1 logf=$2
  echo "cluster.sh: $name did not come up within ${TIMEOUT}s; its log: $logf" >&2
  [[ -f $logf ]] && grep -v pmix "$logf" | tail -n 12 | sed 's/^/    /' >&2
  [[ $name == slurmd ]] && sinfo -h -N -o "    node %N is %t: %E" >&2 2>/dev/null
  exit 1
}

# wait_for NAME LOG CMD...: poll CMD until it succeeds, fail if the daemon dies or time runs out.
wait_for() {
  local name=$1 logf=$2; shift 2
  local end=$((SECONDS + TIMEOUT))
  until "$@" >/dev/null 2>&1; do
    if [[ -f $DIR/run/$name.pid ]] && ! alive "$name"; then
      echo "cluster.sh: $name exited" >&2; fail "$name" "$logf"
    fi
    ((SECONDS < end)) || fail "$name" "$logf"
    sleep 1
  done
}

# start NAME LOG CMD...: run a foreground daemon in its own session, record its pid.
start() {
  local name=$1 logf=$2; shift 2
  if alive "$name"; then log "$name already running (pid $(cat "$DIR/run/$name.pid"))"; return; fi
  setsid "$@" >>"$logf.out" 2>&1 </dev/null &
  echo $! >"$DIR/run/$name.pid"
  log "started $name (pid $!, log $logf)"
}

need_binaries() {
  local b missing=()
  for b in munged mungekey mariadbd mariadb-install-db mariadb slurmdbd slurmctld slurmd \
           sacctmgr sinfo sacct scontrol; do
    command -v "$b" >/dev/null 2>&1 || [[ -x /usr/sbin/$b ]] || missing+=("$b")
  done
  ((${#missing[@]} == 0)) || die "missing ${missing[*]}: apt-get install slurm-wlm slurmdbd munge mariadb-server"
  [[ $(id -u) == 0 ]] || die "needs root (the daemons run as root or switch users)"
}

fill() {  # fill TEMPLATE OUT: substitute the @VAR@ template tokens
  sed -e "s|@DIR@|$DIR|g" -e "s|@HOST@|$HOST|g" -e "s|@CLUSTER@|$CLUSTER|g" \
      -e "s|@PARTITION@|$PARTITION|g" -e "s|@CTLD_PORT@|$CTLD_PORT|g" \
      -e "s|@SLURMD_PORT@|$SLURMD_PORT|g" -e "s|@DBD_PORT@|$DBD_PORT|g" \
      -e "s|@DB_PORT@|$DB_PORT|g" -e "s|@DB_PASS@|$(cat "$DIR/etc/dbpass")|g" \
      -e "s|@HARDWARE@|$HARDWARE|g" -e "s|@GRES@|$GRES|g" -e "s|@GPUS@|$GPUS|g" "$1" >"$2"
}

write_configs() {
  mkdir -p "$DIR"/{etc,log,run,state/slurmctld,state/slurmd}
  chmod 755 "$DIR"
  [[ -s $DIR/etc/dbpass ]] || (umask 077; head -c 18 /dev/urandom | base64 | tr -d '/+=' >"$DIR/etc/dbpass")
  # the node's real CPUs, sockets, cores, threads and memory, as slurmd sees them
  HARDWARE=$(slurmd -C | head -n 1 | tr ' ' '\n' | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore|RealMemory)=' | tr '\n' ' ')
  [[ $HARDWARE == *CPUs=* ]] || die "slurmd -C did not report the node's CPUs"
  GRES=""
  ((GPUS > 0)) && GRES="Gres=gpu:$GPUS"
  fill "$HERE/slurm.conf.in" "$DIR/etc/slurm.conf"
  (umask 077; fill "$HERE/slurmdbd.conf.in" "$DIR/etc/slurmdbd.conf")
  if ((GPUS > 0)); then fill "$HERE/gres.conf.in" "$DIR/etc/gres.conf"; else rm -f "$DIR/etc/gres.conf"; fi
  link_configs
}

# The configs must also sit at SLURM's compiled-in path, /etc/slurm: the executor plugin's
# job step clears every SLURM_* variable (SLURM_CONF too) before its nested srun. up links
# them there, refusing to replace a file it did not link; down removes its links.
link_configs() {
  local f dst
  mkdir -p "$ETC"
  for f in slurm.conf slurmdbd.conf gres.conf; do
    dst=$ETC/$f
    if [[ -e $dst || -L $dst ]] && [[ $(readlink "$dst" || true) != "$DIR/etc/$f" ]]; then
      die "$dst exists and is not cluster.sh's link: a real SLURM configuration is installed here; not touching it"
    fi
    if [[ -f $DIR/etc/$f ]]; then ln -sfn "$DIR/etc/$f" "$dst"; else rm -f "$dst"; fi
  done
}

unlink_configs() {
  local f
  for f in slurm.conf slurmdbd.conf gres.conf; do
    [[ -L $ETC/$f && $(readlink "$ETC/$f") == "$DIR/etc/$f" ]] && rm -f "$ETC/$f"
  done
  return 0
}

munge_ok() { munge -n -S "$MUNGE_SOCKET" | unmunge -S "$MUNGE_SOCKET"; }

up_munge() {
  if munge_ok >/dev/null 2>&1; then log "munged answers on $MUNGE_SOCKET"; return; fi
  [[ -s /etc/munge/munge.key ]] || mungekey --create --keyfile=/etc/munge/munge.key
  chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
  install -d -o munge -g munge -m 755 /run/munge
  install -d -o munge -g munge "$DIR/log/munge"
  start munged "$DIR/log/munge/munged.log" runuser -u munge -- munged --foreground \
    --log-file="$DIR/log/munge/munged.log" --pid-file="$DIR/log/munge/munged.pid"
  wait_for munged "$DIR/log/munge/munged.log" munge_ok
}

db() { mariadb --no-defaults --socket="$DIR/run/mysql/mysqld.sock" -u root "$@"; }

up_mariadb() {
  local data=$DIR/mysql logf=$DIR/log/mariadbd.log
  install -d -o mysql -g mysql "$DIR/run/mysql"
  if [[ ! -d $data/mysql ]]; then
    mariadb-install-db --no-defaults --user=mysql --datadir="$data" --skip-test-db \
      --auth-root-authentication-method=socket >"$DIR/log/mariadb-install-db.log" 2>&1 \
      || fail mariadb-install-db "$DIR/log/mariadb-install-db.log"
  fi
  start mariadbd "$logf" mariadbd --no-defaults --user=mysql --datadir="$data" \
    --socket="$DIR/run/mysql/mysqld.sock" --pid-file="$DIR/run/mysql/mariadbd.pid" \
    --port="$DB_PORT" --bind-address=127.0.0.1 --log-error="$logf" \
    --innodb-buffer-pool-size=128M --innodb-lock-wait-timeout=900
  wait_for mariadbd "$logf" db -e "SELECT 1"
  local pass; pass=$(cat "$DIR/etc/dbpass")
  db -e "CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
         ALTER USER 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
         GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; FLUSH PRIVILEGES;"
}

sacctmgr_ok() { sacctmgr -n list cluster format=cluster; }
# The node is idle; a node drained or down by an earlier run (state is kept in StateSave)
# is resumed; one that drains again keeps its reason, which `fail` then shows.
node_idle() {
  local state; state=$(sinfo -h -n "$HOST" -o %t 2>/dev/null)
  case $state in
    idle) return 0 ;;
    drain* | down* | inval* | drng*) scontrol update nodename="$HOST" state=resume 2>/dev/null; return 1 ;;
    *) return 1 ;;
  esac
}
sacct_ok() { sacct -n -X -S now-1minute; }

register() {  # cluster, account and root's association (idempotent)
  sacctmgr -n list cluster format=cluster%40 | grep -qw "$CLUSTER" \
    || sacctmgr -i add cluster "$CLUSTER" >/dev/null
  sacctmgr -n list account format=account%40 | grep -qw "$ACCOUNT" \
    || sacctmgr -i add account "$ACCOUNT" Cluster="$CLUSTER" Description=giwt Organization=giwt >/dev/null
  sacctmgr -n list assoc where user=root account="$ACCOUNT" format=user%40 | grep -qw root \
    || sacctmgr -i add user root Account="$ACCOUNT" DefaultAccount="$ACCOUNT" Cluster="$CLUSTER" >/dev/null
}

cmd_up() {
  need_binaries
  write_configs
  up_munge
  up_mariadb
  start slurmdbd "$DIR/log/slurmdbd.log" slurmdbd -D
  wait_for slurmdbd "$DIR/log/slurmdbd.log" sacctmgr_ok
  register
  start slurmctld "$DIR/log/slurmctld.log" slurmctld -D -i
  wait_for slurmctld "$DIR/log/slurmctld.log" scontrol ping
  start slurmd "$DIR/log/slurmd.log" slurmd -D
  wait_for slurmd "$DIR/log/slurmd.log" node_idle
  wait_for slurmdbd "$DIR/log/slurmdbd.log" sacct_ok
  log "cluster $CLUSTER is up: partition $PARTITION, account $ACCOUNT, node $HOST idle"
  echo "export SLURM_CONF=$SLURM_CONF"
}

cmd_down() {
  local name pid n
  for name in slurmd slurmctld slurmdbd mariadbd munged; do
    [[ -s $DIR/run/$name.pid ]] || continue
    pid=$(cat "$DIR/run/$name.pid")
    if kill -0 "$pid" 2>/dev/null; then
      kill -TERM -- "-$pid" 2>/dev/null || kill -TERM "$pid"
      for ((n = 0; n < 30; n++)); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
      if kill -0 "$pid" 2>/dev/null; then kill -KILL -- "-$pid" 2>/dev/null || kill -KILL "$pid"; fi
      log "stopped $name (pid $pid)"
    fi
    rm -f "$DIR/run/$name.pid"
  done
  unlink_configs
}

cmd_status() {
  local name rc=0
  for name in munged mariadbd slurmdbd slurmctld slurmd; do
    if alive "$name"; then echo "$name: running (pid $(cat "$DIR/run/$name.pid"))"
    elif [[ $name == munged ]] && munge_ok >/dev/null 2>&1; then echo "munged: running (not started by cluster.sh)"
    else echo "$name: not running (log under $DIR/log)"; rc=3; fi
  done
  [[ -f $SLURM_CONF ]] || { echo "no cluster config at $SLURM_CONF: run cluster.sh up"; return 3; }
  scontrol ping 2>&1 | sed 's/^/scontrol ping: /' || rc=3
  sinfo -N -o "%N %P %t %c %m %G" 2>&1 || rc=3
  if sacct_ok >/dev/null 2>&1; then echo "sacct: answers"; else echo "sacct: no answer (slurmdbd)"; rc=3; fi
  return $rc
}

case ${1:-} in
  up) cmd_up ;;
  down) cmd_down ;;
  status) cmd_status ;;
  env) echo "export SLURM_CONF=$SLURM_CONF" ;;
  *) echo "usage: $0 up|down|status|env" >&2; exit 2 ;;
esac
