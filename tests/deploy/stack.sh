#!/usr/bin/env bash
# Tries the images and the balancer of deploy/compose.yaml, with the replicas on the
# SQLite stand-in (compose.sqlite.yaml: one database file they share): the PostgreSQL
# image is created, listens on its network and takes password logins; the balancer
# passes WebSocket streams (and their close code 1001 when a replica stops),
# health-checks replicas on /readyz, drops a stopped one without failing a request and
# takes it back when it returns. The faults of the replicas themselves are
# tests/deploy/test_replicas.py's. Prints `ok ...` or `FAIL ...` per check; the first failure
# stops the run with a non-zero exit.
#
# Usage: tests/deploy/stack.sh
# Needs: the images of deploy/images.sh and HANDFIT_IMAGE (default handfit:test, from
# deploy/build-image.sh), docker-compose (or `docker compose`), curl, python3 with
# `websockets`. Environment: HANDFIT_STACK_TEST_TIMEOUT seconds (default 600).
set -euo pipefail

if [ -z "${HANDFIT_STACK_TEST_INNER:-}" ]; then
  export HANDFIT_STACK_TEST_INNER=1
  exec timeout --kill-after=30 "${HANDFIT_STACK_TEST_TIMEOUT:-600}" "$0" "$@"
fi

repo=$(cd "$(dirname "$0")/../.." && pwd)
project=handfit-stack-$$
recording=$repo/profiles/user-17.6.recording.json
tmp=$(mktemp -d)
ws_pid=""
passed=0
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
export HANDFIT_IMAGE=${HANDFIT_IMAGE:-handfit:test}
export HANDFIT_DB_PASSWORD=db-$RANDOM$RANDOM HANDFIT_ADMIN_TOKEN=admin-$RANDOM$RANDOM
HANDFIT_PORT=$(free_port)
HANDFIT_STATUS_PORT=$(free_port)
export HANDFIT_PORT HANDFIT_STATUS_PORT
if docker compose version >/dev/null 2>&1; then compose_cmd=(docker compose); else compose_cmd=(docker-compose); fi
compose() { "${compose_cmd[@]}" -p "$project" -f "$repo/deploy/compose.yaml" -f "$repo/deploy/compose.sqlite.yaml" "$@"; }
url=http://127.0.0.1:$HANDFIT_PORT

cleanup() {
  local rc=$?
  [ -z "$ws_pid" ] || kill "$ws_pid" 2>/dev/null || true
  if [ $rc -ne 0 ]; then compose logs --tail 15 2>&1 | sed 's/^/    /' >&2 || true; fi
  compose down -v -t 5 >/dev/null 2>&1 || true
  rm -rf "$tmp"
  [ $rc -ne 124 ] || echo "FAIL time limit of ${HANDFIT_STACK_TEST_TIMEOUT:-600} s reached" >&2
  echo "stack: $passed passed, $([ $rc -eq 0 ] && echo 0 || echo 1) failed"
  exit $rc
}
trap cleanup EXIT
trap 'exit 124' TERM INT

ok() { passed=$((passed + 1)); echo "ok   $*"; }
fail() { echo "FAIL $*" >&2; exit 1; }
step() { echo "== $*"; }
json() { python3 -c "import json, sys; d = json.load(sys.stdin); print($1)"; }
api() { curl -sS -m 10 -H "Authorization: Bearer $HANDFIT_ADMIN_TOKEN" "$@"; }
# The balancer's replica slots and their states (haproxy's status CSV: pxname, svname,
# status), and how many are fully UP (not "UP 1/2", which is going down).
states() {
  curl -sS -m 5 "http://127.0.0.1:$HANDFIT_STATUS_PORT/;csv" |
    awk -F, '$1 == "replicas" && $2 != "BACKEND" && $18 !~ /MAINT/ { printf "%s=%s ", $2, $18 }'
}
# "N M": N slots fully UP, M slots UP at all (M > N while one is going down).
up_count() {
  curl -sS -m 5 "http://127.0.0.1:$HANDFIT_STATUS_PORT/;csv" |
    awk -F, '$1 == "replicas" && $2 != "BACKEND" { if ($18 == "UP") n++; if ($18 ~ /^UP/) m++ }
             END { print n + 0, m + 0 }'
}
wait_up() {
  local want=$1 limit=$2 t0=$SECONDS
  until [ "$(up_count)" = "$want $want" ]; do
    [ $((SECONDS - t0)) -lt "$limit" ] || fail "the balancer has replicas $(states)after $limit s, not $want up"
    sleep 0.5
  done
  ok "the balancer has $want replica(s) up after $((SECONDS - t0)) s ($(states))"
}
container_of() { compose ps -q "$1" | head -n 1; }

