#!/usr/bin/env bash
# test_view_browser.sh: the viewer page in a real browser against `render`. A running `view`
# serves a 10k-vertex mesh; headless Chromium (software GL) loads the page with the camera,
# map, rotation, degree and material fixed in its address (diffuse only, ks 0), and its first
# frame is compared with `render` of the same scene over the pixels both cover: relative L2
# error of the linear image under 2%. Then the map is turned through the page's own handler
# (the one a drag calls): the image changes and matches `render --env-rotate` of the same
# angles, also with the relight in worker threads instead of the GPU pass, and after a mouse
# drag on the canvas matches render of the angle the drag set; degree 2 (the
# prefix of the baked c) matches `render --degree 2`; shadows off is brighter. Exits 77 (skipped) without chromium.
# Usage: tests/test_view_browser.sh BUILD_DIR
set -u
BIN=$(cd "$1" && pwd)
C="$BIN/prt-coordinator"
HERE=$(cd "$(dirname "$0")" && pwd)
DATA=${PRT_DATA_DIR:-$HERE/../data}
MESH="$DATA/ChineseDragon-10kv.off"
[ -f "$MESH" ] && [ -f "$DATA/courtyard.exr" ] || { echo "skipped: no $MESH or courtyard.exr"; exit 77; }
command -v chromium >/dev/null || { echo "skipped: no chromium (deploy/setup.sh installs it)"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_view_browser.XXXXXX")
VIEW_PID=
trap '[ -n "$VIEW_PID" ] && kill "$VIEW_PID" 2>/dev/null; rm -rf "$T"' EXIT
fails=0
check() { # name, got, want
    if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: got '$2', want '$3'"; fails=$((fails + 1)); fi
}
value() { sed -n "s/^$1=//p" "$2"; }
below() { python3 -c "import sys; print(int(float(sys.argv[1]) < float(sys.argv[2])))" "$1" "$2"; }

FARM=(--mesh "$MESH" --degree 4 --directions 400 --cache "$T/cache.db" --workers 2 --quiet)
SCENE=(--width 256 --height 256 --eye -3.6,3.7,-760 --at -3.6,3.7,-982 --up 0,1,0 --fov 45
       --kd 0.5 --ks 0 --albedo 0.8,0.8,0.8 --background 1,0,1 --exposure 0)
PAGE="test=1&width=256&height=256&eye=-3.6,3.7,-760&at=-3.6,3.7,-982&up=0,1,0&fov=45"
PAGE="$PAGE&kd=0.5&ks=0&albedo=0.8,0.8,0.8&background=1,0,1&map=1"

"$C" view "${FARM[@]}" --env "$DATA/studio.exr" --env "$DATA/courtyard.exr" \
    --bind 127.0.0.1:0 --serve-seconds 600 >"$T/view.out" 2>"$T/view.err" &
VIEW_PID=$!
for _ in $(seq 1 600); do grep -q '^view: url=' "$T/view.out" && break; sleep 0.2; done
URL=$(sed -n 's/^view: url=//p' "$T/view.out")
check "view prints its address" "$(echo "$URL" | grep -cE '^http://127\.0\.0\.1:[0-9]+/$')" 1

load() { # name, extra address parameters
    python3 "$HERE/view_page.py" "$URL?$PAGE&$2" "$T/$1.json" --width 600 --height 400 \
        >"$T/$1.log" 2>&1
    check "the page draws ($1)" "$?" 0
}
render() { # name, extra render options
    "$C" render "${FARM[@]}" "${SCENE[@]}" --env "$DATA/courtyard.exr" --out "$T/$1.exr" \
        --png "$T/$1.png" "${@:2}" >"$T/$1.out" 2>&1
    check "render $1" "$?" 0
}
compare() { # name, page result, frame, render name
    python3 "$HERE/view_compare.py" "$T/$2.json" "$3" "$T/$4.png" 1,0,1 >"$T/$1.cmp"
    echo "     $1: $(tr '\n' ' ' <"$T/$1.cmp")"
    check "$1: the page matches render (rel L2 < 0.02)" "$(below "$(value rel_l2 "$T/$1.cmp")" 0.02)" 1
    check "$1: the mesh covers the same pixels (<1% differ)" \
        "$(python3 -c "print(int($(value covered_one_only "$T/$1.cmp") < 0.01 * $(value covered "$T/$1.cmp") and $(value covered "$T/$1.cmp") > 5000))")" 1
}

load turn "rotate=0,0,0&degree=4&turn=120,30,0"
render still --env-rotate 0,0,0
render turned --env-rotate 120,30,0
compare first turn 0 still
compare turned turn 1 turned
python3 "$HERE/view_compare.py" --frames "$T/turn.json" 0 1 1,0,1 >"$T/change.cmp"
check "turning the map changes the image (rel L2 > 0.1)" "$(below 0.1 "$(value rel_l2 "$T/change.cmp")")" 1

load workers "rotate=0,0,0&degree=4&turn=120,30,0&relight=workers&threads=2"
check "relight=workers ran in workers" "$(grep -c '"relight": *"workers"' "$T/workers.json")" 1
compare workers workers 1 turned

python3 "$HERE/view_page.py" "$URL?${PAGE#test=1&}&rotate=0,0,0&degree=4" "$T/drag.json" \
    --width 600 --height 400 --drag 80,0 >"$T/drag.log" 2>&1
check "a mouse drag on the canvas turns the map by 40 degrees of yaw" \
    "$?:$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['ypr'])" "$T/drag.json")" "0:[40, 0, 0]"
render dragged --env-rotate 40,0,0
compare drag drag 0 dragged

load low "rotate=40,0,0&degree=2"
render low2 --env-rotate 40,0,0 --degree 2
compare degree2 low 0 low2

load open "rotate=0,0,0&degree=4&shadows=0"
check "shadows off: brighter than the shadowed frame" "$(python3 - "$T/turn.json" "$T/open.json" <<'PY'
import base64, json, sys
a, b = (base64.b64decode(json.load(open(p))["frames"][0]) for p in sys.argv[1:3])
px = [(sum(a[i:i + 3]), sum(b[i:i + 3])) for i in range(0, len(a), 4) if a[i:i + 3] != b"\xff\x00\xff"]
darker = sum(1 for s, o in px if o < s - 3)
print(int(sum(o for _, o in px) > 1.05 * sum(s for s, _ in px) and darker < 0.01 * len(px)))
PY
)" 1

kill -TERM "$VIEW_PID"
wait "$VIEW_PID"
check "view exits 0 on SIGTERM" "$?" 0
VIEW_PID=
check "view's last line" "$(tail -1 "$T/view.out" | grep -cE '^view: served=[0-9]+ seconds=[0-9.]+$')" 1
[ "$fails" -eq 0 ] || { echo "$fails check(s) failed"; cat "$T/view.err"; exit 1; }
echo "all checks passed"
