#!/usr/bin/env bash
# Fetches MuJoCo 3.17.0 for `--features mujoco`: the PyPI wheel (pinned by URL and SHA-256),
# of which only the C library and its headers are kept, in tools/mujoco/dist/ (ignored by
# git). The plant's build script links that directory and bakes it into the binaries' rpath,
# so nothing else is to be set. 3.17.0 exactly: other versions step to other bits, and
# mujoco-rs 7.0.0 binds this one.
set -euo pipefail
cd "$(dirname "$0")"
url=https://files.pythonhosted.org/packages/90/b8/1d1ccbee32bf9ffc26fe2f62207c4bae173c8791ee0da437c821c12a5c26/mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
sha256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
if [ -f dist/lib/libmujoco.so.3.17.0 ] && [ -f dist/include/mujoco/mujoco.h ]; then
  echo "tools/mujoco/dist: MuJoCo 3.17.0 already there"
  exit 0
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
curl --fail --location --silent --show-error --retry 3 -o "$tmp/mujoco.whl" "$url"
echo "$sha256  $tmp/mujoco.whl" | sha256sum --check --quiet
unzip -q "$tmp/mujoco.whl" 'mujoco/libmujoco.so.3.17.0' 'mujoco/include/mujoco/*' -d "$tmp/x"
rm -rf dist.new
mkdir -p dist.new/lib
mv "$tmp/x/mujoco/include" dist.new/include
mv "$tmp/x/mujoco/libmujoco.so.3.17.0" dist.new/lib/
# The linker's name for it (the SONAME stays libmujoco.so.3.17.0).
ln -s libmujoco.so.3.17.0 dist.new/lib/libmujoco.so
rm -rf dist
mv dist.new dist
echo "tools/mujoco/dist: MuJoCo 3.17.0 (library and headers)"
