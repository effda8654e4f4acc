#!/usr/bin/python3
"""Runs the sensitivity grids of configs/studies/sensitivity/ with `tamp sweep` and prints one
Markdown table: each open choice of the protocol, its values, and G0, e, CN_m and wall time.

usage: tools/sensitivity.py OUTDIR [--tamp TAMP] [--jobs 2] [GRID.toml ...]
Every grid is a normal sweep (resumable: rerunning skips finished runs)."""
import argparse, csv, pathlib, statistics, subprocess, sys

from tamp_paths import CONFIGS, TAMP_HELP, default_tamp, tamp_command

ap = argparse.ArgumentParser()
ap.add_argument('outdir')
ap.add_argument('--tamp', default=default_tamp(), help=TAMP_HELP)
ap.add_argument('--jobs', default='2')
ap.add_argument('grids', nargs='*')
a = ap.parse_args()
grids = [pathlib.Path(g) for g in a.grids] or sorted(
    p for p in (CONFIGS / 'studies/sensitivity').glob('*.toml') if p.name != 'base.toml')
a.tamp = tamp_command(a.tamp, 'sensitivity.py')
out = pathlib.Path(a.outdir)
out.mkdir(parents=True, exist_ok=True)
rows = []
for g in grids:
    d = out / g.stem
    r = subprocess.run([a.tamp, 'sweep', str(g), '-o', str(d), '--jobs', a.jobs])
    if r.returncode != 0:
        sys.exit(f'sensitivity.py: sweep {g} failed (exit {r.returncode}); see {d}')
    with open(d / 'summary.csv') as f:
        for row in csv.DictReader(f):
            keys = [k for k in row if '.' in k]  # the varied keys, e.g. sample.seed
            rows.append((g.stem, ', '.join(f'{k}={row[k]}' for k in keys), row))

print('| study | setting | G0 (MPa) | G0 contact (MPa) | e | CN_m | steps | wall (s) |')
print('|---|---|---|---|---|---|---|---|')
for study, setting, r in rows:
    print(f"| {study} | {setting} | {float(r['G0']) / 1e6:.2f} | {float(r['G0_contact']) / 1e6:.2f} "
          f"| {float(r['void_ratio']):.4f} | {float(r['CN_m']):.3f} | {r['steps']} "
          f"| {float(r['wall_s']):.1f} |")
seeds = [float(r['G0']) for s, _, r in rows if s == 'seeds']
if len(seeds) > 1:
    print(f'\nseed scatter: G0 mean {statistics.mean(seeds) / 1e6:.2f} MPa, '
          f'std {statistics.stdev(seeds) / 1e6:.2f} MPa '
          f'({100 * statistics.stdev(seeds) / statistics.mean(seeds):.1f} %) over {len(seeds)} seeds')
