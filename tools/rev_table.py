#!/usr/bin/python3
"""One PSR of the representative-sample grid: its criteria checked and its Markdown table.

    tools/rev_table.py WALLS.csv --psr P [--periodic CELL.csv] [--before OLD.csv]
                       [--small SMALL.csv] [--cut OUT.csv] [--cell-cut OUT.csv]
                       [--png OUT.png [--small-label TEXT] [--before-label TEXT]]

WALLS.csv and the others are `tamp sweep` summaries (summary.csv, or summary_partial.csv of a
grid still running); only their rows at PSR P are read. For every walls and periodic row it
checks the paper's criteria and issue 25's size: box / d_max >= 5.8, box / d50 >= 11.5 (the
prepared box), unbalanced ratio <= 1e-5, no warning, the probe quasi-static; and the coverage:
every FC of 0, 0.1, ..., 1 with at least two walls seeds and, where two differ by more than 5 %
in G0 ((max - min) / mean), a third, and one periodic seed. It prints what falls short, then one
row per FC: N, box / d_max, box / d50 (their lowest over the seeds), G0 of each walls seed
(MPa), the seed means of G0 in --before (e.g. the grid at another sizing), --small (e.g. the
2000-sphere grid) and --periodic, then e and CN_m (walls seed mean, --small, --periodic), and
the CPU hours (`cpu_s`) of each summary's rows. --cut writes the walls rows at P to OUT.csv
(--cell-cut the periodic ones), same columns, for committing a finished PSR. --png draws G0
(MPa), e and CN_m against FC (%): each walls seed, their mean, and the means of the other
summaries, named in the legend by --small-label and --before-label.
Exit status 1 when a row falls short of the criteria or the coverage is incomplete (the table
and the figure are still written); 2 when an input cannot be read or has no row at PSR P.
Debian packages: none beyond python3; python3-matplotlib for --png.
"""
import argparse
import csv
import math
import statistics
import sys

from tamp_paths import write_atomically

FCS = [round(0.1 * k, 1) for k in range(11)]
MIN_DMAX, MIN_D50, MAX_UB, SEED_SPREAD = 5.8, 11.5, 1e-5, 0.05


def die(msg):
    print(f"rev_table.py: {msg}", file=sys.stderr)
    sys.exit(2)


