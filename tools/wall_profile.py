#!/usr/bin/python3
"""The layer along the walls: solid fraction against the distance from the nearest wall.

usage: /usr/bin/python3 tools/wall_profile.py RESULT.h5 [RESULT.h5 ...] [--bin 0.25]
         [--depth 3] [--unit d50|dmax|fines|coarse|m] [--csv OUT.csv] [--png OUT.png]

For each result of a sample between six walls, the prepared state (/prepared and its box) is
cut into slabs parallel to each wall, --bin wide, from the wall to --depth, both counted in
--unit: the sample's d50 (default; the diameter at half the mass passing), its largest
diameter, the mean diameter of the fines or of the coarse spheres, or metres. A slab's solid
fraction is the volume of the spheres inside it (each sphere cut exactly by the slab's two
planes) over the slab's volume, summed over the six walls; for all spheres, the fines and the
coarse apart. A slab spans the wall's face less --depth along its four edges, and holds the
spheres whose centres lie in that window, so that it does not mix in the other walls' layers. The core is the box --depth away from every
wall: its solid fraction is the volume of the spheres whose centres lie in it over its volume
(unbiased for a uniform packing). One line per result on stdout: the first slab and the core,
all / fines / coarse, and the fines' share of the solid there; and, for a result whose
/particles hold the dynamic probe's end, the probe's strain in the core against the
boundary's (the affine fit of the core spheres' displacements from the prepared state, those
with fewer than two contacts left out), axial and lateral, and G0 recomputed over the core's
shear strain: an estimate of the core's own G0 that takes the walls' stress change for the
core's (exact on average over a whole cross-section, not in the core alone).
--csv writes every slab
(file, distance from the wall of the slab's middle in --unit, and the three solid fractions),
--png draws them.

Exit status: 0; 1 bad input (missing file, not a tamp result, a periodic cell, no core left at
that depth, a bad --bin or --depth, an output that cannot be written), one line on stderr
naming the file; 2 command-line syntax. Debian packages: python3-h5py, python3-numpy,
python3-matplotlib for --png.
"""
import argparse
import csv
import os
import sys

import numpy as np
from tamp_paths import open_result, write_atomically

UNITS = ("d50", "dmax", "fines", "coarse", "m")


def fail(msg):
    print(f"wall_profile: {msg}", file=sys.stderr)
    sys.exit(1)


def read_result(path):
    """The prepared state of a walls result, and the probe's end where the file has it."""
    need = ["prepared/x", "prepared/y", "prepared/z", "particles/radius", "particles/fraction"]
    with open_result(path, need, fail) as f:
        attrs = f["prepared"].attrs
        if "box_lo" not in attrs or "box_length" not in attrs:
            fail(f"{path}: not a tamp result (no box of /prepared)")
        res = dict(f["results"].attrs) if "results" in f else {}
        text = lambda v: v.decode() if isinstance(v, bytes) else str(v)  # noqa: E731
        if text(res.get("boundary", "walls")) == "periodic":
            fail(f"{path}: a periodic cell has no walls")
        r = {"pos": np.stack([np.asarray(f[f"prepared/{a}"][...], float) for a in "xyz"], axis=1),
             "radius": np.asarray(f["particles/radius"][...], float),
             "fines": np.asarray(f["particles/fraction"][...]) == 1,
             "lo": np.asarray(attrs["box_lo"], float), "length": np.asarray(attrs["box_length"], float),
             "summary": res, "end": None}
        pa = f["particles"].attrs
        if (text(pa.get("state", "")) == "probe_end" and "box_length" in pa
                and all(f"particles/{a}" in f for a in "xyz") and "contacts/i" in f):
            r["end"] = {"pos": np.stack([np.asarray(f[f"particles/{a}"][...], float) for a in "xyz"], axis=1),
                        "length": np.asarray(pa["box_length"], float),
                        "i": np.asarray(f["contacts/i"][...], np.int64),
                        "j": np.asarray(f["contacts/j"][...], np.int64)}
    n = len(r["radius"])
    if n == 0 or len(r["pos"]) != n or len(r["fines"]) != n or (r["end"] and len(r["end"]["pos"]) != n):
        fail(f"{path}: empty or inconsistent /prepared or /particles")
    # d50 as the run measured it; where it falls in the gap between the fractions (FC 50 %: the
    # summary's d50 is NaN) as its box / d50 had it; else from the radii, by mass.
    d50 = float(res.get("d50", float("nan")))
    if not np.isfinite(d50) and np.isfinite(float(res.get("box_over_d50", float("nan")))):
        d50 = float(r["length"].min()) / float(res["box_over_d50"])
    if not np.isfinite(d50):
        order = np.argsort(r["radius"])
        mass = np.cumsum(r["radius"][order] ** 3)
        d50 = 2.0 * r["radius"][order][np.searchsorted(mass, 0.5 * mass[-1])]
    r["d50"] = d50
    return r


