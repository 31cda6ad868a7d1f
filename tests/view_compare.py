#!/usr/bin/env python3
"""view_compare.py: compares frame K of the viewer page's result (view_page.py's JSON: RGBA
rows, top first) with a PNG of `prt-coordinator render` over the pixels the mesh covers in
both (neither shows the flat background colour BG), in linear light (sRGB decoded).
Prints key=value lines: covered, covered_one_only, rel_l2 (||page - render|| / ||render||).

Usage: view_compare.py RESULT.json K RENDER.png BG_R,BG_G,BG_B
       view_compare.py --frames RESULT.json K1 K2 BG   (two page frames against each other)"""
import base64
import json
import math
import struct
import sys
import zlib


def read_png(path):
    """An 8-bit RGB or RGBA PNG, non-interlaced: (width, height, channels, bytes)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path + ": not a PNG"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and ctype in (2, 6) and interlace == 0, path + ": unsupported PNG"
            ch = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride = zlib.decompress(idat), w * ch
    out, prev = bytearray(), bytearray(stride)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - ch] if i >= ch else 0
            b, c = prev[i], prev[i - ch] if i >= ch else 0
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out += line
        prev = line
    return w, h, ch, bytes(out)


LINEAR = [(k / 255 / 12.92) if k / 255 <= 0.04045 else ((k / 255 + 0.055) / 1.055) ** 2.4
          for k in range(256)]


def compare(a, ach, b, bch, n, bg):
    """rel L2 of image a against image b (n pixels) over the pixels both cover."""
    num = den = 0.0
    both = one = 0
    for i in range(n):
        pa, pb = tuple(a[i * ach:i * ach + 3]), tuple(b[i * bch:i * bch + 3])
        ca, cb = pa != bg, pb != bg
        if ca and cb:
            both += 1
            for c in range(3):
                la, lb = LINEAR[pa[c]], LINEAR[pb[c]]
                num += (la - lb) ** 2
                den += lb * lb
        elif ca or cb:
            one += 1
    return both, one, math.sqrt(num / den) if den > 0 else float("inf")


def main(argv):
    bg = tuple(round(255 * float(x)) for x in argv[-1].split(","))
    if argv[1] == "--frames":
        r = json.load(open(argv[2]))
        fa, fb = (base64.b64decode(r["frames"][int(k)]) for k in argv[3:5])
        both, one, rel = compare(fa, 4, fb, 4, r["width"] * r["height"], bg)
    else:
        r = json.load(open(argv[1]))
        page = base64.b64decode(r["frames"][int(argv[2])])
        w, h, ch, png = read_png(argv[3])
        assert (w, h) == (r["width"], r["height"]), "sizes differ: page %dx%d, render %dx%d" % (
            r["width"], r["height"], w, h)
        both, one, rel = compare(page, 4, png, ch, w * h, bg)
    print("covered=%d\ncovered_one_only=%d\nrel_l2=%.6f" % (both, one, rel))


if __name__ == "__main__":
    main(sys.argv)
