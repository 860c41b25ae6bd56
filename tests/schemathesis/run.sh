#!/usr/bin/env bash
# Runs schemathesis over openapi.yaml against the real binary, every check, a fixed
# seed: starts `handfit serve` on a free port with a scratch database (the bundled base
# persons loaded, so calibrations can be made), runs, stops the server.
#
#   tests/schemathesis/run.sh [extra schemathesis arguments]
#
# HANDFIT_BIN: the binary (default: target/release/handfit, built when missing).
# SCHEMATHESIS_SEED, SCHEMATHESIS_MAX_EXAMPLES: the seed (default 20260821) and the
# test cases per operation (default 100). Needs `pip install schemathesis==4.32.5`.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${HANDFIT_BIN:-$root/target/release/handfit}
if [[ ! -x $bin ]]; then
  (cd "$root" && cargo build --release --bin handfit)
fi
seed=${SCHEMATHESIS_SEED:-20260821}
examples=${SCHEMATHESIS_MAX_EXAMPLES:-100}
token=schemathesis-admin-token
scratch=$(mktemp -d)
out=$scratch/serve.out
cleanup() {
  if [[ -n ${pid:-} ]]; then kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; fi
  rm -rf "$scratch"
}
trap cleanup EXIT
# The per-client rate limits are off: schemathesis sends every case at once from one
# client, hundreds of model fits a minute, so with them on most cases would get 429
# rather than reach the checks being tested (the limits: tests/it/limits.rs).
RUST_LOG=warn "$bin" serve --addr 127.0.0.1:0 --database-url "sqlite://$scratch/st.db" \
  --admin-token "$token" --fit-rate 0 --estimate-rate 0 >"$out" 2>"$scratch/serve.err" &
pid=$!
for _ in $(seq 1 100); do
  url=$(sed -n 's/^handfit listening on //p' "$out")
  [[ -n $url ]] && break
  sleep 0.1
done
if [[ -z ${url:-} ]]; then
  echo "handfit serve did not start:" >&2
  cat "$scratch/serve.err" >&2
  exit 1
fi
# The stream route is left out: a schema-valid request to it is a WebSocket upgrade,
# answered 101, after which the connection speaks WebSocket, not HTTP. Its refusals
# and its protocol are checked by the integration tests (tests/it/ws.rs) instead.
st --config-file "$root/tests/schemathesis/schemathesis.toml" run "$root/openapi.yaml" --url "$url" \
  --checks all --seed "$seed" --max-examples "$examples" --workers 1 \
  --header "Authorization: Bearer $token" \
  --exclude-path '/v1/calibrations/{id}/stream' \
  --request-timeout 30 --no-color "$@"