def probe_strain(r, depth):
    """The probe's strain in the core against the boundary's: the affine fit of the
    displacements, prepared to the probe's end, of the core's spheres with two contacts or more
    (rattlers move on their own), as (core / boundary axial strain, the same lateral, the
    core's shear strain eps1 - eps3 and the boundary's; compression positive, axial the axis
    the boundary strains most). None without a probe's end in the file."""
    e = r["end"]
    if e is None:
        return None
    pos, lo, length = r["pos"], r["lo"], r["length"]
    boundary = (length - e["length"]) / length
    deg = np.bincount(np.concatenate([e["i"], e["j"]]), minlength=len(pos))
    inside = np.all((pos > lo + depth) & (pos < lo + length - depth), axis=1) & (deg >= 2)
    if inside.sum() < 12 or not np.any(boundary):
        return None
    x = pos[inside] - pos[inside].mean(axis=0)
    u = e["pos"][inside] - pos[inside]
    u -= u.mean(axis=0)
    grad, *_ = np.linalg.lstsq(x, u, rcond=None)  # u = x grad: grad[k, m] = du_m / dx_k
    strain = -np.diag(grad)
    ax = int(np.argmax(np.abs(boundary)))
    lat = [k for k in range(3) if k != ax]
    g_core = strain[ax] - strain[lat].mean()
    g_boundary = boundary[ax] - boundary[lat].mean()
    return (strain[ax] / boundary[ax], strain[lat].mean() / boundary[lat].mean(), g_core,
            g_boundary, int(inside.sum()))


def below(t, u, r):
    """Volume of each sphere (centre u along the normal, radius r) on the side u' < t."""
    h = np.clip(t - (u - r), 0.0, 2.0 * r)
    return np.pi * h * h * (3.0 * r - h) / 3.0


def profile(pos, radius, fines, lo, length, edges):
    """Solid fraction per slab [edges[k], edges[k+1]) from the walls: all, fines, coarse.

    A slab of wall a spans only the window edges[-1] away from the other four walls (the
    spheres whose centres lie in it, cut exactly along a): the full face would mix in the
    layers along those walls."""
    depth = edges[-1]
    solid = np.zeros((3, len(edges) - 1))
    slab_volume = np.zeros(len(edges) - 1)
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        area = (length[b] - 2.0 * depth) * (length[c] - 2.0 * depth)
        window = np.all([(pos[:, k] > lo[k] + depth) & (pos[:, k] < lo[k] + length[k] - depth)
                         for k in (b, c)], axis=0)
        for u in (pos[:, a] - lo[a], lo[a] + length[a] - pos[:, a]):  # lower wall, upper wall
            near = window & (u - radius < depth)
            uc, rc, fc = u[near], radius[near], fines[near]
            cut = below(edges[None, :], uc[:, None], rc[:, None])
            part = cut[:, 1:] - cut[:, :-1]  # the volume of each sphere in each slab
            solid[0] += part.sum(axis=0)
            solid[1] += part[fc].sum(axis=0)
            solid[2] += part[~fc].sum(axis=0)
            slab_volume += area * np.diff(edges)
    return solid / slab_volume


def core(pos, radius, fines, lo, length, depth):
    """Solid fraction of the box depth from every wall, by the spheres' centres."""
    inner = length - 2.0 * depth
    if np.any(inner <= 0.0):
        return None
    inside = np.all((pos > lo + depth) & (pos < lo + length - depth), axis=1)
    v = 4.0 / 3.0 * np.pi * radius ** 3
    vol = float(np.prod(inner))
    return np.array([v[inside].sum(), v[inside & fines].sum(), v[inside & ~fines].sum()]) / vol


