#!/usr/bin/python3
"""Speed against accuracy: G0 error against run time for every knob of configs/studies/chart/.

    tools/chart.py OUTDIR [--tamp TAMP] [--jobs 1] [--no-run] [--png OUTDIR/chart.png]

Each folder of configs/studies/chart/ (low/, high/) is one mixture: base.toml holds the most
accurate settings, reference.toml runs them with the linear and the dynamic probe, and every
other grid file varies one knob on the same seeds. The grids run with `tamp sweep` into
OUTDIR/MIXTURE/GRID (resumable; --no-run only reads them). The error of a setting on seed s is
G0(setting, s) / G0(reference, s) - 1, the reference being the linear probe (the probe's elastic
limit) on the reference preparation; the error shown is its mean over seeds and the bar its
seed-to-seed scatter (standard deviation). For the particle count (particles.toml) the
reference is the largest N of that grid, the seed means compared (different N, different
samples). Cost: the run's CPU time (`cpu_s`, 1 thread; on a shared machine wall time grows with
the load, CPU time much less), else its `wall_s`, mean over seeds.

Writes a log-log chart of |error| against cost, one panel per mixture, one marker per setting,
the Pareto front (no other setting is both cheaper and more accurate) joined and ringed, and
prints a Markdown table. The particle count and the boundary (walls or periodic cell) change
what is measured (the finite-size bias of the reference itself), so they are drawn as squares
and left out of the front. Debian packages: python3-matplotlib, python3-numpy.
"""
import argparse
import csv
import json
import math
import pathlib
import statistics
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from tamp_paths import CONFIGS, TAMP_HELP, default_tamp, tamp_command  # noqa: E402

STUDY = CONFIGS / "studies" / "chart"
MIXTURES = {"low": "PSR 2, FC 30 %", "high": "PSR 7.5, FC 30 %"}
# Short labels of the knobs for the chart.
SHORT = {
    "prepare.time_step_safety": "dt",
    "prepare.mass_scaling": "mass x",
    "prepare.local_damping": "damping",
    "prepare.unbalanced_ratio": "ub",
    "probe.shear_strain": "strain",
    "probe.strain_rate": "rate",
    "prepare.skin": "skin",
    "prepare.method": "prep",
    "probe.method": "probe",
    "sample.particles": "N",
    "sample.boundary": "boundary",
}
# Knobs that change what is measured, not how well: the sample's size and its boundary. Their
# "error" is the finite-size bias of the reference itself; drawn as squares, off the front.
SIZE_KNOBS = {"sample.particles", "sample.boundary"}
# A floor for |error| on the log axis (the reference itself, exact agreements).
FLOOR = 1e-5


def die(msg):
    print(f"chart.py: {msg}", file=sys.stderr)
    sys.exit(1)


def number(text):
    t = (text or "").strip().lower()
    if t in ("", "null", "nan", "none"):
        return math.nan
    if t in ("true", "false"):
        return 1.0 if t == "true" else 0.0
    return float(t)


def rows_from_results(d):
    """Rows like summary.csv's from manifest.json and the result files of the runs that finished,
    for a sweep with failed runs (it writes summary.csv only when every run is done); and the
    failed runs as (setting, seed, error)."""
    import h5py  # only needed here

    m = json.loads((d / "manifest.json").read_text())
    rows, failed = [], []
    for run in m["runs"]:
        varied = {k: str(v) for k, v in run["parameters"].items()}
        if run["status"] == "done":
            with h5py.File(d / run["file"], "r") as f:
                r = {k: (v.decode() if isinstance(v, bytes) else str(v))
                     for k, v in f["results"].attrs.items()}
            rows.append({**varied, **r})
        else:
            failed.append((setting_of(varied), varied.get("sample.seed", "?"),
                           run.get("error") or run["status"]))
    return rows, failed


def read_grid(d):
    """The rows of the sweep in d (summary.csv, else its finished result files) and its runs
    that did not finish as (setting, seed, error)."""
    path = d / "summary.csv"
    failed = []
    if path.exists():
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    elif (d / "manifest.json").exists():
        rows, failed = rows_from_results(d)
    else:
        die(f"{d}: no sweep there (run it, or drop --no-run)")
    if not rows and not failed:
        die(f"{d}: no finished run")  # a grid whose every run failed is charted as its failures
    for line, r in enumerate(rows, start=2):
        for c in ("G0", "seed"):
            if c not in r or math.isnan(number(r[c])):
                die(f"{d}: row {line}: no {c}")
    return rows, failed


def cost(r):
    c = number(r.get("cpu_s"))
    return c if not math.isnan(c) else number(r["wall_s"])


def setting_of(r):
    """The varied keys of a row except the seed, as ((key, value), ...)."""
    return tuple((k, r[k]) for k in r if "." in k and k != "sample.seed")


