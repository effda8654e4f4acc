#!/usr/bin/python3
"""G0 against the particle count N, walls against a periodic cell (docs/methods.md, "Periodic
cell: G0 against N"): runs the sweep grids of configs/studies/rev/ (or reads finished ones) and
prints one Markdown table per mixture: per boundary and N the seeds' mean G0, its standard
deviation, the mean void ratio and CN_m, the deviation of the mean from the largest N's, and the
smallest N from which every mean stays within 2 % of the largest N's.

usage: tools/rev_study.py OUTDIR [--tamp TAMP] [--jobs 1] [--no-run] [GRID.toml ...]
A sweep is resumable: rerunning skips finished runs. Default grids: walls.toml, periodic.toml."""
import argparse, json, pathlib, statistics, subprocess, sys

import h5py
from tamp_paths import CONFIGS, TAMP_HELP, default_tamp, tamp_command

ap = argparse.ArgumentParser()
ap.add_argument('outdir')
ap.add_argument('--tamp', default=default_tamp(), help=TAMP_HELP)
ap.add_argument('--jobs', default='1')
ap.add_argument('--no-run', action='store_true', help='only read OUTDIR/<grid>/summary.csv')
ap.add_argument('grids', nargs='*')
a = ap.parse_intermixed_args()
study = CONFIGS / 'studies/rev'
grids = [pathlib.Path(g) for g in a.grids] or [study / 'walls.toml', study / 'periodic.toml']
out = pathlib.Path(a.outdir)
if not a.no_run:
    a.tamp = tamp_command(a.tamp, 'rev_study.py')


def manifest_psr(grid):  # the grid's fixed sample.psr, else the base config's
    for line in grid.read_text().splitlines():
        if line.startswith('"sample.psr"'):
            return line.split('=')[1]
    return 3.0

by_group = {}  # (psr, fc, boundary) -> {N: [/results of each finished run]}
failed = {}    # (psr, fc, boundary) -> {N: [first words of each error]}
for g in grids:
    d = out / g.stem
    if not a.no_run:
        # A failed run (e.g. a linear probe refused) fails the sweep; the others are read below.
        subprocess.run([a.tamp, 'sweep', str(g), '-o', str(d), '--jobs', a.jobs])
    manifest = json.loads((d / 'manifest.json').read_text())
    for run in manifest['runs']:
        if run['status'] == 'done':
            with h5py.File(d / run['file'], 'r') as f:
                row = {k: (v.decode() if isinstance(v, bytes) else v)
                       for k, v in f['results'].attrs.items()}
            key = (float(row['psr']), round(float(row['fines_content_requested']), 3),
                   row['boundary'])
            by_group.setdefault(key, {}).setdefault(int(row['Np']), []).append(row)
        elif run['status'] == 'failed':
            # The key from the overrides, the run never wrote /results.
            ov = dict(o.split('=', 1) for o in run['overrides'])
            key = (float(ov.get('sample.psr', manifest_psr(g))), 0.3,
                   ov['sample.boundary'].strip('"'))
            failed.setdefault(key, {}).setdefault(int(ov['sample.particles']), []).append(
                (run['error'] or '?').split(':')[2].strip()[:60])

for (psr, fc, boundary), runs in sorted(by_group.items()):
    sizes = sorted(runs)
    mean = {n: statistics.mean(float(r['G0']) for r in runs[n]) for n in sizes}
    ref = mean[sizes[-1]]
    within = [n for n in sizes if abs(mean[n] / ref - 1) <= 0.02]
    # The smallest N from which every larger N is within 2 % too.
    converged = next((n for n in sizes if all(m in within for m in sizes if m >= n)), None)
    if len(sizes) == 1:
        verdict = 'one N only: no convergence to read'
    elif converged == sizes[-1]:
        verdict = 'no smaller N within 2 %: not converged at the largest N'
    else:
        verdict = f'within 2 % from N = {converged}'
    print(f'\nPSR {psr:g}, FC {100 * fc:.0f} %, {boundary}: reference N = {sizes[-1]} '
          f'(mean G0 {ref / 1e6:.1f} MPa); {verdict}')
    print('| N | seeds | G0 mean (MPa) | G0 std (MPa) | e | CN_m | vs largest N | wall s / run |')
    print('|---|---|---|---|---|---|---|---|')
    for n, errors in sorted(failed.get((psr, fc, boundary), {}).items()):
        print(f'(N = {n}: {len(errors)} run(s) failed: {"; ".join(sorted(set(errors)))})')
    for n in sizes:
        g0 = [float(r['G0']) for r in runs[n]]
        sd = statistics.stdev(g0) if len(g0) > 1 else float('nan')
        e = statistics.mean(float(r['void_ratio']) for r in runs[n])
        cn = statistics.mean(float(r['CN_m']) for r in runs[n])
        t = statistics.mean(float(r['wall_s']) for r in runs[n])
        print(f'| {n} | {len(g0)} | {mean[n] / 1e6:.1f} | {sd / 1e6:.1f} | {e:.3f} | {cn:.2f} '
              f'| {100 * (mean[n] / ref - 1):+.1f} % | {t:.0f} |')
