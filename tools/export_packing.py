#!/usr/bin/python3
"""Export a tamp result's final particles as a packing file (first line "N Lx Ly Lz", then
"x y z r" per sphere, SI), so that the peers of bench/peers.sh can run tamp's own mixtures.

usage: /usr/bin/python3 tools/export_packing.py RESULT.h5 OUT.txt

The box: a periodic run's cell (/results box_lx, box_ly, box_lz); a walls run's final wall
positions (the last row of /history wall_*), with coordinates shifted so the box starts at 0.
A walls sample wrapped periodically has a seam where the wall layers meet: fine for timing
contact kernels, not a periodic packing in equilibrium (say which one you benchmarked).
"""
import argparse
import os
import sys

import h5py
import numpy as np


def fail(msg):
    print(f"export_packing: {msg}", file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description="a tamp result's final particles as a packing file")
    ap.add_argument("result", help="RESULT.h5 of tamp run")
    ap.add_argument("out", help="OUT.txt: 'N Lx Ly Lz', then 'x y z r' per sphere (m)")
    a = ap.parse_args()
    src, out = a.result, a.out
    try:
        f = h5py.File(src, "r")
    except OSError as e:
        fail(f"{src}: not a readable HDF5 result ({e})")
    with f:
        try:
            x, y, z, r = (np.asarray(f["particles"][k][...], dtype=float)
                          for k in ("x", "y", "z", "radius"))
        except KeyError as e:
            fail(f"{src}: missing /particles dataset {e}")
        hist = f.get("history")
        res = f["results"].attrs if "results" in f else {}
        if hist is not None and all(f"wall_{a}{s}" in hist for a in "xyz" for s in ("lo", "hi")):
            lo = np.array([hist[f"wall_{a}lo"][-1] for a in "xyz"])
            hi = np.array([hist[f"wall_{a}hi"][-1] for a in "xyz"])
            box = hi - lo
            x, y, z = x - lo[0], y - lo[1], z - lo[2]
        elif all(k in res for k in ("box_lx", "box_ly", "box_lz")):
            box = np.array([float(res[k]) for k in ("box_lx", "box_ly", "box_lz")])
            x, y, z = np.mod(x, box[0]), np.mod(y, box[1]), np.mod(z, box[2])
        else:
            fail(f"{src}: no wall history and no /results box_lx/ly/lz: cannot tell the box")
    if not (len(x) == len(y) == len(z) == len(r)) or len(r) == 0:
        fail(f"{src}: /particles arrays are empty or of different lengths")
    if not np.all(np.isfinite(np.concatenate([x, y, z, r, box]))) or np.any(box <= 0):
        fail(f"{src}: non-finite coordinates or a non-positive box")
    tmp = out + ".tmp"
    with open(tmp, "w") as g:
        g.write(f"{len(r)} {box[0]:.17g} {box[1]:.17g} {box[2]:.17g}\n")
        for row in zip(x, y, z, r):
            g.write("%.17g %.17g %.17g %.17g\n" % row)
    os.replace(tmp, out)
    print(f"{out}: {len(r)} spheres, box {box[0]:.6g} x {box[1]:.6g} x {box[2]:.6g} m")


if __name__ == "__main__":
    main()