def label_of(setting):
    return ", ".join(f"{SHORT.get(k, k)} {v.strip(chr(34))}" for k, v in setting) or "reference"


def run_sweeps(mixture, grids, out, tamp, jobs):
    """Runs every grid; a sweep with failed runs (a setting that never reaches equilibrium) is
    reported and charted without them: its failures are results too."""
    for g in grids:
        d = out / mixture / g.stem
        r = subprocess.run([tamp, "sweep", str(g), "-o", str(d), "--jobs", jobs])
        if r.returncode != 0:
            print(f"chart.py: sweep {g} exited {r.returncode}; charting its finished runs "
                  f"(see {d}/manifest.json)", file=sys.stderr)


def points_of(mixture, out):
    """One dict per setting: label, knob, mean error, scatter, cost, steps, G0, seeds."""
    ref_rows, _ = read_grid(out / mixture / "reference")
    ref = {}
    for r in ref_rows:
        if r.get("probe.method", "").strip('"') == "linear":
            ref[r["seed"]] = number(r["G0"])
    if not ref:
        die(f"{out / mixture / 'reference'}: no linear-probe reference row")
    g_ref = list(ref.values())
    points = [{"label": "reference (linear)", "knob": "reference", "grid": "reference",
               "error": 0.0, "scatter": 0.0, "G0": statistics.mean(g_ref),
               "cost": statistics.mean(cost(r) for r in ref_rows
                                       if r.get("probe.method", "").strip('"') == "linear"),
               "steps": statistics.mean(number(r["steps"]) for r in ref_rows
                                        if r.get("probe.method", "").strip('"') == "linear"),
               "seeds": len(ref), "quasi_static": True, "n_coarse": number(ref_rows[0]["n_coarse"])}]
    sample_scatter = statistics.stdev(g_ref) / statistics.mean(g_ref) if len(g_ref) > 1 else 0.0
    grids = sorted(p for p in (STUDY / mixture).glob("*.toml") if p.name != "base.toml")
    failures = []
    for g in grids:
        rows, failed = read_grid(out / mixture / g.stem)
        failures += [(f"{label_of(s)}, seed {seed}", e) for s, seed, e in failed]
        partial = {s for s, _, _ in failed}  # settings with a failed seed: off the front
        by_setting = {}
        for r in rows:
            s = setting_of(r)
            if g.stem == "reference" and dict(s).get("probe.method", "").strip('"') == "linear":
                continue  # the reference itself
            by_setting.setdefault(s, []).append(r)
        n_ref = None
        if g.stem == "particles":  # its own reference: the largest N, seed means
            n_ref = max(by_setting, key=lambda s: int(dict(s)["sample.particles"]))
            g_n_ref = statistics.mean(number(r["G0"]) for r in by_setting[n_ref])
        for s, rs in by_setting.items():
            if n_ref is not None:
                errors = [statistics.mean(number(r["G0"]) for r in rs) / g_n_ref - 1.0]
                scatter = statistics.stdev(number(r["G0"]) for r in rs) / g_n_ref if len(rs) > 1 else 0.0
            else:
                missing = [r["seed"] for r in rs if r["seed"] not in ref]
                if missing:
                    die(f"{g}: seed {missing[0]} has no reference run")
                errors = [number(r["G0"]) / ref[r["seed"]] - 1.0 for r in rs]
                scatter = statistics.stdev(errors) if len(errors) > 1 else 0.0
            points.append({
                "label": label_of(s) + (" (N ref)" if s == n_ref else "") +
                         (f" ({len(rs)} seed{'s' if len(rs) > 1 else ''} left)" if s in partial else ""),
                "partial": s in partial,
                "knob": s[0][0] if s else "reference", "grid": g.stem,
                "error": statistics.mean(errors), "scatter": scatter,
                "G0": statistics.mean(number(r["G0"]) for r in rs),
                "cost": statistics.mean(cost(r) for r in rs),
                "steps": statistics.mean(number(r["steps"]) for r in rs), "seeds": len(rs),
                "quasi_static": all(number(r.get("probe_quasi_static", "true")) == 1.0 for r in rs),
                "n_coarse": statistics.mean(number(r["n_coarse"]) for r in rs)})
    return points, sample_scatter, failures


def pareto(points):
    """Indices of the points that no other point beats in both cost and |error| (size and
    boundary settings, and settings with a failed seed, excluded)."""
    same = [p for p in points if p["knob"] not in SIZE_KNOBS and not p.get("partial")]
    front = []
    for i, p in enumerate(points):
        if p["knob"] in SIZE_KNOBS or p.get("partial"):
            continue
        e = max(abs(p["error"]), FLOOR)
        if not any(max(abs(q["error"]), FLOOR) <= e and q["cost"] <= p["cost"] and
                   (max(abs(q["error"]), FLOOR) < e or q["cost"] < p["cost"])
                   for q in same):
            front.append(i)
    return sorted(front, key=lambda i: points[i]["cost"])


