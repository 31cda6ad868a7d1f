#!/usr/bin/env bash
# test_sh_error.sh: the sh-error study command end to end (the real program, real EXR maps).
# usage: test_sh_error.sh BUILD_DIR
set -u
bin="$1/prt-coordinator"
data="${PRT_DATA_DIR:-$(dirname "$0")/../data}"
pass=0 fail=0
ok() { pass=$((pass + 1)); echo "ok: $*"; }
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }

# Every quad entry within 0.002 of the optimum row, for uni, elat and zp at 900 samples.
for p in uni elat zp; do
  out=$("$bin" sh-error --function hemisphere --pattern "$p" --samples 900 --methods quad,qr \
        --degrees 3-10 --format csv) || { bad "hemisphere $p exited $?"; continue; }
  worst=$(echo "$out" | awk -F, '$1=="quad"{q[$2]=$3} $1=="optimum"{o[$2]=$3}
          END{w=0; n=0; for (d in q) {n++; e=q[d]-o[d]; if (e<0) e=-e; if (e>w) w=e}
              if (n!=8) print "missing"; else printf "%.6f", w}')
  if [ "$worst" != missing ] && awk -v w="$worst" 'BEGIN{exit !(w < 0.002)}'; then
    ok "hemisphere $p: max |quad - optimum| = $worst"
  else
    bad "hemisphere $p: max |quad - optimum| = $worst"; echo "$out"
  fi
  # The optimum of the hemisphere has only odd degrees (and 0): even degrees repeat the last.
  o4=$(echo "$out" | awk -F, '$1=="optimum" && $2==4{print $3}')
  o3=$(echo "$out" | awk -F, '$1=="optimum" && $2==3{print $3}')
  [ -n "$o3" ] && [ "$o3" = "$o4" ] && ok "optimum flat from 3 to 4 ($o3)" || bad "optimum 3 vs 4: $o3 $o4"
done

# Z-P with 151 rings of 302 points integrates degree 300: a degree-150 function is exact.
out=$("$bin" sh-error --function bandlimited:150:1 --pattern zp --samples 45602 --methods quad \
      --degrees 150 --format csv)
e=$(echo "$out" | awk -F, '$1=="quad" && $2==150{print $3}')
if [ -n "$e" ] && awk -v e="$e" 'BEGIN{exit !(e < 1e-10)}'; then ok "bandlimited 150 zp: $e"; else bad "bandlimited 150 zp: '$e'"; fi
echo "$out" | grep -q '^optimum,150,' && ok "optimum row present" || bad "no optimum row"

# The real map: quad, qr and optimum rows for every degree, dominance printed, optimum the least.
map="$data/forest.exr"
out=$("$bin" sh-error --function "env:$map" --pattern zp --samples 2000 --degrees 2-6 --dominance --format csv)
rows=$(echo "$out" | grep -cE '^(quad|qr|optimum),[2-6],')
[ "$rows" = 15 ] && ok "env rows: $rows" || { bad "env rows: $rows"; echo "$out"; }
echo "$out" | grep -qE '^dominance,6,' && ok "dominance line" || bad "no dominance line"
worse=$(echo "$out" | awk -F, '$1!="dominance" && $1!="method"{v[$1","$2]=$3}
        END{n=0; for (d=2; d<=6; d++) if (v["optimum,"d] > v["quad,"d] + 1e-12 || v["optimum,"d] > v["qr,"d] + 1e-12) n++; print n}')
[ "$worse" = 0 ] && ok "optimum never worse than quad or qr" || bad "optimum worse at $worse degrees"

# Bad input: one line on stderr naming the problem, non-zero exit.
expect_error() {
  local want_rc="$1" pattern="$2"; shift 2
  local err rc
  err=$("$bin" sh-error "$@" 2>&1 >/dev/null); rc=$?
  if [ "$rc" = "$want_rc" ] && [ "$(echo "$err" | wc -l)" = 1 ] && echo "$err" | grep -q -- "$pattern"; then
    ok "error rc=$rc: $err"
  else
    bad "args [$*]: rc=$rc (want $want_rc) stderr: $err"
  fi
}
expect_error 2 "unknown sampling pattern 'spiral'" --function hemisphere --pattern spiral --samples 900
expect_error 2 "degrees" --function hemisphere --pattern zp --samples 900 --degrees 5-3
expect_error 2 "degrees" --function hemisphere --pattern zp --samples 900 --degrees 3-99999
expect_error 2 "too few" --function hemisphere --pattern zp --samples 50 --degrees 3-10
expect_error 2 "unknown function" --function square --pattern zp --samples 900
expect_error 2 "unknown option" --function hemisphere --pattern zp --samples 900 --bogus
expect_error 2 "needs a value" --function hemisphere --pattern zp --samples
expect_error 2 "not an integer" --function hemisphere --pattern zp --samples many
expect_error 2 "unknown method" --function hemisphere --pattern zp --samples 900 --methods quad,svd
expect_error 1 "nosuch.exr" --function env:/nonexistent/nosuch.exr --pattern zp --samples 900
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
head -c 3000 "$map" > "$tmp/truncated.exr"
expect_error 1 "truncated.exr" --function "env:$tmp/truncated.exr" --pattern zp --samples 900
echo "this is not an image" > "$tmp/text.exr"
expect_error 1 "text.exr" --function "env:$tmp/text.exr" --pattern zp --samples 900


# A map that is all 0 once its negatives are set to 0: the command warns, in one line (the
# library only flags it), then refuses a function that is 0 everywhere.
printf 'Pf\n2 1\n-1\n\x00\x00\x80\xbf\x00\x00\x00\x00' > "$tmp/negative.pfm"
"$bin" sh-error --function "env:$tmp/negative.pfm" --pattern zp --samples 200 --degrees 2 \
    --format csv >"$tmp/neg.out" 2>"$tmp/neg.err"
want="warning: $tmp/negative.pfm: every value is 0 (1 negative ones set to 0): the light is black"
[ "$(head -1 "$tmp/neg.err")" = "$want" ] && [ "$(grep -c warning "$tmp/neg.err")" = 1 ] &&
    ok "black map: one warning line" || bad "black map: stderr '$(head -c 300 "$tmp/neg.err")'"

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
