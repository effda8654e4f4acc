#!/usr/bin/python3
"""Draw the force network in a slab of a tamp result: a PNG of the spheres whose centres lie in
a slab of the sample and of the contacts between them, line width proportional to the normal
force.

usage: /usr/bin/python3 tools/force_slab.py RESULT.h5 [-o OUT.png] [--axis y] [--at POS]
         [--thickness 2] [--unit fines|coarse|mean|m] [--max-width 3] [--min-width 0.2]
         [--dpi 150]

The slab is normal to --axis (x, y or z; default y), centred at --at (m; default the middle
of the box along that axis) and --thickness thick, counted in --unit: the mean diameter of the
fines (default) or of the coarse spheres, the mean diameter of all spheres (by number), or
metres. The state drawn is /particles with /contacts (for a dynamic probe: its end;
docs/manual.md, "HDF5 layout"). The PNG has a 256-colour palette.
- A sphere whose centre lies in the slab is drawn as its cross-section with the slab's
  mid-plane (radius sqrt(r^2 - h^2), h the centre's distance to the plane); coarse and fines in
  two colours. One whose centre lies in the slab but that does not reach the mid-plane is
  drawn as a dot at its centre, so that its contacts have an end.
- A contact between two spheres whose centres both lie in the slab is drawn as the segment
  between the centres, projected on the plane, with width --max-width (points) x Fn / the
  largest Fn drawn, and at least --min-width, so that the weakest stay visible; contacts above
  the sample's mean normal force (every stored contact) in dark red, the rest in grey. The
  legend gives the widths of three forces in N.
- /contacts holds the sphere-sphere contacts only, so wall contacts are never drawn; the walls
  are the solid frame (a periodic cell: dashed, positions wrapped into the cell, a contact
  across its faces drawn to the image of its second sphere nearest the first).
Lengths in m, forces in N. The picture is a 2D cut of a 3D network: contacts whose spheres lie
on either side of the slab, and chains that leave the slab, are not in it.

Exit status: 0 written (one line on stdout: OUT, the slab and the counts); 1 bad input (missing
file, not a tamp result, bad axis, unit or thickness, empty slab, unwritable output), one line
on stderr naming the file; 2 command-line syntax.
"""
import argparse
import io
import os
import sys

import numpy as np
from tamp_paths import open_result

AXES = "xyz"
COARSE, FINES = "#d9b77e", "#8fb8de"
STRONG, WEAK = (0.55, 0.0, 0.0, 1.0), (0.3, 0.3, 0.3, 1.0)  # contacts above / below the mean Fn


def fail(msg):
    print(f"force_slab: {msg}", file=sys.stderr)
    sys.exit(1)


def read_result(path):
    """Positions, radii, fractions, contacts, box and summary of one tamp result."""
    need = [f"particles/{k}" for k in ("x", "y", "z", "radius", "fraction")]
    need += [f"contacts/{k}" for k in ("i", "j", "normal_force")]
    with open_result(path, need, fail) as f:
        pos = np.stack([np.asarray(f[f"particles/{a}"][...], float) for a in AXES], axis=1)
        radius = np.asarray(f["particles/radius"][...], float)
        fines = np.asarray(f["particles/fraction"][...]) == 1
        ci = np.asarray(f["contacts/i"][...], np.int64)
        cj = np.asarray(f["contacts/j"][...], np.int64)
        fn = np.asarray(f["contacts/normal_force"][...], float)
        attrs = f["particles"].attrs
        box = None
        if "box_lo" in attrs and "box_length" in attrs:
            box = (np.asarray(attrs["box_lo"], float), np.asarray(attrs["box_length"], float))
        res = dict(f["results"].attrs) if "results" in f else {}
    n = len(radius)
    if n == 0 or any(len(a) != n for a in (pos, fines)) or not len(ci) == len(cj) == len(fn):
        fail(f"{path}: empty or inconsistent /particles or /contacts")
    if len(ci) and (min(ci.min(), cj.min()) < 0 or max(ci.max(), cj.max()) >= n):
        fail(f"{path}: /contacts index a particle outside /particles")
    periodic = str(res.get("boundary", "walls")) == "periodic"
    if box is None:
        if periodic:
            fail(f"{path}: a periodic result without /particles box_lo and box_length")
        # Older files: the spheres' extent stands in for the walls.
        lo = (pos - radius[:, None]).min(axis=0)
        box = (lo, (pos + radius[:, None]).max(axis=0) - lo)
    return dict(pos=pos, radius=radius, fines=fines, ci=ci, cj=cj, fn=fn, lo=box[0],
                length=box[1], periodic=periodic, summary=res)


