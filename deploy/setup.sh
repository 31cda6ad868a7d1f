#!/usr/bin/env bash
# setup.sh: install the Debian packages prtfarm needs to build, test and run.
# Idempotent: packages already installed are skipped; nothing is fetched when all are there.
# Then the Node packages of tests/js (the export's outside readers) by `npm ci`, skipped when
# node_modules already holds that lock file's versions.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

PACKAGES=(
  build-essential cmake pkg-config g++
  libzmq3-dev libczmq-dev
  libopenmesh-dev
  libopenexr-dev openexr
  libembree-dev
  liblapacke-dev libopenblas-dev
  libsqlite3-dev sqlite3
  libpng-dev
  libcairo2-dev libfontconfig-dev fonts-dejavu-core
  libsodium-dev
  libmicrohttpd-dev
  chromium
  libcmocka-dev
  clang-14 libclang-rt-14-dev
  ca-certificates
  python3 python3-zmq
  slurm-wlm munge
  iproute2 procps
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "setup: not root and no sudo: cannot install packages" >&2; exit 1
  fi
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# Node and npm (tests/test_export.sh): Debian's, unless a node and an npm are there already.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  missing+=(nodejs npm)
fi

if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

js="$root/tests/js"
if cmp -s "$js/package-lock.json" "$js/node_modules/.prt-installed-lock.json"; then
  echo "setup: node packages of tests/js present"
else
  echo "setup: npm ci in tests/js"
  (cd "$js" && npm ci --no-audit --no-fund --loglevel=error)
  cp "$js/package-lock.json" "$js/node_modules/.prt-installed-lock.json"
fi
echo "setup: done"
