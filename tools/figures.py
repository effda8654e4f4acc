#!/usr/bin/python3
"""Figures of the paper (Figs. 2, 4-12, 14) drawn from tamp's own sweep results.

    tools/figures.py DIR|SUMMARY.csv [...] [-o OUTDIR] [--fit FIT.json] [--counts-psr 7.5]

Reads DIR/summary.csv of each sweep directory, or a summary CSV named directly (one row per
run: `tamp sweep`; several are drawn together, e.g. the fit grid and the PSR 9 validation, or
one committed CSV per PSR), the /psd datasets of DIR/*.h5 (Fig. 2; directories only) and the
`tamp fit` JSON (fit.json beside the first argument's summary unless --fit; Figs. 9-12 and 14).
Writes one PNG per figure into OUTDIR (default: figures/ beside the first argument's summary),
named like fig04_G0_vs_FC.png. Points are the mean
over seeds at each (PSR, FC) with +- one standard deviation as error bars where there are
several seeds. Units: G0 in MPa, G0 / sigma0^(1/3) in MPa / kPa^(1/3) (the paper's), FC in %.
Debian packages: python3-matplotlib, python3-h5py, python3-numpy.
"""
import argparse
import csv
import glob
import json
import math
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def die(msg):
    print(f"figures.py: {msg}", file=sys.stderr)
    sys.exit(1)


def number(text):
    """A CSV cell as a float; empty / null cells are NaN."""
    t = text.strip().lower()
    if t in ("", "null", "nan", "none"):
        return math.nan
    if t in ("true", "false"):
        return 1.0 if t == "true" else 0.0
    return float(text)


def read_summary(path):
    """Rows of summary.csv as dicts of floats for the columns the figures use."""
    need = ["psr", "fines_content", "G0", "CN_m", "void_ratio", "confining_stress"]
    optional = ["sample.psr", "sample.fines_content", "seed", "Nc", "Np", "Np0", "Np1"]
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in need if c not in (reader.fieldnames or [])]
        if missing:
            die(f"{path}: no column {missing[0]!r}")
        rows = []
        for line, rec in enumerate(reader, start=2):
            try:
                rows.append({c: number(rec[c]) for c in need + optional if c in rec})
            except ValueError as e:
                die(f"{path}:{line}: {e}")
    if not rows:
        die(f"{path}: no data rows")
    return rows


def nominal(row):
    """(PSR, FC) of the grid point a run belongs to: the varied keys if present, else the
    run's own values (achieved FC rounded to 1 %)."""
    psr = row.get("sample.psr", math.nan)
    fc = row.get("sample.fines_content", math.nan)
    return (row["psr"] if math.isnan(psr) else psr,
            round(row["fines_content"], 2) if math.isnan(fc) else fc)


def nearest(value, grid):
    return min(grid, key=lambda g: abs(g - value))


def by_psr(points):
    """{psr: {fc: [values]}} -> per PSR, sorted FC, mean and std over the seeds."""
    out = {}
    for psr in sorted(points):
        fcs = sorted(points[psr])
        vals = [np.asarray(points[psr][fc], dtype=float) for fc in fcs]
        out[psr] = (np.array(fcs), np.array([v.mean() for v in vals]),
                    np.array([v.std() if len(v) > 1 else 0.0 for v in vals]),
                    max(len(v) for v in vals))
    return out


def collect(rows, value):
    points = defaultdict(lambda: defaultdict(list))
    for r in rows:
        v = value(r)
        if v is not None and math.isfinite(v):
            psr, fc = nominal(r)
            points[psr][fc].append(v)
    return by_psr(points)