def slab(r, axis, at, thickness):
    """Indices of the spheres in the slab, their signed distances h to the mid-plane (m), and
    the contacts (indices into /contacts) with both centres in it."""
    a = AXES.index(axis)
    h = r["pos"][:, a] - at
    if r["periodic"]:
        h -= r["length"][a] * np.round(h / r["length"][a])
    inside = np.abs(h) <= thickness / 2
    contacts = np.flatnonzero(inside[r["ci"]] & inside[r["cj"]])
    return np.flatnonzero(inside), h, contacts


def draw(r, path, out, axis, at, thickness, unit_text, max_width, min_width, dpi):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D

    spheres, h, contacts = slab(r, axis, at, thickness)
    if len(spheres) == 0:
        fail(f"{path}: no sphere centre in the slab {axis} = {at:.6g} +- {thickness / 2:.6g} m")
    a = AXES.index(axis)
    u, v = [b for b in range(3) if b != a]  # in-plane axes, in x, y, z order
    lo, length = r["lo"], r["length"]
    pos = r["pos"].copy()
    if r["periodic"]:
        pos = lo + np.mod(pos - lo, length)
    # The second end of a contact: the first end plus the minimum-image branch vector.
    d = r["pos"][r["cj"][contacts]] - r["pos"][r["ci"][contacts]]
    if r["periodic"]:
        d -= length * np.round(d / length)
    p0 = pos[r["ci"][contacts]]
    p1 = p0 + d

    width_in = 8.0
    fig, ax = plt.subplots(figsize=(width_in, width_in * length[v] / length[u] + 0.9))
    cut = np.sqrt(np.maximum(r["radius"] ** 2 - h ** 2, 0.0))
    for fines, colour in ((False, COARSE), (True, FINES)):
        sel = spheres[(r["fines"][spheres] == fines) & (cut[spheres] > 0)]
        if len(sel):
            ax.add_collection(EllipseCollection(
                2 * cut[sel], 2 * cut[sel], np.zeros(len(sel)), units="xy",
                offsets=pos[sel][:, [u, v]], offset_transform=ax.transData,
                facecolors=colour, edgecolors="#6b6b6b", linewidths=0.3, zorder=2))
        # Behind the cross-sections: these spheres lie off the plane the circles are cut in.
        dots = spheres[(r["fines"][spheres] == fines) & (cut[spheres] == 0)]
        if len(dots):
            ax.plot(pos[dots, u], pos[dots, v], ".", ms=1.5, color=colour, zorder=1)
    fn = r["fn"][contacts]
    f_max = fn.max() if len(fn) else 0.0
    f_mean = r["fn"].mean() if len(r["fn"]) else 0.0
    if len(fn):
        strong = fn > f_mean
        ax.add_collection(LineCollection(
            np.stack([p0[:, [u, v]], p1[:, [u, v]]], axis=1),
            linewidths=np.maximum(max_width * fn / f_max, min_width),
            colors=np.where(strong[:, None], [STRONG], [WEAK]),
            capstyle="round", zorder=3))
    frame = dict(color="k", lw=1.0, ls="--" if r["periodic"] else "-")
    ax.add_patch(plt.Rectangle((lo[u], lo[v]), length[u], length[v], fill=False, **frame))
    pad = 0.03 * max(length[u], length[v])
    ax.set_xlim(lo[u] - pad, lo[u] + length[u] + pad)
    ax.set_ylim(lo[v] - pad, lo[v] + length[v] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXES[u]} (m)")
    ax.set_ylabel(f"{AXES[v]} (m)")

    handles = [Line2D([], [], ls="", marker="o", ms=8, mfc=c, mec="#6b6b6b", label=l)
               for c, l in ((COARSE, "coarse"), (FINES, "fines"))]
    for share in (1.0, 0.5, 0.1):
        if f_max > 0:
            handles.append(Line2D([], [], color="k", lw=max(max_width * share, min_width),
                                  label=f"Fn = {share * f_max:.3g} N"))
    handles.append(Line2D([], [], color=STRONG, lw=2, label=f"Fn > mean {f_mean:.3g} N"))
    handles.append(Line2D([], [], color=WEAK, lw=2, label="Fn <= mean"))
    handles.append(Line2D([], [], label="walls" if not r["periodic"] else "periodic cell",
                          **frame))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              frameon=False)
    s = r["summary"]
    head = []
    if "psr" in s and "fines_content" in s:
        head.append(f"PSR {float(s['psr']):.3g}, FC {100 * float(s['fines_content']):.1f} %")
    head.append(f"{len(r['radius'])} spheres")
    ax.set_title(", ".join(head) + f"\nslab {axis} = {at:.4g} m +- {thickness / 2:.3g} m "
                 f"({unit_text}): {len(spheres)} spheres, {len(contacts)} contacts", fontsize=9)
    image = io.BytesIO()
    fig.savefig(image, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    # A 256-colour palette keeps the few flat colours and the lines' edges, at a third the bytes.
    from PIL import Image
    try:
        Image.open(image).convert("RGB").quantize(256).save(out, format="PNG", optimize=True)
    except OSError as e:
        fail(f"{out}: cannot write ({e.strerror or e})")
    return len(spheres), len(contacts)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("result", metavar="RESULT.h5")
    ap.add_argument("-o", "--output", metavar="OUT.png",
                    help="default: RESULT with _slab_AXIS.png in place of .h5")
    ap.add_argument("--axis", default="y", help="normal of the slab: x, y or z (default y)")
    ap.add_argument("--at", type=float, help="mid-plane position, m (default: the box middle)")
    ap.add_argument("--thickness", type=float, default=2.0,
                    help="slab thickness in --unit (default 2)")
    ap.add_argument("--unit", default="fines",
                    help="fines or coarse (that fraction's mean diameter; default fines), mean "
                    "(all spheres' mean diameter) or m")
    ap.add_argument("--max-width", type=float, default=3.0,
                    help="line width of the largest force drawn, points (default 3)")
    ap.add_argument("--min-width", type=float, default=0.2,
                    help="the thinnest line, points (default 0.2)")
    ap.add_argument("--dpi", type=int, default=150)
    args = ap.parse_args(argv)
    path = args.result
    if args.axis not in AXES or len(args.axis) != 1:
        fail(f"{path}: axis '{args.axis}' is not x, y or z")
    if args.unit not in ("fines", "coarse", "mean", "m"):
        fail(f"{path}: unit '{args.unit}' is not fines, coarse, mean or m")
    if not (args.thickness > 0 and args.max_width > 0 and args.min_width >= 0 and args.dpi > 0):
        fail(f"{path}: --thickness, --max-width and --dpi must be positive, --min-width not "
             "negative")
    r = read_result(path)
    if args.unit in ("fines", "coarse"):
        members = r["fines"] == (args.unit == "fines")
        if not members.any():
            fail(f"{path}: no {args.unit} to measure the thickness by (use --unit mean or m)")
        unit = 2 * r["radius"][members].mean()
    else:
        unit = 2 * r["radius"].mean() if args.unit == "mean" else 1.0
    thickness = args.thickness * unit
    unit_text = f"{args.thickness:g} x {unit:.3g} m" if args.unit != "m" else "m"
    a = AXES.index(args.axis)
    at = r["lo"][a] + r["length"][a] / 2 if args.at is None else args.at
    out = args.output or os.path.splitext(path)[0] + f"_slab_{args.axis}.png"
    n_spheres, n_contacts = draw(r, path, out, args.axis, at, thickness, unit_text,
                                 args.max_width, args.min_width, args.dpi)
    print(f"{out}: slab {args.axis} = {at:.6g} m +- {thickness / 2:.6g} m, "
          f"{n_spheres} spheres, {n_contacts} contacts of {len(r['ci'])}")


if __name__ == "__main__":
    main(sys.argv[1:])
