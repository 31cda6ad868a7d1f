#!/usr/bin/env bash
# setup.sh: install the Debian packages prtfarm needs to build, test and run.
# Idempotent: packages already installed are skipped; nothing is fetched when all are there.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config g++
  libzmq3-dev libczmq-dev
  libopenmesh-dev
  libopenexr-dev openexr
  libembree-dev
  liblapacke-dev libopenblas-dev
  libsqlite3-dev sqlite3
  libpng-dev
  libsodium-dev
  libmicrohttpd-dev
  chromium
  libcmocka-dev
  clang-14 libclang-rt-14-dev
  ca-certificates
  python3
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

if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
