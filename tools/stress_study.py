#!/usr/bin/python3
"""G0 against the confining stress (docs/reproduction.md, "G0 against confining stress"): reads the
summary.csv of finished sweeps of configs/studies/stress/ and fits, per mixture, the exponent n
of G0 = A sigma0^n by least squares in log-log, and the exponent at fixed fabric: Eq. (1) of
the paper (Gong et al. 2024) normalises G0 by sigma0^(1/3) and lets CN_m carry the rest,
G0 / sigma0^(1/3) proportional to (19.08 CN_m - 66.72); so n_fabric fits
G0 / (19.08 CN_m - 66.72) = B sigma0^n_fabric, which is 1/3 where Eq. (1)'s normalisation holds.
Prints a Markdown table and writes a figure (G0, CN_m and e against sigma0).

usage: tools/stress_study.py SWEEP_DIR... [--png FILE] [--json FILE]
Units: sigma0 in Pa in the CSV, kPa in the table and figure; G0 in MPa."""
import argparse, csv, json, math, pathlib, sys

ap = argparse.ArgumentParser()
ap.add_argument('sweeps', nargs='+', help='sweep output folders with summary.csv')
ap.add_argument('--png', help='figure to write')
ap.add_argument('--json', help='fit results to write')
a = ap.parse_args()


def fail(msg):
    print(f'stress_study.py: {msg}', file=sys.stderr)
    sys.exit(1)


def fit(xs, ys):  # least squares y = c + n x; returns n, c, R^2
    m = len(xs)
    mx, my = sum(xs) / m, sum(ys) / m
    sxx = sum((x - mx) ** 2 for x in xs)
    n = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    c = my - n * mx
    ss = sum((y - my) ** 2 for y in ys)
    res = sum((y - c - n * x) ** 2 for x, y in zip(xs, ys))
    return n, c, 1.0 - res / ss if ss > 0 else 1.0


mixtures = []
for d in a.sweeps:
    path = pathlib.Path(d) / 'summary.csv'
    try:
        rows = list(csv.DictReader(path.open()))
    except OSError as e:
        fail(f'{path}: {e.strerror} (is the sweep finished?)')
    need = ('confining_stress', 'G0', 'CN_m', 'void_ratio', 'psr', 'fines_content_requested')
    missing = [k for k in need if not rows or k not in rows[0]]
    if missing:
        fail(f'{path}: no column {missing[0]} (not a tamp sweep summary)')
    rows.sort(key=lambda r: float(r['confining_stress']))
    s = [float(r['confining_stress']) for r in rows]
    if len(set(s)) < 2:
        fail(f'{path}: needs two or more confining stresses, has {len(set(s))}')
    g0 = [float(r['G0']) for r in rows]
    cn = [float(r['CN_m']) for r in rows]
    ls = [math.log(v) for v in s]
    n, _, r2 = fit(ls, [math.log(v) for v in g0])
    nf, _, r2f = fit(ls, [math.log(g / (19.08 * c - 66.72)) for g, c in zip(g0, cn)])
    mixtures.append({
        'sweep': str(d), 'psr': float(rows[0]['psr']),
        'fines_content': float(rows[0]['fines_content_requested']),
        'particles': int(float(rows[0]['Np'])),
        'box_over_dmax': min(float(r['box_over_dmax']) for r in rows),
        'box_over_d50': min(float(r['box_over_d50']) for r in rows),
        'sigma0': s, 'G0': g0, 'CN_m': cn, 'void_ratio': [float(r['void_ratio']) for r in rows],
        'bulk_modulus': [float(r['bulk_modulus']) if r.get('bulk_modulus') else None for r in rows],
        'poisson_ratio': [float(r['poisson_ratio']) if r.get('poisson_ratio') else None
                          for r in rows],
        'n': n, 'n_r2': r2, 'n_fabric': nf, 'n_fabric_r2': r2f})

print('| mixture | N | box / d_max, d50 | sigma0 kPa | G0 MPa | CN_m | e | n (R^2) '
      '| n at fixed fabric (R^2) |')
print('|---|---|---|---|---|---|---|---|---|')
for m in mixtures:
    label = f"PSR {m['psr']:g}, FC {100 * m['fines_content']:.0f} %"
    print(f"| {label} | {m['particles']} | {m['box_over_dmax']:.1f}, {m['box_over_d50']:.1f} | "
          + ', '.join(f'{v / 1e3:g}' for v in m['sigma0']) + ' | '
          + ', '.join(f'{v / 1e6:.1f}' for v in m['G0']) + ' | '
          + ', '.join(f'{v:.3f}' for v in m['CN_m']) + ' | '
          + ', '.join(f'{v:.4f}' for v in m['void_ratio'])
          + f" | {m['n']:.3f} ({m['n_r2']:.4f}) | {m['n_fabric']:.3f} ({m['n_fabric_r2']:.4f}) |")

if a.json:
    pathlib.Path(a.json).write_text(json.dumps(mixtures, indent=1) + '\n')
if a.png:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for m in mixtures:
        label = f"PSR {m['psr']:g}, FC {100 * m['fines_content']:.0f} % (n = {m['n']:.3f})"
        kpa = [v / 1e3 for v in m['sigma0']]
        line, = ax[0].loglog(kpa, [v / 1e6 for v in m['G0']], 'o-', label=label)
        # Slope 1/3 through the 200 kPa point: Hertz contacts at a fixed fabric.
        ref = [v for v, k in zip(m['G0'], kpa) if abs(k - 200) < 1e-9]
        if ref:
            ax[0].loglog(kpa, [ref[0] / 1e6 * (k / 200) ** (1 / 3) for k in kpa], ':',
                         color=line.get_color())
        ax[1].semilogx(kpa, m['CN_m'], 'o-', color=line.get_color())
        ax[2].semilogx(kpa, m['void_ratio'], 'o-', color=line.get_color())
    ax[0].set(xlabel='sigma0 (kPa)', ylabel='G0 (MPa)', title='G0 (dotted: slope 1/3)')
    ax[1].set(xlabel='sigma0 (kPa)', ylabel='CN_m', title='mechanical coordination number')
    ax[2].set(xlabel='sigma0 (kPa)', ylabel='e', title='void ratio')
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    try:
        fig.savefig(a.png, dpi=110)
    except OSError as e:
        fail(f'{a.png}: {e.strerror}')
