#!/usr/bin/env bash
# bench_view.sh: figures of the viewer (prints key=value lines; never passes or fails on
# time), measured in headless Chromium with software GL (SwiftShader) on this machine, not a
# GPU figure. The bunny at degree 7 (1000 directions) is baked first; then, with the browser
# already open, `view` starts and the page is loaded as soon as it prints its address:
#   view_first_frame_s  from starting `view` (bake cached) to the page's first frame drawn;
#   relight_turn_ms     median over 8 turns of the map: turn e, A(e), the GPU pass L_v = A c_v;
#   frame_ms            the first frame's draw (background, mesh, per-pixel shading);
#   cpu_relight_ms      the same L_v = A c_v on one JavaScript thread, for comparison;
#   workers_relight_ms  the page's other path (relight=workers): 2 worker threads and the
#                       upload of their light, median over the same turns.
# Usage: bench/bench_view.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_view.XXXXXX")
trap 'rm -rf "$T"' EXIT
FARM="--mesh $DATA/bunny00.off --degree 7 --cache $T/cache.db --workers 2 --quiet"
"$C" bake $FARM >"$T/bake.out"
echo "bake: $(tail -1 "$T/bake.out" | sed 's/^bake: //')"
TURNS="30,0,0;60,0,0;90,10,0;120,20,0;150,0,0;180,-10,0;210,0,0;240,30,0"
for path in gpu workers; do
    python3 "$HERE/tests/view_page.py" --width 1100 --height 800 \
        --launch "$C view $FARM --env $DATA/courtyard.exr --env $DATA/city.exr --bind 127.0.0.1:0" \
        "test=1&cpu=1&turn=$TURNS&relight=$path&threads=2" "$T/$path.json"
done
python3 - "$T/gpu.json" "$T/workers.json" <<'PY'
import json, statistics, sys
r = json.load(open(sys.argv[1]))
w = json.load(open(sys.argv[2]))
print("vertices=%d degree=%d canvas=%dx%d" % (r["vertices"], r["degree"], r["width"], r["height"]))
print("view_first_frame_s=%.2f" % ((r["first_frame_epoch_ms"] - r["launch_epoch_ms"]) / 1000))
print("first_relight_ms=%.0f" % r["first_relight_ms"])
print("relight_turn_ms=%.0f" % statistics.median(r["turn_relight_ms"]))
print("frame_ms=%.0f" % r["first_frame_ms"])
print("cpu_relight_ms=%.0f" % r["cpu_relight_ms"])
print("workers_relight_ms=%.0f" % statistics.median(w["turn_relight_ms"]))
PY