def read(path, psr):
    """(header, rows at this PSR); each row a dict of the CSV's text cells."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            header = reader.fieldnames or []
            for col in ("sample.psr", "sample.fines_content", "G0"):
                if col not in header:
                    die(f"{path}: no column {col!r} (not a tamp sweep summary)")
            rows = [r for r in reader if math.isclose(float(r["sample.psr"]), psr, rel_tol=1e-9)]
    except OSError as e:
        die(f"{path}: {e.strerror}")
    except ValueError as e:
        die(f"{path}: {e}")
    return header, rows


def num(row, col):
    text = (row.get(col) or "").strip()
    return float(text) if text not in ("", "null") else math.nan


def by_fc(rows):
    out = {}
    for r in rows:
        out.setdefault(round(num(r, "sample.fines_content"), 1), []).append(r)
    return out


def shortfalls(label, rows):
    """One line per row of `rows` that misses a criterion."""
    out = []
    for r in rows:
        why = []
        if not num(r, "box_over_dmax") >= MIN_DMAX:
            why.append(f"box/d_max {num(r, 'box_over_dmax'):.2f} < {MIN_DMAX}")
        if not num(r, "box_over_d50") >= MIN_D50:
            why.append(f"box/d50 {num(r, 'box_over_d50'):.2f} < {MIN_D50}")
        if not num(r, "unbalanced_ratio") <= MAX_UB:
            why.append(f"unbalanced ratio {num(r, 'unbalanced_ratio'):.3g} > {MAX_UB}")
        if (r.get("warnings") or "").strip():
            why.append(f"warning: {r['warnings'].strip()}")
        if "probe_quasi_static" in r and r["probe_quasi_static"].strip() not in ("", "1", "1.0", "true"):
            why.append("probe not quasi-static")
        if why:
            out.append(f"{label} FC {num(r, 'sample.fines_content'):g} seed {r.get('sample.seed', '?')}: "
                       + "; ".join(why))
    return out


def mean_of(rows, col):
    values = [num(r, col) for r in rows]
    return statistics.fmean(values) if values else math.nan


def cell(x, digits):
    return "" if math.isnan(x) else f"{x:.{digits}f}"


def draw(path, psr, walls, others):
    """G0, e and CN_m against FC: the walls seeds and mean, then the other summaries' means."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    panels = (("G0", 1e-6, "$G_0$ (MPa)"), ("void_ratio", 1.0, "void ratio e"), ("CN_m", 1.0, "$CN_m$"))
    for ax, (col, scale, label) in zip(axes, panels):
        fcs = [fc for fc in FCS if walls.get(fc)]
        seeds = [(100 * fc, scale * num(r, col)) for fc in fcs for r in walls[fc]]
        ax.plot(*zip(*seeds), "o", color="C0", ms=3, alpha=0.5, label="walls, each seed")
        ax.plot([100 * fc for fc in fcs], [scale * mean_of(walls[fc], col) for fc in fcs], "-o",
                color="C0", label="walls, seed mean")
        for k, (d, name, style, marker) in enumerate(others, start=1):
            fo = [fc for fc in FCS if d.get(fc)]
            ax.plot([100 * fc for fc in fo], [scale * mean_of(d[fc], col) for fc in fo], style,
                    marker=marker, color=f"C{k}", label=name)
        ax.set_xlabel("FC (%)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Representative samples, PSR {psr:g}")
    fig.tight_layout()
    write_atomically(path, "wb", lambda f: fig.savefig(f, format="png", dpi=110), die)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("walls")
    ap.add_argument("--psr", type=float, required=True)
    ap.add_argument("--periodic")
    ap.add_argument("--before")
    ap.add_argument("--small")
    ap.add_argument("--cut")
    ap.add_argument("--cell-cut")
    ap.add_argument("--png")
    ap.add_argument("--small-label", default="small")
    ap.add_argument("--before-label", default="before")
    a = ap.parse_args()

    header, walls = read(a.walls, a.psr)
    if not walls:
        die(f"{a.walls}: no row at PSR {a.psr:g}")
    cell_header, cell_rows = read(a.periodic, a.psr) if a.periodic else ([], [])
    before = by_fc(read(a.before, a.psr)[1]) if a.before else {}
    small = by_fc(read(a.small, a.psr)[1]) if a.small else {}
    w, c = by_fc(walls), by_fc(cell_rows)

    problems = shortfalls("walls", walls) + shortfalls("periodic", cell_rows)
    for fc in FCS:
        seeds = w.get(fc, [])
        if len(seeds) < 2:
            problems.append(f"walls FC {fc:g}: {len(seeds)} seed(s), at least 2 wanted")
        else:
            g0 = [num(r, "G0") for r in seeds]
            spread = (max(g0) - min(g0)) / abs(statistics.fmean(g0))
            if spread > SEED_SPREAD and len(seeds) < 3:
                problems.append(f"walls FC {fc:g}: seeds differ by {100 * spread:.1f} % in G0, a third wanted")
        if a.periodic and not c.get(fc):
            problems.append(f"periodic FC {fc:g}: no run")

    cols = ["FC %", "N", "box / d_max", "box / d50", "G0 MPa, seeds"]
    cols += ["before"] * bool(a.before) + ["small"] * bool(a.small) + ["periodic"] * bool(a.periodic)
    cols += ["e"] + ["small"] * bool(a.small) + ["periodic"] * bool(a.periodic)
    cols += ["CN_m"] + ["small"] * bool(a.small) + ["periodic"] * bool(a.periodic)
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for fc in FCS:
        seeds = sorted(w.get(fc, []), key=lambda r: num(r, "sample.seed"))
        if not seeds:
            continue
        row = [f"{100 * fc:g}", f"{max(num(r, 'Np') for r in seeds):.0f}",
               cell(min(num(r, "box_over_dmax") for r in seeds), 2),
               cell(min(num(r, "box_over_d50") for r in seeds), 2),
               "/".join(f"{num(r, 'G0') / 1e6:.1f}" for r in seeds)]
        extra = [(before, a.before), (small, a.small), (c, a.periodic)]
        row += [cell(mean_of(d.get(fc, []), "G0") / 1e6, 1) for d, on in extra if on]
        for col, digits in (("void_ratio", 4), ("CN_m", 3)):
            row.append(cell(mean_of(seeds, col), digits))
            row += [cell(mean_of(d.get(fc, []), col), digits) for d, on in extra[1:] if on]
        print("| " + " | ".join(row) + " |")

    for label, rows in (("walls", walls), ("periodic", cell_rows)):
        if rows:
            cpu = [num(r, "cpu_s") for r in rows]
            print(f"\n{label}: {len(rows)} runs, {sum(cpu) / 3600:.2f} CPU h (largest run "
                  f"{max(cpu) / 3600:.2f} h); lowest box / d_max {min(num(r, 'box_over_dmax') for r in rows):.2f}, "
                  f"box / d50 {min(num(r, 'box_over_d50') for r in rows):.2f}; highest unbalanced ratio "
                  f"{max(num(r, 'unbalanced_ratio') for r in rows):.3g}")
    for path, hdr, rows in ((a.cut, header, walls), (a.cell_cut, cell_header, cell_rows)):
        if path:
            def fill(f, hdr=hdr, rows=rows):
                out = csv.DictWriter(f, fieldnames=hdr, lineterminator="\n")
                out.writeheader()
                out.writerows(rows)
            write_atomically(path, "w", fill, die)
    if a.png:
        series = [(small, f"{a.small_label}, seed mean", ":", "s"),
                  (before, f"{a.before_label}, seed mean", "-.", "^"),
                  (c, "periodic cell", "--", "D")]
        draw(a.png, a.psr, w, [x for x in series if x[0]])
    for p in problems:
        print(f"rev_table.py: {p}", file=sys.stderr)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
