#!/usr/bin/env bash
# test_export.sh: `export` end to end on a real mesh (the Chinese dragon, 10,000 vertices)
# baked through a local pool of workers: the .glb passes the Khronos glTF validator with no
# error; glTF-Transform reads the .glb and three.js's PLYLoader the .ply (tests/js, installed
# by deploy/setup.sh); the diffuse light t_v . e from what they read, with e the map's
# coefficients the export wrote, equals render's diffuse layer at every vertex (render
# --vertex-diffuse) to 1e-5 relative, for a turned map; bad input gets one line and the
# documented exit code, and leaves no output file.
# usage: test_export.sh BUILD_DIR
set -u
bin="$1/prt-coordinator"
src="${PRT_SOURCE_DIR:-$(dirname "$0")/..}"
data="${PRT_DATA_DIR:-$src/data}"
js="$src/tests/js"
pass=0 fail=0
ok() { pass=$((pass + 1)); echo "ok: $*"; }
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

if [ ! -d "$js/node_modules/gltf-validator" ] || ! command -v node >/dev/null; then
  echo "FAIL: node or the packages of tests/js are missing (run deploy/setup.sh)"
  exit 1
fi

mesh="$data/ChineseDragon-10kv.off"
map="$data/courtyard.exr"
set=(--mesh "$mesh" --directions 300 --degree 4 --cache "$tmp/cache.db" --workers 2 --quiet)
env=(--env "$map" --env-rotate 30,15,0)

out=$("$bin" export "${set[@]}" "${env[@]}" --format glb --with-coefficients --out "$tmp/d.glb") \
  && ok "export glb: $(echo "$out" | tail -1)" || bad "export glb exited $?: $out"
echo "$out" | tail -1 | grep -q 'format=glb vertices=10000 degree=4 values_per_vertex=25 coefficients=81 ' \
  && ok "glb last line" || bad "glb last line: $out"
out=$("$bin" export "${set[@]}" "${env[@]}" --format ply --out "$tmp/d.ply") \
  && ok "export ply: $(echo "$out" | tail -1)" || bad "export ply exited $?: $out"
echo "$out" | tail -1 | grep -qE 'coefficients=0 jobs=([0-9]+) reused_jobs=\1 ' \
  && ok "second export reuses the bake" || bad "second export baked again: $out"
[ -s "$tmp/d.ply.json" ] && ok "ply sidecar written" || bad "no $tmp/d.ply.json"
out=$("$bin" render "${set[@]}" "${env[@]}" --out "$tmp/r.exr" --width 48 --height 48 \
      --vertex-diffuse "$tmp/vd.npy") && ok "render --vertex-diffuse" || bad "render exited $?: $out"

out=$(node "$js/check_export.mjs" "$tmp/d.glb" "$tmp/d.ply" "$tmp/vd.npy" 1e-5 2>&1)
rc=$?
echo "$out" | sed 's/^/  node: /'
[ "$rc" = 0 ] && ok "outside readers agree with render to 1e-5" || bad "check_export.mjs exited $rc"

# Bad input: one line on stderr naming the problem, exit 2 (command line) or 1 (failure), and
# no output file left behind.
expect_error() {
  local want_rc="$1" pattern="$2" file="$3"; shift 3
  local err rc
  err=$("$bin" export "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" = "$want_rc" ] && [ "$(echo "$err" | wc -l)" = 1 ] && echo "$err" | grep -q -- "$pattern" \
     && [ ! -e "$file" ] && [ ! -e "$file.json" ]; then
    ok "error rc=$rc: $err"
  else
    bad "args [$*]: rc=$rc (want $want_rc) stderr: $err; $file present: $([ -e "$file" ] && echo yes || echo no)"
  fi
}
expect_error 2 "unknown format 'obj'" "$tmp/x.obj" "${set[@]}" --format obj --out "$tmp/x.obj"
expect_error 2 "\-\-out FILE is required" "$tmp/none" "${set[@]}" --format glb
expect_error 2 "\-\-format glb|ply is required" "$tmp/y.glb" "${set[@]}" --out "$tmp/y.glb"
expect_error 2 "unknown option '--bogus'" "$tmp/z.glb" "${set[@]}" --format glb --out "$tmp/z.glb" --bogus
expect_error 1 "cannot write" "$tmp/no/such/dir/a.glb" "${set[@]}" --format glb --out "$tmp/no/such/dir/a.glb"
echo "not a map" > "$tmp/bad.exr"
cp "$tmp/d.glb" "$tmp/old.ply"
expect_error 1 "bad.exr" "$tmp/old.ply" "${set[@]}" --format ply --out "$tmp/old.ply" --env "$tmp/bad.exr"
err=$("$bin" export "${set[@]}" --format glb --out /dev/null --env "$tmp/bad.exr" 2>&1); rc=$?
[ "$rc" = 1 ] && [ -c /dev/null ] && ok "a failure writing to /dev/null leaves the device" \
  || bad "/dev/null: rc=$rc $err"
mkdir "$tmp/ro" && chmod 500 "$tmp/ro"
if [ "$(id -u)" != 0 ]; then
  expect_error 1 "cannot write" "$tmp/ro/a.ply" "${set[@]}" --format ply --out "$tmp/ro/a.ply"
fi
"$bin" export --help | grep -q -- '--with-coefficients' && ok "--help" || bad "--help"

echo "test_export: $pass passed, $fail failed"
[ "$fail" = 0 ]
