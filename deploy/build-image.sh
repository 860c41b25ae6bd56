#!/usr/bin/env bash
# Builds the handfit image from an already compiled release binary, with no container
# registry: the Dockerfile as it is, with both stages based on handfit-base/runtime
# (made here by deploy/images.sh when missing or out of date) and the build stage
# taking the binary instead of compiling it (HANDFIT_BINARY=prebuilt).
#
# Usage: deploy/build-image.sh BINARY [TAG]      (TAG: default handfit:latest)
#   BINARY  a release build of handfit for linux/amd64 glibc (bookworm), for example
#           target/release/handfit after `cargo build --release --locked --bin handfit`
set -euo pipefail

[ $# -ge 1 ] && [ $# -le 2 ] || { sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
binary=$1
tag=${2:-handfit:latest}
repo=$(cd "$(dirname "$0")/.." && pwd)
base=handfit-base/runtime:bookworm

[ -f "$binary" ] && [ -x "$binary" ] || { echo "build-image: no executable at '$binary'" >&2; exit 2; }
"$repo/deploy/images.sh" runtime

# The build context: the checkout without .git and build output, plus the binary at
# prebuilt/handfit, sent to the engine as a tar stream (nothing is written to the tree).
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
mkdir "$stage/prebuilt"
cp "$binary" "$stage/prebuilt/handfit"
# Left out too: what the image never takes (docs/ is in .dockerignore) and what test
# suites running beside this one write into the checkout (screenshots under docs/,
# pytest's and hypothesis's caches): a file changing while tar reads it fails the build.
excludes=(--exclude=./.git --exclude=./target --exclude=./prebuilt --exclude=./docs
  --exclude=./.hypothesis --exclude=.pytest_cache --exclude=__pycache__)
if [ -n "${CARGO_TARGET_DIR:-}" ]; then
  case $(realpath -m "$CARGO_TARGET_DIR") in
    "$repo"/*) excludes+=("--exclude=./$(realpath -m --relative-to="$repo" "$CARGO_TARGET_DIR")") ;;
  esac
fi
start=$SECONDS
# GNU tar exits 1 when a file or folder changed while it read it: with the volatile
# paths left out, that can only be a folder's listing (a cache made in the checkout's
# root), which the image does not take; 2 and above are real failures.
{ tar -c --warning=no-file-changed "${excludes[@]}" -C "$repo" . -C "$stage" prebuilt || [ $? -eq 1 ]; } |
  docker build -q -t "$tag" \
    --build-arg RUST_IMAGE="$base" --build-arg RUNTIME_IMAGE="$base" \
    --build-arg HANDFIT_BINARY=prebuilt - >/dev/null
echo "build-image: $tag built in $((SECONDS - start)) s from $binary" \
  "($(docker image inspect -f '{{.Size}}' "$tag" | awk '{printf "%.0f MB", $1/1e6}'))" >&2
