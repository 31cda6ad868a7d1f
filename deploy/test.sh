#!/usr/bin/env bash
# test.sh: everything needed to run prtfarm's tests on a fresh machine: install packages,
# fetch the real data, configure with sanitizers, build, run every test (the short runs of
# the fuzz targets among them, docs/fuzzing.md).
#   deploy/test.sh            # the full suite
#   deploy/test.sh -R sh      # extra arguments go to ctest
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

deploy/setup.sh
deploy/fetch-data.sh

build="${PRT_TEST_BUILD:-build-test}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPRT_SANITIZE=ON -DPRT_WERROR=ON >/dev/null
cmake --build "$build" -j"$(nproc)"
cd "$build"
ctest --output-on-failure -j"$(nproc)" "$@"
