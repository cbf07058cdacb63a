#!/usr/bin/env bash
# deploy/tools/pg_scratch.sh DIR PORT init|start|stop|kill|url [tcp]
# A throwaway PostgreSQL 15 cluster (Debian's postgresql-15) in DIR, for the tests and
# benchmarks of the shared timeline: trust authentication for the superuser "tilf" and a
# database "tilf", its socket in DIR on PORT (private: nothing else listens there), and with
# "tcp" also 127.0.0.1:PORT. Runs the server as the postgres user when called as root (initdb
# refuses root). init: initdb (once); start: pg_ctl start, waits until it accepts connections;
# stop: a clean stop; kill: 'pg_ctl stop -m immediate' (a crash: the WAL is replayed on start);
# url: prints the libpq URL of the database "tilf"; db NAME: creates database NAME (if missing)
# and prints its URL.
set -euo pipefail
dir=$1 port=$2 what=$3 arg=${4:-}
tcp=""
[[ $arg == tcp ]] && tcp=tcp
bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
as_owner=()
if [[ $(id -u) -eq 0 ]]; then
  as_owner=(runuser -u postgres --)
fi
data=$dir/data
case "$what" in
  init)
    mkdir -p "$dir"
    [[ $(id -u) -eq 0 ]] && chown postgres: "$dir"
    "${as_owner[@]}" "$bin/initdb" -D "$data" -A trust -U tilf -E UTF8 --no-sync >"$dir/initdb.log"
    ;;
  start)
    listen=""
    [[ $tcp == tcp ]] && listen=127.0.0.1
    "${as_owner[@]}" "$bin/pg_ctl" -D "$data" -l "$dir/server.log" -w -t 30 \
      -o "-k $dir -p $port -c listen_addresses='$listen' -c max_connections=64" start >/dev/null
    "$bin/psql" -h "$dir" -p "$port" -U tilf -d postgres -qAtc \
      "SELECT 1 FROM pg_database WHERE datname = 'tilf'" | grep -q 1 ||
      "$bin/createdb" -h "$dir" -p "$port" -U tilf tilf
    ;;
  stop) "${as_owner[@]}" "$bin/pg_ctl" -D "$data" -w -m fast stop >/dev/null ;;
  kill) "${as_owner[@]}" "$bin/pg_ctl" -D "$data" -w -m immediate stop >/dev/null ;;
  url)
    if [[ $tcp == tcp ]]; then
      echo "postgresql://tilf@127.0.0.1:$port/tilf"
    else
      echo "postgresql://tilf@/tilf?host=$dir&port=$port"
    fi
    ;;
  db)
    [[ $arg =~ ^[a-z][a-z0-9_]*$ ]] || { echo "pg_scratch.sh: bad database name '$arg'" >&2; exit 2; }
    "$bin/psql" -h "$dir" -p "$port" -U tilf -d postgres -qAtc \
      "SELECT 1 FROM pg_database WHERE datname = '$arg'" | grep -q 1 ||
      "$bin/createdb" -h "$dir" -p "$port" -U tilf "$arg"
    echo "postgresql://tilf@/$arg?host=$dir&port=$port"
    ;;
  *) echo "pg_scratch.sh: unknown action '$what' (init|start|stop|kill|url|db)" >&2; exit 2 ;;
esac
