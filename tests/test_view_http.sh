#!/usr/bin/env bash
# test_view_http.sh: `view`'s HTTP server under hostile requests, over raw sockets against a
# running server: unknown paths, "..", its percent-encoded forms, a directory, a huge header,
# methods it does not serve, garbage, clients that hang up mid-transfer: each gets a 4xx or a
# closed connection and the server goes on serving. A non-loopback --bind without
# --allow-remote is refused with one line (exit 2); with it, the token is required.
# Usage: tests/test_view_http.sh BUILD_DIR
set -u
BIN=$(cd "$1" && pwd)
C="$BIN/prt-coordinator"
HERE=$(cd "$(dirname "$0")" && pwd)
DATA=${PRT_DATA_DIR:-$HERE/../data}
[ -f "$DATA/courtyard.exr" ] || { echo "skipped: no $DATA/courtyard.exr"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_view_http.XXXXXX")
PIDS=()
trap 'for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
fails=0
check() { # name, got, want
    if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: got '$2', want '$3'"; fails=$((fails + 1)); fi
}

python3 - "$T/box.off" <<'PY'
import sys
# a unit cube standing on a larger plate: self-shadowing where they meet
v, f = [], []
def box(x0, y0, z0, x1, y1, z1):
    b = len(v)
    v.extend([(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)])
    for q in ((0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)):
        f.append((b + q[0], b + q[1], b + q[2])); f.append((b + q[0], b + q[2], b + q[3]))
box(-2, -2, -0.2, 2, 2, 0); box(-0.5, -0.5, 0, 0.5, 0.5, 1)
with open(sys.argv[1], "w") as o:
    o.write("OFF\n%d %d 0\n" % (len(v), len(f)))
    for p in v: o.write("%g %g %g\n" % p)
    for t in f: o.write("3 %d %d %d\n" % t)
PY
FARM=(--mesh "$T/box.off" --env "$DATA/courtyard.exr" --degree 2 --directions 100
      --cache "$T/cache.db" --workers 1 --quiet)

start_view() { # out file, extra options; sets URL
    "$C" view "${FARM[@]}" "${@:2}" >"$T/$1" 2>"$T/$1.err" &
    PIDS+=($!)
    VIEW_PID=$!
    for _ in $(seq 1 600); do grep -q '^view: url=' "$T/$1" && break; sleep 0.2; done
    URL=$(sed -n 's/^view: url=//p' "$T/$1")
}

"$C" view --help >"$T/help.out"
check "view --help exits 0 and names --allow-remote" "$?:$(grep -c -- '--allow-remote' "$T/help.out")" "0:1"
"$C" view --mesh "$T/box.off" --quiet 2>"$T/noenv.err"
check "no --env: exit 2, one line" "$?:$(wc -l <"$T/noenv.err" | tr -d ' ')" "2:1"
"$C" view "${FARM[@]}" --env "$T/missing.exr" --bind 127.0.0.1:0 >/dev/null 2>"$T/badmap.err"
check "a missing map: exit 1, one line naming it" \
    "$?:$(wc -l <"$T/badmap.err" | tr -d ' '):$(grep -c missing.exr "$T/badmap.err")" "1:1:1"
"$C" view "${FARM[@]}" --bind 127.0.0.1:99999 2>"$T/badport.err"
check "a bad port: exit 2" "$?" 2

"$C" view "${FARM[@]}" --bind 0.0.0.0:0 >"$T/refused.out" 2>"$T/refused.err"
check "a non-loopback bind without --allow-remote exits 2" "$?" 2
check "... with one line naming --allow-remote" \
    "$(wc -l <"$T/refused.err" | tr -d ' '):$(grep -c -- '--allow-remote' "$T/refused.err")" "1:1"
check "... before serving anything" "$(grep -c 'url=' "$T/refused.out")" 0

start_view local.out --bind 127.0.0.1:0
PORT=$(echo "$URL" | sed 's|.*:\([0-9]*\)/.*|\1|')
check "view serves on loopback" "$(echo "$URL" | grep -cE '^http://127\.0\.0\.1:[0-9]+/$')" 1

python3 - "$PORT" >"$T/hostile.out" <<'PY'
import socket, sys, threading, time
port = int(sys.argv[1])

def ask(raw, timeout_s=30):
    """Sends raw bytes; returns the status code, or 'closed' when the server hung up first."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
    try:
        s.sendall(raw)
        data = b""
        while b"\r\n" not in data:
            chunk = s.recv(65536)
            if not chunk:
                return "closed"
            data += chunk
        return data.split(b" ")[1].decode()
    except (ConnectionResetError, BrokenPipeError):
        return "closed"
    finally:
        s.close()

def get(path, method="GET", extra=b""):
    return ask(b"%s %s HTTP/1.1\r\nHost: x\r\n%sConnection: close\r\n\r\n" % (method.encode(), path.encode(), extra))

def body(path):
    s = socket.create_connection(("127.0.0.1", port), timeout=30)
    s.sendall(b"GET %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n" % path.encode())
    data = b""
    while True:
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    s.close()
    head, _, rest = data.partition(b"\r\n\r\n")
    return head, rest

four = lambda c: c == "closed" or c.startswith("4")
# A request line without a version, or with a method of control bytes, may wait for more:
# the server closes it when the connection's idle time (30 s) runs out, meanwhile serving
# the others. The client waits longer than that (60 s), in threads of their own.
half = {}
waiting = [threading.Thread(target=lambda k=k, raw=raw: half.update({k: ask(raw, timeout_s=60)}))
           for k, raw in (("code", b"\x00\x01\x02 garbage\r\n\r\n"),
                          ("garbage", b"\x00\x01\x02 garbage HTTP/1.1\r\n\r\n"))]
for t in waiting:
    t.start()
cases = {
    "unknown path": get("/nothing-here"),
    "a data file's neighbour": get("/data/../viewer.js"),
    "dot-dot to the file system": get("/../../../../etc/passwd"),
    "encoded dot-dot": get("/%2e%2e/%2e%2e/etc/passwd"),
    "encoded slash and dot-dot": get("/data%2f%2e%2e%2fmanifest.json"),
    "the source folder": get("/web/viewer/viewer.js"),
    "a directory": get("/data/"),
    "a null byte": get("/viewer.js%00.html"),
    "absolute URI elsewhere": get("http://example.com/"),
    "huge header": get("/", extra=b"X-Big: " + b"a" * 200000 + b"\r\n"),
    "many headers": get("/", extra=b"".join(b"X-%d: y\r\n" % i for i in range(5000))),
}
for m in ("POST", "PUT", "DELETE", "OPTIONS", "TRACE", "PATCH", "BREW"):
    cases["method " + m] = get("/", method=m)
for name, code in cases.items():
    print("%s=%s" % (name.replace(" ", "_"), "4xx" if four(code) else code))
print("method_POST_code=%s" % get("/", method="POST"))
print("unknown_code=%s" % get("/nothing-here"))
# clients that hang up: after the request, after a few bytes of a large body, mid-headers
for i in range(20):
    s = socket.create_connection(("127.0.0.1", port), timeout=30)
    if i % 3 == 0:
        s.sendall(b"GET /data/coeffs.f32 HTTP/1.1\r\nHost: x\r\n\r\n")
    elif i % 3 == 1:
        s.sendall(b"GET /data/coeffs.f32 HTTP/1.1\r\nHost: x\r\n\r\n")
        s.recv(100)
    else:
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nX-Half: ")
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
    s.close()
time.sleep(0.5)
print("after_hangups_index=%s" % get("/"))
head, manifest = body("/data/manifest.json")
print("after_hangups_manifest=%d" % int(b"200" in head.split(b"\r\n")[0] and manifest.startswith(b"{")))
print("head=%s" % get("/", method="HEAD"))
print("csp=%d" % int(b"default-src 'self'" in body("/")[0]))
for t in waiting:
    t.join()
print("versionless_garbage=%s" % ("4xx" if four(half.get("code", "")) else half.get("code")))
print("garbage_request_line=%s" % ("4xx" if four(half.get("garbage", "")) else half.get("garbage")))
PY
cat "$T/hostile.out" | sed 's/^/     /'
for name in unknown_path "a_data_file's_neighbour" dot-dot_to_the_file_system encoded_dot-dot \
            encoded_slash_and_dot-dot the_source_folder a_directory a_null_byte \
            absolute_URI_elsewhere huge_header many_headers garbage_request_line versionless_garbage \
            method_POST method_PUT method_DELETE method_OPTIONS method_TRACE method_PATCH method_BREW; do
    check "$name: 4xx or closed" "$(sed -n "s/^$name=//p" "$T/hostile.out")" 4xx
done
check "POST is 405" "$(sed -n 's/^method_POST_code=//p' "$T/hostile.out")" 405
check "an unknown path is 404" "$(sed -n 's/^unknown_code=//p' "$T/hostile.out")" 404
check "still serves the page after the hang-ups" "$(sed -n 's/^after_hangups_index=//p' "$T/hostile.out")" 200
check "still serves the manifest" "$(sed -n 's/^after_hangups_manifest=//p' "$T/hostile.out")" 1
check "HEAD is served" "$(sed -n 's/^head=//p' "$T/hostile.out")" 200
check "the page may load nothing from elsewhere (CSP)" "$(sed -n 's/^csp=//p' "$T/hostile.out")" 1
kill -0 "$VIEW_PID" 2>/dev/null
check "the server is still running" "$?" 0
"$C" view "${FARM[@]}" --bind "127.0.0.1:$PORT" >/dev/null 2>"$T/inuse.err"
check "a port in use: exit 1, one line" "$?:$(wc -l <"$T/inuse.err" | tr -d ' ')" "1:1"
kill -TERM "$VIEW_PID"
wait "$VIEW_PID"
check "SIGTERM: exit 0" "$?" 0

start_view remote.out --bind 0.0.0.0:0 --allow-remote
check "--allow-remote: the address carries a token" \
    "$(echo "$URL" | grep -cE '^http://0\.0\.0\.0:[0-9]+/\?token=[0-9a-f]{32}$')" 1
PORT=$(echo "$URL" | sed 's|.*:\([0-9]*\)/.*|\1|')
TOKEN=${URL##*token=}
WRONG=${TOKEN%?}$([ "${TOKEN: -1}" = 0 ] && echo 1 || echo 0) # the last character changed
code() { python3 -c "
import sys, urllib.request, urllib.error
try: print(urllib.request.urlopen(sys.argv[1]).status)
except urllib.error.HTTPError as e: print(e.code)" "$1"; }
check "no token: 403" "$(code "http://127.0.0.1:$PORT/data/manifest.json")" 403
check "a wrong token: 403" "$(code "http://127.0.0.1:$PORT/data/manifest.json?token=$WRONG")" 403
check "the token: 200" "$(code "http://127.0.0.1:$PORT/data/manifest.json?token=$TOKEN")" 200
kill -INT "$VIEW_PID"
wait "$VIEW_PID"
check "SIGINT: exit 0" "$?" 0
[ "$fails" -eq 0 ] || { echo "$fails check(s) failed"; exit 1; }
echo "all checks passed"