def unit_length(unit, radius, fines, d50):
    if unit == "m":
        return 1.0
    if unit == "d50":
        return d50
    if unit == "dmax":
        return 2.0 * float(radius.max())
    sel = fines if unit == "fines" else ~fines
    return 2.0 * float(radius[sel].mean()) if sel.any() else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="+")
    ap.add_argument("--bin", type=float, default=0.25)
    ap.add_argument("--depth", type=float, default=3.0)
    ap.add_argument("--unit", choices=UNITS, default="d50")
    ap.add_argument("--csv")
    ap.add_argument("--png")
    a = ap.parse_args()
    if not a.bin > 0.0 or not a.depth >= a.bin:
        fail(f"--bin {a.bin:g} and --depth {a.depth:g}: need 0 < bin <= depth")

    rows, curves = [], []
    for path in a.results:
        r = read_result(path)
        pos, radius, fines, lo, length = r["pos"], r["radius"], r["fines"], r["lo"], r["length"]
        unit = unit_length(a.unit, radius, fines, r["d50"])
        if unit is None:
            fail(f"{path}: no {a.unit} spheres to measure --unit by")
        nb = int(round(a.depth / a.bin))
        edges = unit * a.bin * np.arange(nb + 1)
        bulk = core(pos, radius, fines, lo, length, edges[-1])
        if bulk is None:
            fail(f"{path}: no core left {a.depth:g} {a.unit} from the walls (box {length.min():.4g} m)")
        phi = profile(pos, radius, fines, lo, length, edges)
        mid = 0.5 * (edges[1:] + edges[:-1]) / unit
        rows += [(path, mid[k], *phi[:, k]) for k in range(nb)]
        curves.append((path, mid, phi, bulk))
        share = lambda p: p[1] / p[0] if p[0] > 0 else float("nan")  # noqa: E731
        line = (f"{path}: first {a.bin:g} {a.unit}: solid {phi[0, 0]:.4f} (fines {phi[1, 0]:.4f}, "
                f"coarse {phi[2, 0]:.4f}, fines' share {share(phi[:, 0]):.3f}); core: {bulk[0]:.4f} "
                f"({bulk[1]:.4f}, {bulk[2]:.4f}, {share(bulk):.3f})")
        st = probe_strain(r, edges[-1])
        if st is not None:
            g0 = float(r["summary"].get("G0", float("nan")))
            line += (f"; probe: core strain / boundary's, axial {st[0]:.3f}, lateral {st[1]:.3f} "
                     f"({st[4]} spheres); G0 over the core's shear strain {g0 * st[3] / st[2] / 1e6:.2f} MPa "
                     f"(over the boundary's {g0 / 1e6:.2f})")
        print(line)
    if a.csv:
        def fill(f):
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["file", f"distance_{a.unit}", "solid_fraction", "solid_fraction_fines",
                        "solid_fraction_coarse"])
            w.writerows([(p, repr(float(d)), *(repr(float(x)) for x in v)) for p, d, *v in rows])
        write_atomically(a.csv, "w", fill, fail)
    if a.png:
        draw(a.png, curves, a.unit)


def draw(path, curves, unit):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharex=True)
    for k, (name, mid, phi, bulk) in enumerate(curves):
        label = os.path.splitext(os.path.basename(name))[0]
        for ax, p, b in zip(axes, phi, bulk):
            ax.plot(mid, p, "-o", ms=3, color=f"C{k}", label=label)
            ax.axhline(b, ls="--", lw=0.8, color=f"C{k}")
    for ax, title in zip(axes, ("all spheres", "fines", "coarse")):
        ax.set_xlabel(f"distance from the wall ({unit})")
        ax.set_ylabel("solid fraction")
        ax.set_title(f"{title} (dashed: the core)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    write_atomically(path, "wb", lambda f: fig.savefig(f, format="png", dpi=110), fail)
    plt.close(fig)


if __name__ == "__main__":
    main()
