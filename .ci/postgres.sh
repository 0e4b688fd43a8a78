#!/usr/bin/env bash
# Start a PostgreSQL server on 127.0.0.1:5432 for the distributed-tuning tests, installing Debian's package where
# the machine has none, with a role and a database for the tests (idempotent: a running server is reused).
# Prints the URL the tests read from SB3_ROBUST_POSTGRES_URL.
set -euo pipefail
USER_NAME=sb3_robust
DB_NAME=sb3_robust
if ! command -v pg_lsclusters > /dev/null; then
    apt-get update -q >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q postgresql >&2
fi
read -r VERSION CLUSTER <<< "$(pg_lsclusters --no-header | awk 'NR == 1 {print $1, $2}')"
if [ -z "${VERSION:-}" ]; then
    VERSION="$(ls /usr/lib/postgresql | sort -V | tail -n 1)"
    CLUSTER=main
    pg_createcluster "$VERSION" "$CLUSTER" >&2
fi
pg_ctlcluster "$VERSION" "$CLUSTER" start >&2 2> /dev/null || true
for _ in $(seq 60); do
    pg_isready -q -h 127.0.0.1 -p 5432 && break
    sleep 0.5
done
pg_isready -h 127.0.0.1 -p 5432 > /dev/null
as_postgres() { su postgres -c "psql -v ON_ERROR_STOP=1 -qtAc \"$1\""; }
if [ "$(as_postgres "SELECT 1 FROM pg_roles WHERE rolname = '$USER_NAME'")" != "1" ]; then
    as_postgres "CREATE ROLE $USER_NAME LOGIN PASSWORD '$USER_NAME'"
fi
if [ "$(as_postgres "SELECT 1 FROM pg_database WHERE datname = '$DB_NAME'")" != "1" ]; then
    as_postgres "CREATE DATABASE $DB_NAME OWNER $USER_NAME"
fi
echo "postgresql://$USER_NAME:$USER_NAME@127.0.0.1:5432/$DB_NAME"