step "stack '$project' with one replica (service on 127.0.0.1:$HANDFIT_PORT)"
t0=$SECONDS
compose up -d --scale handfit=1 >"$tmp/up.log" 2>&1 || { cat "$tmp/up.log" >&2; fail "compose up failed"; }
ok "compose up (postgres healthy, replica healthy, balancer started) in $((SECONDS - t0)) s"

step "PostgreSQL image"
network=${project}_back
who=$(docker run --rm --network "$network" --entrypoint psql handfit-base/postgres:15 \
  "postgresql://handfit:$HANDFIT_DB_PASSWORD@postgres:5432/handfit" -Atc "select current_user || ' ' || current_database()")
[ "$who" = "handfit handfit" ] || fail "psql over the network answered '$who'"
ok "password login over the replicas' network to PostgreSQL as handfit to database handfit"
if docker run --rm --network "$network" --entrypoint psql handfit-base/postgres:15 \
  "postgresql://handfit:wrong@postgres:5432/handfit" -Atc 'select 1' >/dev/null 2>&1; then
  fail "a wrong password was accepted"
fi
ok "a wrong password is refused"

step "balancer"
for _ in $(seq 60); do
  [ "$(curl -s -o /dev/null -w '%{http_code}' "$url/readyz")" = 200 ] && break
  sleep 0.5
done
[ "$(curl -s -o /dev/null -w '%{http_code}' "$url/readyz")" = 200 ] || fail "GET /readyz through the balancer is not 200"
[ "$(curl -s -o /dev/null -w '%{http_code}' "$url/balancer/healthz")" = 200 ] || fail "/balancer/healthz is not 200"
ok "GET /readyz and /balancer/healthz through the balancer: 200"
wait_up 1 30

fist=$(python3 -c "import json; print(json.dumps(json.load(open('$recording'))['fist'][:10]))")
cal=$(api -f -H 'Content-Type: application/json' -d "{\"user\": \"$project\", \"fist\": $fist}" \
  "$url/v1/calibrations" | json 'd["id"]')
python3 "$repo/tests/deploy/ws_hold.py" "ws://127.0.0.1:$HANDFIT_PORT/v1/calibrations/$cal/stream" \
  "$recording" --frames 20 --wait 60 --expect-code 1001 >"$tmp/ws.out" 2>"$tmp/ws.err" &
ws_pid=$!
for _ in $(seq 100); do
  grep -q '^streaming 20$' "$tmp/ws.out" && break
  kill -0 $ws_pid 2>/dev/null || fail "stream client ended early: $(cat "$tmp/ws.err")"
  sleep 0.2
done
grep -q '^streaming 20$' "$tmp/ws.out" || fail "no 20 answers through the balancer in 20 s"
ok "a WebSocket stream through the balancer: 20 frames answered"
replica=$(container_of handfit)
docker stop -t 10 "$replica" >/dev/null
rc=0
wait $ws_pid || rc=$?
ws_pid=""
[ $rc -eq 0 ] || fail "through the balancer: $(cat "$tmp/ws.err")"
ok "stopping the replica ends the stream with close code 1001 through the balancer"
wait_up 0 15
[ "$(curl -s -o /dev/null -w '%{http_code}' "$url/balancer/healthz")" = 503 ] ||
  fail "/balancer/healthz is not 503 with no replica up"
ok "/balancer/healthz answers 503 with no replica up"

step "three replicas"
compose up -d --scale handfit=3 >"$tmp/up.log" 2>&1 || { cat "$tmp/up.log" >&2; fail "scaling to 3 failed"; }
wait_up 3 60
victim=$(compose ps -q handfit | sed -n 2p)
# Requests all the while one replica stops and starts again: none may fail (a refused
# connection is retried on another replica).
python3 - "$url/readyz" "$tmp/load.stop" >"$tmp/load.out" <<'EOF' &
import os, sys, time, urllib.request
codes = {}
end = time.time() + 120
while time.time() < end and not os.path.exists(sys.argv[2]):
    try:
        code = urllib.request.urlopen(sys.argv[1], timeout=5).status
    except Exception as e:  # an HTTP error or a broken connection both count
        code = getattr(e, "code", type(e).__name__)
    codes[code] = codes.get(code, 0) + 1
    time.sleep(0.02)
print(codes)
EOF
load_pid=$!
sleep 1
docker stop -t 10 "$victim" >/dev/null
wait_up 2 20
docker start "$victim" >/dev/null
wait_up 3 60
# A while longer: the restarted replica takes traffic again.
sleep 3
touch "$tmp/load.stop"
wait $load_pid
codes=$(cat "$tmp/load.out")
python3 -c "import sys; d = eval(sys.argv[1]); sys.exit(set(d) != {200} or d[200] < 100)" "$codes" ||
  fail "requests while a replica stopped and started again: $codes"
ok "no request failed while a replica stopped and started again: $codes"