def save(fig, outdir, name):
    path = os.path.join(outdir, name + ".png")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def against_fc(series, ylabel, title, outdir, name):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for psr, (fc, mean, std, seeds) in series.items():
        ax.errorbar(100 * fc, mean, yerr=std if seeds > 1 else None, marker="o", capsize=3,
                    label=f"PSR {psr:g}")
    ax.set_xlabel("FC (%)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save(fig, outdir, name)


def fig02_psd(directories, outdir):
    import h5py

    curves = defaultdict(dict)  # psr -> fc -> (diameter mm, passing %), first file per point
    paths = [p for d in directories for p in sorted(glob.glob(os.path.join(d, "*.h5")))]
    for path in paths:
        with h5py.File(path, "r") as f:
            if "psd" not in f or "results" not in f:
                continue
            a = f["results"].attrs
            psr, fc = float(a["psr"]), float(a["fines_content"])
            key = round(fc, 2)
            if key not in curves[psr]:
                curves[psr][key] = (1e3 * f["psd/diameter"][()], 100 * f["psd/passing"][()])
    if not curves:
        return None, "no .h5 file with /psd in " + ", ".join(directories)
    psrs = sorted(curves)
    fig, axes = plt.subplots(1, len(psrs), figsize=(4.5 * len(psrs), 4), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, psr in zip(axes[0], psrs):
        for fc in sorted(curves[psr]):
            d, p = curves[psr][fc]
            ax.semilogx(d, p, color=cmap(fc), label=f"FC {100 * fc:.0f} %")
        ax.set_xlabel("particle diameter (mm)")
        ax.set_ylabel("passing by mass (%)")
        ax.set_title(f"PSD, PSR {psr:g}")
        ax.legend(fontsize=7)
    return save(fig, outdir, "fig02_psd"), None


def fig06_counts(rows, outdir, want_psr):
    psrs = sorted({nominal(r)[0] for r in rows})
    psr = nearest(want_psr, psrs)
    sel = [r for r in rows if nominal(r)[0] == psr]
    if not all(k in sel[0] for k in ("Nc", "Np", "Np0", "Np1")):
        return None, "summary.csv lacks Nc, Np, Np0 or Np1"
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key, label in (("Np", "$N_p$"), ("Np0", "$N_p^0$"), ("Np1", "$N_p^1$"), ("Nc", "$N_c$")):
        (fc, mean, std, seeds), = collect(sel, lambda r: r[key]).values()
        ax.errorbar(100 * fc, mean, yerr=std if seeds > 1 else None, marker="o", capsize=3, label=label)
    ax.set_xlabel("FC (%)")
    ax.set_ylabel("count")
    ax.set_title(f"Particle and contact counts, PSR {psr:g}")
    ax.legend()
    return save(fig, outdir, "fig06_counts_vs_FC"), None


def fig07_g0_vs_cnm(rows, outdir):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for psr in sorted({nominal(r)[0] for r in rows}):
        sel = [r for r in rows if nominal(r)[0] == psr]
        ax.plot([r["CN_m"] for r in sel], [g0_ratio(r) for r in sel], "o", label=f"PSR {psr:g}")
    ax.set_xlabel("$CN_m$")
    ax.set_ylabel(r"$G_0/\sigma_0^{1/3}$ (MPa/kPa$^{1/3}$)")
    ax.set_title("G0 against the mechanical coordination number")
    ax.legend(fontsize=8)
    return save(fig, outdir, "fig07_G0_vs_CNm")


def g0_ratio(r):
    return r["G0"] / 1e6 / np.cbrt(r["confining_stress"] / 1e3)


def eq7(fc, a, b, cu_f, cu_c):
    """Eq. (7) of the paper (as runtime/analysis/fit.hpp cu_m_eq7), for drawing the fitted curves."""
    return 2 * a * fc**3 - (3 * a + b) * fc**2 + (a + b + cu_f - cu_c) * fc + cu_c


def fit_runs_as_rows(fit, fc_grid):
    """The fit's runs, each assigned to the nearest nominal FC of its PSR's grid."""
    rows = []
    for r in fit["runs"]:
        grid = fc_grid.get(nearest(r["psr"], list(fc_grid))) if fc_grid else None
        fc = nearest(r["fines_content"], grid) if grid else round(r["fines_content"], 2)
        rows.append({"psr": r["psr"], "fines_content": fc, "Cu_m": r["Cu_m"], "void_ratio": r["void_ratio"]})
    return rows


def fig09_10_cum(fit, fc_grid, outdir):
    series = collect(fit_runs_as_rows(fit, fc_grid), lambda r: r["Cu_m"])
    p9 = against_fc(series, "$C_u^m$ (Eq. (4))", "Cu^m from the measured G0", outdir, "fig09_Cum_vs_FC")
    fig, ax = plt.subplots(figsize=(6, 4.5))
    fits = {f["psr"]: f for f in fit["fits"]}
    x = np.linspace(0, 1, 101)
    for i, (psr, (fc, mean, std, seeds)) in enumerate(series.items()):
        color = f"C{i % 10}"
        ax.errorbar(100 * fc, mean, yerr=std if seeds > 1 else None, fmt="o", color=color, capsize=3)
        f = fits.get(nearest(psr, list(fits)))
        if f and "a" in f:
            ax.plot(100 * x, eq7(x, f["a"], f["b"], fit["Cu_f"], fit["Cu_c"]), color=color,
                    label=f"PSR {psr:g}: a={f['a']:.3g}, b={f['b']:.3g}, $R^2$={f['r2']:.3f}")
    ax.set_xlabel("FC (%)")
    ax.set_ylabel("$C_u^m$")
    ax.set_title("Eq. (7) fits")
    ax.legend(fontsize=7)
    return p9, save(fig, outdir, "fig10_Cum_fits")


def fig11_ab(fit, outdir):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    fits = [f for f in fit["fits"] if "a" in f]
    ln = fit["ln_fit"]
    psr = np.array([f["psr"] for f in fits])
    held = np.array([f["held_out"] for f in fits])
    x = np.linspace(min(psr.min(), 1.5), psr.max() * 1.05, 100)
    for key, color in (("a", "C0"), ("b", "C1")):
        y = np.array([f[key] for f in fits])
        ax.plot(psr[~held], y[~held], "o", color=color, label=f"{key} (fitted per PSR)")
        if held.any():
            ax.plot(psr[held], y[held], "s", mfc="none", color=color, label=f"{key}, held out")
        if ln is None:  # too few PSR values for the ln fit: the per-PSR a and b alone
            continue
        s, i, r2 = ln[key]["slope"], ln[key]["intercept"], ln[key]["r2"]
        ax.plot(x, s * np.log(x) + i, "-", color=color,
                label=f"{key} = {s:.3g} ln(PSR) {'+' if i >= 0 else '-'} {abs(i):.3g}, $R^2$={r2:.3f}")
    paper = fit.get("paper")
    if paper:  # the paper's Table 2 and the ln(PSR) lines through it, beside tamp's
        t2 = paper["table2"]
        for key, color in (("a", "C0"), ("b", "C1")):
            ax.plot([r["psr"] for r in t2], [r[key] for r in t2], "x", color=color, ms=8,
                    label=f"{key}, the paper's Table 2")
            line = paper["ln_fit_table2"][key]
            ax.plot(x, line["slope"] * np.log(x) + line["intercept"], ":", color=color,
                    label=f"{key} through Table 2: {line['slope']:.3g} ln(PSR) "
                          f"{'+' if line['intercept'] >= 0 else '-'} {abs(line['intercept']):.3g}")
    ax.set_xlabel("PSR")
    ax.set_ylabel("a, b")
    ax.set_title("Eqs. (8)-(9)" if ln is not None else "a and b per PSR (no ln(PSR) fit)")
    ax.legend(fontsize=7)
    return save(fig, outdir, "fig11_ab_vs_PSR")


def fig12_validation(fit, outdir):
    entries = [v for v in fit["validation"] if v.get("points")]
    if not entries:
        return None, "the fit has no validated (held-out) PSR with runs"
    fig, (ax, inset) = plt.subplots(1, 2, figsize=(10, 4.5))
    lo, hi = math.inf, -math.inf
    for v in entries:
        pts = sorted(v["points"], key=lambda p: p["fines_content"])
        fc = np.array([100 * p["fines_content"] for p in pts])
        meas = np.array([p["G0_per_cbrt_sigma0"] for p in pts])
        pred = np.array([p["predicted"] for p in pts])
        ax.plot(fc, meas, "o", label=f"measured, PSR {v['psr']:g}")
        ax.plot(fc, pred, "s--", mfc="none", label=f"predicted (tamp's fit), PSR {v['psr']:g}")
        r2 = f", $R^2$={v['r2']:.3f}" if "r2" in v else ""
        inset.plot(meas, pred, "o", label=f"tamp's fit, PSR {v['psr']:g}{r2}")
        lo, hi = min(lo, meas.min(), pred.min()), max(hi, meas.max(), pred.max())
        if all("predicted_table2" in p for p in pts):  # Eq. (3) with the paper's coefficients
            t2 = np.array([p["predicted_table2"] for p in pts])
            t2_r2 = v.get("table2", {}).get("r2")
            ax.plot(fc, t2, "^:", mfc="none", label=f"predicted (Table 2), PSR {v['psr']:g}")
            inset.plot(meas, t2, "^", mfc="none",
                       label=f"Table 2, PSR {v['psr']:g}" + (f", $R^2$={t2_r2:.3f}" if t2_r2 is not None else ""))
            lo, hi = min(lo, t2.min()), max(hi, t2.max())
    inset.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="y = x")
    ax.set_xlabel("FC (%)")
    ax.set_ylabel(r"$G_0/\sigma_0^{1/3}$ (MPa/kPa$^{1/3}$)")
    ax.set_title("Eqs. (3), (7)-(9) at the held-out PSR")
    ax.legend(fontsize=7)
    inset.set_xlabel("measured")
    inset.set_ylabel("predicted")
    if fit.get("paper"):
        inset.set_title(f"the paper at PSR 9: $R^2$ = {fit['paper']['validation_r2_psr9']:g}", fontsize=9)
    inset.legend(fontsize=7)
    return save(fig, outdir, "fig12_predicted_vs_measured"), None


def fig14_e_vs_cum(fit, outdir):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    runs = fit["runs"]
    for psr in sorted({r["psr"] for r in runs}):
        sel = [r for r in runs if r["psr"] == psr]
        ax.plot([r["Cu_m"] for r in sel], [r["void_ratio"] for r in sel], "o", label=f"PSR {psr:g}")
    rho = fit["e_vs_Cu_m"]["eq4"].get("spearman")
    ax.set_xlabel("$C_u^m$ (Eq. (4))")
    ax.set_ylabel("void ratio e")
    ax.set_title("e against Cu^m" + (f" (Spearman {rho:.3f})" if rho is not None else ""))
    ax.legend(fontsize=8)
    return save(fig, outdir, "fig14_e_vs_Cum")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", nargs="+",
                    help="sweep directories with summary.csv (and the runs' .h5 files), or summary CSV files")
    ap.add_argument("-o", "--outdir", help="where the PNGs go (default: figures/ beside the first summary)")
    ap.add_argument("--fit", help="tamp fit JSON (default: fit.json beside the first summary)")
    ap.add_argument("--counts-psr", type=float, default=7.5, help="PSR of Fig. 6 (nearest present)")
    args = ap.parse_args()

    rows, dirs = [], [d for d in args.dir if os.path.isdir(d)]
    for d in args.dir:
        summary = os.path.join(d, "summary.csv") if d in dirs else d
        if not os.path.isfile(summary):
            die(f"{summary}: no such file (run `tamp sweep` first)")
        rows += read_summary(summary)
    first = args.dir[0] if args.dir[0] in dirs else os.path.dirname(args.dir[0]) or "."
    outdir = args.outdir or os.path.join(first, "figures")
    os.makedirs(outdir, exist_ok=True)
    written, skipped = [], []

    def keep(result):
        path, why = result if isinstance(result, tuple) else (result, None)
        (written.append(path) if path else skipped.append(why))

    keep(fig02_psd(dirs, outdir) if dirs else (None, "Fig. 2: no sweep directory (the runs' .h5 files)"))
    keep(against_fc(collect(rows, lambda r: r["G0"] / 1e6), "$G_0$ (MPa)", "G0 against FC", outdir,
                    "fig04_G0_vs_FC"))
    keep(against_fc(collect(rows, lambda r: r["CN_m"]), "$CN_m$", "Mechanical coordination number",
                    outdir, "fig05_CNm_vs_FC"))
    keep(fig06_counts(rows, outdir, args.counts_psr))
    keep(fig07_g0_vs_cnm(rows, outdir))
    keep(against_fc(collect(rows, lambda r: r["void_ratio"]), "void ratio e", "Void ratio against FC",
                    outdir, "fig08_e_vs_FC"))

    fit_path = args.fit or os.path.join(first, "fit.json")
    if os.path.isfile(fit_path):
        with open(fit_path) as f:
            try:
                fit = json.load(f)
            except json.JSONDecodeError as e:
                die(f"{fit_path}: not JSON ({e})")
        fc_grid = defaultdict(set)
        for r in rows:
            psr, fc = nominal(r)
            fc_grid[psr].add(fc)
        fc_grid = {p: sorted(v) for p, v in fc_grid.items()}
        for p in fig09_10_cum(fit, fc_grid, outdir):
            keep(p)
        keep(fig11_ab(fit, outdir))
        keep(fig12_validation(fit, outdir))
        keep(fig14_e_vs_cum(fit, outdir))
    elif args.fit:
        die(f"{args.fit}: no such file")
    else:
        skipped.append(f"Figs. 9-12 and 14: no {fit_path} (run `tamp fit {' '.join(args.dir)}` first)")

    for why in skipped:
        print(f"figures.py: skipped: {why}", file=sys.stderr)
    for path in written:
        print(path)


if __name__ == "__main__":
    main()
