#!/usr/bin/env bash
# Runs the browser tests of the admin panel and the client examples of docs/clients/.
#
#   tests/browser/run.sh [path/to/handfit]
#
# Needs Debian's chromium and chromium-driver (apt-get install -y chromium
# chromium-driver), curl and Python 3.9+; installs selenium, pytest and websockets
# with pip when they are missing. Without an argument it builds the debug
# binary with cargo. Starts its own servers on free ports with scratch databases, runs
# the panel's tests, the client examples of docs/clients/ (Python and browser
# JavaScript) and the TLS tests (`handfit cert`'s certificates; curl and the Python client over HTTPS), writes the
# screenshots to docs/screenshots/ (HANDFIT_SCREENSHOTS=DIR puts them elsewhere) and
# exits non-zero on any failure. HANDFIT_TEST_URL and HANDFIT_TEST_ADMIN_TOKEN point it
# at a server started elsewhere instead (see conftest.py for what that server needs).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"

for tool in chromium chromedriver python3 curl; do
  command -v "$tool" >/dev/null || { echo "browser tests: $tool is missing (apt-get install -y chromium chromium-driver python3 curl)" >&2; exit 1; }
done
if ! python3 -c 'import selenium, pytest, websockets' 2>/dev/null; then
  python3 -m pip install --quiet -r "$here/requirements.txt"
fi

if [[ $# -ge 1 ]]; then
  bin="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
else
  (cd "$root" && cargo build --quiet --bin handfit)
  bin="${CARGO_TARGET_DIR:-$root/target}/debug/handfit"
fi
[[ -x "$bin" ]] || { echo "browser tests: no handfit binary at $bin" >&2; exit 1; }

cd "$here"
HANDFIT_BIN="$bin" exec python3 -m pytest -p no:cacheprovider -q "$here"
