#!/usr/bin/env bash
# Checks the handfit image built from a release binary, then runs the black-box suite
# against it. Every check prints `ok ...` or `FAIL ...`; the first failure stops the
# run with a non-zero exit (124 when the time limit is reached).
#
# Usage: tests/deploy/container.sh BINARY
#   BINARY  a release build of handfit (target/release/handfit)
# Environment:
#   HANDFIT_CONTAINER_TEST_TIMEOUT  seconds for the whole run (default 1500)
#   HANDFIT_TEST_IMAGE              tag to build and check (default handfit:test)
#   HANDFIT_CONTAINER_TEST_SUITE    0 to leave out the black-box suite (default 1)
# Needs: a Docker engine, curl, python3 with `websockets` (installed with pip when
# missing), cargo (for the suite). Containers and the volume made here are removed at
# the end; the image stays.
set -euo pipefail

if [ -z "${HANDFIT_CONTAINER_TEST_INNER:-}" ]; then
  export HANDFIT_CONTAINER_TEST_INNER=1
  exec timeout --kill-after=30 "${HANDFIT_CONTAINER_TEST_TIMEOUT:-1500}" "$0" "$@"
fi

[ $# -eq 1 ] || { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
binary=$(realpath "$1")
repo=$(cd "$(dirname "$0")/../.." && pwd)
image=${HANDFIT_TEST_IMAGE:-handfit:test}
run=ct-$$-$RANDOM
volume=handfit-$run
token=admin-$run-$RANDOM
recording=$repo/profiles/user-17.6.recording.json
tmp=$(mktemp -d)
containers=()
ws_pid=""
passed=0

cleanup() {
  local rc=$?
  [ -z "$ws_pid" ] || kill "$ws_pid" 2>/dev/null || true
  if [ $rc -ne 0 ] && [ ${#containers[@]} -gt 0 ]; then
    for c in "${containers[@]}"; do
      echo "--- last log lines of $c:" >&2
      docker logs --tail 20 "$c" 2>&1 | sed 's/^/    /' >&2 || true
    done
  fi
  for c in "${containers[@]}"; do docker rm -f "$c" >/dev/null 2>&1 || true; done
  docker volume rm "$volume" >/dev/null 2>&1 || true
  rm -rf "$tmp"
  if [ $rc -eq 124 ] || [ $rc -eq 143 ]; then
    echo "FAIL time limit of ${HANDFIT_CONTAINER_TEST_TIMEOUT:-1500} s reached" >&2
  fi
  echo "container: $passed passed, $([ $rc -eq 0 ] && echo 0 || echo 1) failed"
  exit $rc
}
trap cleanup EXIT
trap 'exit 124' TERM INT

ok() { passed=$((passed + 1)); echo "ok   $*"; }
fail() { echo "FAIL $*" >&2; exit 1; }
step() { echo "== $*"; }
# A value from JSON on standard input: json 'EXPRESSION over d'.
json() { python3 -c "import json, sys; d = json.load(sys.stdin); print($1)"; }
api() { curl -sS -m 10 -H "Authorization: Bearer $token" "$@"; }

# Starts a container on the volume; sets $name and $port.
start() {
  name=handfit-$run-$1
  shift
  docker run -d --name "$name" --read-only -v "$volume:/data" -p 127.0.0.1::8080 \
    -e HANDFIT_ADMIN_TOKEN="$token" "$@" "$image" >/dev/null
  containers+=("$name")
  port=$(docker port "$name" 8080/tcp | head -n 1 | sed 's/.*://')
  [ -n "$port" ] || fail "$name: no host port for 8080"
}

# Waits until the container's health check says healthy (at most $1 s).
wait_healthy() {
  local limit=$1 t0=$SECONDS status
  while :; do
    status=$(docker inspect -f '{{.State.Health.Status}}' "$name")
    [ "$status" = healthy ] && { ok "$name: health check healthy after $((SECONDS - t0)) s"; return; }
    [ "$(docker inspect -f '{{.State.Running}}' "$name")" = true ] || fail "$name exited while starting"
    [ $((SECONDS - t0)) -lt "$limit" ] || fail "$name: health '$status' after $limit s"
    sleep 1
  done
}

python3 -c 'import websockets' 2>/dev/null || {
  echo "installing websockets with pip"
  python3 -m pip install -q 'websockets>=13,<18'
}

step "image from $binary"
t0=$SECONDS
"$repo/deploy/build-image.sh" "$binary" "$image"
ok "image $image built in $((SECONDS - t0)) s"
config=$(docker image inspect -f '{{json .Config}}' "$image")
[ "$(json 'd["User"]' <<<"$config")" = 10001:10001 ] || fail "image user is not 10001:10001"
[ "$(json 'list(d["Volumes"])' <<<"$config")" = "['/data']" ] || fail "image volumes are not just /data"
[ "$(json 'd["StopSignal"]' <<<"$config")" = SIGTERM ] || fail "image stop signal is not SIGTERM"
json '" ".join(d["Healthcheck"]["Test"])' <<<"$config" | grep -q /readyz || fail "image health check does not ask /readyz"
ok "image config: user 10001:10001, volume /data, stop signal SIGTERM, health check on /readyz"

step "first container (read-only root, volume $volume on /data)"
start a
for _ in $(seq 100); do
  docker logs "$name" 2>/dev/null | grep -q '^handfit listening on http://0.0.0.0:8080$' && break
  sleep 0.2
done
docker logs "$name" 2>/dev/null | grep -q '^handfit listening on http://0.0.0.0:8080$' ||
  fail "$name did not print 'handfit listening on http://0.0.0.0:8080'"
ok "$name listening (host port $port)"
wait_healthy 60

uids=$(docker exec "$name" sh -c 'grep -E "^(Uid|Gid):" /proc/1/status' | awk '{print $2, $3, $4, $5}' | sort -u)
[ "$uids" = "10001 10001 10001 10001" ] || fail "the server runs with uids/gids '$uids', not 10001"
docker exec "$name" cat /proc/1/cmdline | tr '\0' ' ' | grep -q '^handfit serve' ||
  fail "PID 1 is not handfit serve"
ok "PID 1 is 'handfit serve' with real, effective, saved and fs uid and gid 10001"

[ "$(docker inspect -f '{{.HostConfig.ReadonlyRootfs}}' "$name")" = true ] || fail "root is not read-only"
mounts=$(docker inspect -f '{{range .Mounts}}{{.Destination}}:{{.RW}} {{end}}{{range $k, $v := .HostConfig.Tmpfs}}tmpfs:{{$k}} {{end}}' "$name")
[ "$mounts" = "/data:true " ] || fail "writable mounts are '$mounts', not just /data"
for path in /tmp /var/tmp /usr/local/bin /; do
  if docker exec "$name" sh -c "touch '$path/.probe'" 2>/dev/null; then fail "$path is writable"; fi
done
docker exec "$name" sh -c 'touch /data/.probe && rm /data/.probe' || fail "/data is not writable"
docker exec "$name" test -s /data/handfit.db || fail "no /data/handfit.db"
ok "read-only root (/, /tmp, /var/tmp, /usr/local/bin refuse writes), no tmpfs, only /data writable, database at /data/handfit.db"

base_persons=$(api "http://127.0.0.1:$port/v1/base-persons" | json 'len(d["base_persons"])')
[ "$base_persons" -ge 2 ] || fail "only $base_persons bundled base persons loaded"
ok "bundled profiles loaded: $base_persons base persons"

step "data on the volume"
fist=$(python3 -c "import json; print(json.dumps(json.load(open('$recording'))['fist'][:10]))")
code=$(api -o "$tmp/cal.json" -w '%{http_code}' -H 'Content-Type: application/json' \
  -d "{\"user\": \"$run\", \"fist\": $fist}" "http://127.0.0.1:$port/v1/calibrations")
[ "$code" = 201 ] || fail "POST /v1/calibrations answered $code: $(cat "$tmp/cal.json")"
cal=$(json 'd["id"]' <"$tmp/cal.json")
api -f "http://127.0.0.1:$port/v1/calibrations/$cal" >"$tmp/cal-before.json"
ok "calibration $cal created for user $run"

step "docker stop ends a live stream with close code 1001"
python3 "$repo/tests/deploy/ws_hold.py" "ws://127.0.0.1:$port/v1/calibrations/$cal/stream" \
  "$recording" --frames 20 --wait 60 --expect-code 1001 >"$tmp/ws.out" 2>"$tmp/ws.err" &
ws_pid=$!
for _ in $(seq 100); do
  grep -q '^streaming 20$' "$tmp/ws.out" && break
  kill -0 $ws_pid 2>/dev/null || fail "stream client ended early: $(cat "$tmp/ws.err")"
  sleep 0.2
done
grep -q '^streaming 20$' "$tmp/ws.out" || fail "stream client did not get 20 answers in 20 s"
live=$(api -f "http://127.0.0.1:$port/v1/sessions" |
  json "[s['frames'] for s in d['live'] if s['calibration_id'] == '$cal']")
[ "$live" = "[20]" ] || fail "GET /v1/sessions lists the live stream as $live, not [20]"
ok "stream live: 20 frames answered, listed in GET /v1/sessions"
t0=$(date +%s.%N)
docker stop -t 10 "$name" >/dev/null
stop_s=$(python3 -c "import time; print(f'{time.time() - $t0:.2f}')")
ws_rc=0
wait $ws_pid || ws_rc=$?
ws_pid=""
[ $ws_rc -eq 0 ] || fail "stream client: $(cat "$tmp/ws.err") $(cat "$tmp/ws.out")"
grep -q '^closed 1001$' "$tmp/ws.out" || fail "stream client saw: $(cat "$tmp/ws.out")"
exit_code=$(docker inspect -f '{{.State.ExitCode}}' "$name")
[ "$exit_code" = 0 ] || fail "server exit code $exit_code after docker stop (137 means it was killed)"
ok "docker stop took $stop_s s: the client got close code 1001, the server exited 0"

step "new container on the same volume"
docker rm "$name" >/dev/null
# The black-box suite below runs against this one: it is one client (the admin token)
# that makes hundreds of model fits in a few minutes, so the per-client rate limits
# are off, as the suite's harness asks of a server it is pointed at.
start b -e HANDFIT_FIT_RATE=0 -e HANDFIT_ESTIMATE_RATE=0
wait_healthy 60
api -f "http://127.0.0.1:$port/v1/calibrations/$cal" >"$tmp/cal-after.json"
python3 -c "import json, sys; sys.exit(json.load(open('$tmp/cal-before.json')) != json.load(open('$tmp/cal-after.json')))" ||
  fail "calibration $cal differs after the container was recreated"
ok "calibration $cal found whole after removing and recreating the container"
after=$(api "http://127.0.0.1:$port/v1/base-persons" | json 'len(d["base_persons"])')
[ "$after" = "$base_persons" ] || fail "$after base persons after the restart, $base_persons before"
ok "still $after base persons (bundled profiles are not loaded twice)"
recorded=$(api -f "http://127.0.0.1:$port/v1/sessions" |
  json "[(s['close_code'], s['frames']) for s in d['recent'] if s['calibration_id'] == '$cal']")
[ "$recorded" = "[(1001, 20)]" ] || fail "GET /v1/sessions records the stream as $recorded, not [(1001, 20)]"
ok "the stream is recorded in GET /v1/sessions with close code 1001 and 20 frames"

if [ "${HANDFIT_CONTAINER_TEST_SUITE:-1}" != 0 ]; then
  step "black-box suite against $name (http://127.0.0.1:$port)"
  t0=$SECONDS
  suite_rc=0
  (cd "$repo" && HANDFIT_TEST_URL="http://127.0.0.1:$port" HANDFIT_TEST_ADMIN_TOKEN="$token" \
    cargo test --locked --test it 2>&1) | tee "$tmp/suite.log" || suite_rc=$?
  [ $suite_rc -eq 0 ] || fail "black-box suite failed against the container (exit $suite_rc)"
  result=$(grep -E '^test result: ' "$tmp/suite.log" | tail -n 1)
  skipped=$(grep -c 'skipped (needs its own server)' "$tmp/suite.log" || true)
  ok "black-box suite passed against the container in $((SECONDS - t0)) s: ${result#test result: } ($skipped tests need their own server and skipped)"
  [ "$(docker inspect -f '{{.State.Health.Status}}' "$name")" = healthy ] || fail "$name is not healthy after the suite"
  ok "$name still healthy after the suite"
fi