def draw(panels, png):
    fig, axes = plt.subplots(1, len(panels), figsize=(7.5 * len(panels), 6.5), squeeze=False)
    knobs = sorted({p["knob"] for pts, _, _ in panels for p in pts})
    colours = {k: plt.cm.tab20(i % 20) for i, k in enumerate(knobs)}
    for ax, (points, scatter, title) in zip(axes[0], panels):
        front = pareto(points)
        for i, p in enumerate(points):
            e = max(abs(p["error"]), FLOOR)
            lo = min(p["scatter"], e - FLOOR * 0.5)  # keep the bar on the log axis
            shape = "s" if p["knob"] in SIZE_KNOBS else "o" if p["error"] >= 0 else "v"
            ax.errorbar(p["cost"], e, yerr=[[lo], [p["scatter"]]], fmt=shape,
                        color=colours[p["knob"]], ms=7, capsize=2, mfc="none" if not p["quasi_static"] else None)
            ax.annotate(p["label"], (p["cost"], e), textcoords="offset points", xytext=(5, 3),
                        fontsize=7)
        fx = [points[i]["cost"] for i in front]
        fy = [max(abs(points[i]["error"]), FLOOR) for i in front]
        ax.step(fx, fy, where="post", color="k", lw=1, ls="--", label="Pareto front")
        ax.scatter(fx, fy, s=160, facecolors="none", edgecolors="k", lw=1.2)
        if scatter > 0:
            ax.axhline(scatter, color="grey", lw=0.8, ls=":",
                       label=f"seed-to-seed scatter of G0 ({100 * scatter:.1f} %)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run time (CPU s, 1 thread)")
        ax.set_ylabel("|G0 error| vs reference (mean over seeds; bar: seed scatter)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.text(0.01, 0.01, "o: G0 above the reference, v: below; squares: particle count and "
             "boundary (finite-size bias of the reference, off the front);\nopen marker: a probe "
             f"flagged not quasi-static; |error| < {FLOOR:g} drawn at {FLOOR:g}", fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


def table(mixture, points, scatter, failures):
    front = set(pareto(points))
    print(f"\n**{MIXTURES.get(mixture, mixture)}** (n_coarse {points[0]['n_coarse']:.0f}; "
          f"reference G0 {points[0]['G0'] / 1e6:.2f} MPa, seed-to-seed scatter "
          f"{100 * scatter:.2f} %)\n")
    print("| setting | G0 (MPa) | error (%) | seed scatter (%) | CPU (s) | steps | Pareto |")
    print("|---|---|---|---|---|---|---|")
    for i, p in sorted(enumerate(points), key=lambda ip: (ip[1]["grid"], ip[1]["cost"])):
        flag = "" if p["quasi_static"] else " (not quasi-static)"
        print(f"| {p['label']}{flag} | {p['G0'] / 1e6:.2f} | {100 * p['error']:+.2f} "
              f"| {100 * p['scatter']:.2f} | {p['cost']:.1f} | {p['steps']:.0f} "
              f"| {'yes' if i in front else '-' if p['knob'] in SIZE_KNOBS else ''} |")
    for label, error in failures:
        print(f"| {label}: **failed** ({error}) | | | | | | |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir", type=pathlib.Path)
    ap.add_argument("--tamp", default=default_tamp(), help=TAMP_HELP)
    ap.add_argument("--jobs", default="1")
    ap.add_argument("--no-run", action="store_true", help="only read finished sweeps")
    ap.add_argument("--png", type=pathlib.Path, help="the chart (default: OUTDIR/chart.png)")
    ap.add_argument("--mixtures", nargs="*", default=list(MIXTURES))
    a = ap.parse_args()
    png = a.png or a.outdir / "chart.png"
    if not a.no_run:
        a.tamp = tamp_command(a.tamp, "chart.py")
    panels = []
    for m in a.mixtures:
        if not (STUDY / m / "base.toml").exists():
            die(f"{STUDY / m}: no base.toml")
        grids = sorted(p for p in (STUDY / m).glob("*.toml") if p.name != "base.toml")
        if not a.no_run:
            run_sweeps(m, grids, a.outdir, a.tamp, a.jobs)
        points, scatter, failures = points_of(m, a.outdir)
        table(m, points, scatter, failures)
        panels.append((points, scatter, MIXTURES.get(m, m)))
    draw(panels, png)
    print(f"\nchart: {png}")


if __name__ == "__main__":
    main()
