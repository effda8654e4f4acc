#!/usr/bin/python3
"""Time to G0: whole `tamp run`s from the mixture to G0, one row per run, for the preparation
methods to compare (docs/performance.md, "Time to G0").

  bench/time_to_g0.py OUT.csv [--tamp build/tamp] [--psr 3 9] [--n 4000 16000]
      [--seeds 3] [--seeds-large 1] [--large 16000] [--threads 1] [--jobs 1]
      [--variant NAME=KEY=VALUE[,KEY=VALUE...]]...

Every run is configs/paper/base.toml (six walls, the paper's criteria: unbalanced ratio 1e-5,
every wall within 0.1 % of 200 kPa; FIRE; dynamic probe at 1e-5) at FC 30 % with the variant's
overrides. A row holds the force evaluations per stage (steps: one force evaluation each), CPU
and wall time, peak memory (the run's maxrss), G0, e and CN_m. Rows already in OUT.csv are kept
and not rerun, so an interrupted table is finished by the same command. Needs only the Python
standard library.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

FIELDS = ["variant", "psr", "n", "seed", "threads", "steps_relax", "steps_compress",
          "steps_probe", "cpu_s", "wall_s", "wall_s_relax", "wall_s_compress", "wall_s_probe",
          "peak_rss_mb", "G0", "void_ratio", "CN_m", "unbalanced_ratio", "stress_zz",
          "run_wall_s"]


def parse_variant(text):
    name, _, sets = text.partition("=")
    if not name or not sets:
        raise SystemExit(f"time_to_g0.py: --variant {text!r}: expected NAME=KEY=VALUE[,...]")
    return name, [s for s in sets.split(",") if s]


def run_one(tamp, root, variant, sets, psr, n, seed, threads):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "run.h5")
        cmd = [tamp, "run", os.path.join(root, "configs/paper/base.toml"), "-o", out,
               "--threads", str(threads),
               "--set", f"sample.particles={n}", "--set", f"sample.psr={psr}",
               "--set", "sample.fines_content=0.3", "--set", f"sample.seed={seed}",
               "--set", "output.checkpoint_interval=0"]
        for s in sets:
            cmd += ["--set", s]
        t0 = time.monotonic()
        # A child of its own, so that its maxrss is the run's alone.
        pid = os.fork()
        if pid == 0:
            try:
                fd = os.open(os.path.join(tmp, "stdout"), os.O_WRONLY | os.O_CREAT)
                os.dup2(fd, 1)
                err = os.open(os.path.join(tmp, "stderr"), os.O_WRONLY | os.O_CREAT)
                os.dup2(err, 2)
                os.execv(tamp, cmd)
            except OSError as e:
                os.write(2, f"cannot run {tamp}: {e}\n".encode())
            os._exit(127)
        _, status, usage = os.wait4(pid, 0)
        wall = time.monotonic() - t0
        if status != 0:
            with open(os.path.join(tmp, "stderr")) as f:
                raise RuntimeError(f"{variant} psr {psr} n {n} seed {seed}: {f.read().strip()}")
        with open(os.path.join(tmp, "stdout")) as f:
            summary = json.loads(f.read().strip().splitlines()[-1])
    row = {"variant": variant, "psr": psr, "n": n, "seed": seed, "threads": threads,
           "peak_rss_mb": usage.ru_maxrss / 1024.0, "run_wall_s": wall}
    for k in FIELDS:
        if k not in row:
            row[k] = summary.get(k)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--tamp", default="build/tamp")
    ap.add_argument("--psr", type=float, nargs="+", default=[3.0, 9.0])
    ap.add_argument("--n", type=int, nargs="+", default=[4000, 16000])
    ap.add_argument("--seeds", type=int, default=3, help="seeds at N below --large")
    ap.add_argument("--seeds-large", type=int, default=1, help="seeds at N >= --large")
    ap.add_argument("--large", type=int, default=16000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variant", action="append", default=[],
                    help="NAME=KEY=VALUE[,KEY=VALUE...] (default: fire and fire+stiffness)")
    a = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    variants = [parse_variant(v) for v in a.variant] or [
        ("fire", []), ("fire+stiffness", ['prepare.masses="stiffness"'])]
    done = set()
    rows = []
    if os.path.exists(a.out):
        with open(a.out) as f:
            for r in csv.DictReader(f):
                rows.append(r)
                done.add((r["variant"], float(r["psr"]), int(r["n"]), int(r["seed"]),
                          int(r["threads"])))
    todo = []
    for n in a.n:
        for psr in a.psr:
            for seed in range(1, 1 + (a.seeds if n < a.large else a.seeds_large)):
                for name, sets in variants:  # interleaved, so that drifts hit both alike
                    if (name, psr, n, seed, a.threads) not in done:
                        todo.append((name, sets, psr, n, seed))
    for name, sets, psr, n, seed in todo:
        row = run_one(os.path.abspath(a.tamp), root, name, sets, psr, n, seed, a.threads)
        rows.append(row)
        with open(a.out + ".tmp", "w", newline="") as f:
            w = csv.DictWriter(f, FIELDS)
            w.writeheader()
            w.writerows(rows)
        os.replace(a.out + ".tmp", a.out)
        print(f"{name:>16} psr {psr:g} n {n} seed {seed}: compress {row['steps_compress']} "
              f"steps, cpu {row['cpu_s']:.1f} s, G0 {row['G0'] / 1e6:.1f} MPa, "
              f"e {row['void_ratio']:.4f}", flush=True)


if __name__ == "__main__":
    try:
        main()
    except (RuntimeError, OSError) as e:
        sys.exit(f"time_to_g0.py: {e}")
