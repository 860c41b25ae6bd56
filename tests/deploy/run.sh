#!/usr/bin/env bash
# The container checks of a clean checkout, from nothing: the base images from Debian's
# packages (deploy/images.sh), the release binary, the handfit image with its checks
# (tests/deploy/container.sh), the balancer and images in Compose (tests/deploy/stack.sh)
# and the faults of the replicas (tests/deploy/test_replicas.py, with pytest). Prints how
# long each step took; stops at the first that fails, with its exit code. The last line
# is pytest's for the replica faults (`6 passed in ...s`).
#
# Usage: tests/deploy/run.sh [BINARY]   (as root: debootstrap and chroot make the base images)
#   BINARY  a release build of handfit to put in the image (as .ci/run passes the one
#           it built); without it, `cargo build --release` makes one
# Needs: a Docker engine, docker-compose (or `docker compose`), cargo, curl, python3
# (pip installs `websockets` and `pytest` when missing). CARGO_TARGET_DIR is honoured;
# HANDFIT_IMAGES_CACHE is deploy/images.sh's cache folder.
set -euo pipefail
cd "$(dirname "$0")/../.."

target=${CARGO_TARGET_DIR:-target}
export HANDFIT_TEST_IMAGE=handfit:test HANDFIT_IMAGE=handfit:test
t_all=$SECONDS
step() {
  local name=$1 t0=$SECONDS
  shift
  echo "== tests/deploy/run.sh: $name"
  "$@"
  echo "== tests/deploy/run.sh: $name took $((SECONDS - t0)) s"
}

python3 -c 'import pytest' 2>/dev/null || {
  echo "installing pytest with pip"
  python3 -m pip install -q pytest
}
# HANDFIT_IMAGES_REBUILD=1 rebuilds the base images even when they are up to date.
step "base images" deploy/images.sh ${HANDFIT_IMAGES_REBUILD:+--rebuild}
if [ $# -ge 1 ]; then
  binary=$1
else
  step "release binary" cargo build --release --locked --bin handfit
  binary=$target/release/handfit
fi
step "image checks" tests/deploy/container.sh "$binary"
step "stack checks" tests/deploy/stack.sh
echo "== tests/deploy/run.sh: all but the replica faults took $((SECONDS - t_all)) s"
echo "== tests/deploy/run.sh: replica faults"
# Last, so that its closing line is the run's; pytest prints its own time.
exec python3 -m pytest -q -p no:cacheprovider tests/deploy/test_replicas.py
