#!/bin/bash
# tamp beside LAMMPS, LIGGGHTS and YADE on the same packings, interleaved (every code and mode
# once per round, REPS rounds) so that all see the same machine state; medians and the ratio to
# the fastest peer in each row. Builds nothing: needs build/tamp and the Debian peers.
# usage: bench/peers.sh OUTDIR [REPS] [PACKINGS...]   (default: the shared 20k and 100k packings)
# env:   CODES (default "tamp lammps liggghts yade tamp2"), TAMP (default build/tamp), SHARED (default ../shared/bench), CPU (core to pin, default 0),
#        THREADS (tamp threads for a second tamp column, default 2), TAMP_STEPS, LMP_STEPS, YADE_STEPS
# out:   OUTDIR/results.tsv (round code mode N steps particle_steps_per_s maxrss_kB cpu_s),
#        OUTDIR/table.md (medians of the codes' own loop timers; the same per CPU-second of the
#        whole process, setup included, which a loaded machine disturbs less; peak memory)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$1; REPS=${2:-3}; shift 2 || shift $#
TAMP=${TAMP:-$ROOT/build/tamp}
SHARED=${SHARED:-$ROOT/../shared/bench}
CPU=${CPU:-0}; THREADS=${THREADS:-2}
mkdir -p "$OUT"
PACKS=("$@")
if [ ${#PACKS[@]} -eq 0 ]; then
  for n in 20k 100k; do
    [ -f "$OUT/pack$n.txt" ] || zcat "$SHARED/data/pack$n.txt.gz" > "$OUT/pack$n.txt"
    PACKS+=("$OUT/pack$n.txt")
  done
fi
: > "$OUT/results.tsv"
# steps sized so that one run takes a few seconds on one core
steps_for() { # code N
  local n=$2
  case $1 in
    tamp*) echo "${TAMP_STEPS:-$(( 40000000 / n * 10 ))}" ;;
    yade) echo "${YADE_STEPS:-$(( 4000000 / n * 10 ))}" ;;
    *) echo "${LMP_STEPS:-$(( 10000000 / n * 10 ))}" ;;
  esac
}
run_one() { # round code mode pack
  local round=$1 code=$2 mode=$3 pack=$4 n steps log pss rss
  n=$(head -1 "$pack" | cut -d' ' -f1)
  steps=$(steps_for "$code" "$n")
  log=$OUT/$code.$mode.$n.r$round
  case $code in
    tamp) /usr/bin/time -v -o "$log.time" taskset -c "$CPU" "$TAMP" bench-scene "$pack" \
            --steps "$steps" --mode "$mode" --threads 1 > "$log" ;;
    tamp2) /usr/bin/time -v -o "$log.time" "$TAMP" bench-scene "$pack" \
            --steps "$steps" --mode "$mode" --threads "$THREADS" > "$log" ;;
    lammps|liggghts) WORK=$OUT/work.$code /usr/bin/time -v -o "$log.time" taskset -c "$CPU" \
            "$SHARED/${code}_bench.sh" "$pack" "$steps" "$mode" 1 > "$log" ;;
    yade) YADE_CPU=$CPU /usr/bin/time -v -o "$log.time" \
            "$SHARED/yade_bench.sh" "$pack" "$steps" "$mode" > "$log" ;;
  esac
  pss=$(tail -1 "$log" | cut -d= -f2)
  rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$log.time")
  cpu=$(awk -F': ' '/User time|System time/ {s += $2} END {print s}' "$log.time")
  printf "%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n" "$round" "$code" "$mode" "$n" "$steps" "$pss" "$rss" "$cpu" |
    tee -a "$OUT/results.tsv"
}
for ((round = 1; round <= REPS; round++)); do
  for pack in "${PACKS[@]}"; do for mode in frictionless mindlin; do
    for code in ${CODES:-tamp lammps liggghts yade tamp2}; do run_one "$round" "$code" "$mode" "$pack"; done
  done; done
done
/usr/bin/python3 - "$OUT" "$THREADS" <<'PY'
import sys, statistics, collections
out, threads = sys.argv[1], sys.argv[2]
rows = [l.split('\t') for l in open(out + '/results.tsv').read().splitlines() if l]
v = collections.defaultdict(list); m = collections.defaultdict(list); c = collections.defaultdict(list)
for r, code, mode, n, steps, pss, rss, cpu in rows:
    v[(n, mode, code)].append(float(pss)); m[(n, mode, code)].append(float(rss))
    c[(n, mode, code)].append(int(n) * int(steps) / float(cpu))
# Columns only for the codes that ran (CODES may leave some out).
codes = [k for k in ['tamp', 'lammps', 'liggghts', 'yade'] if any(key[2] == k for key in v)]
lines = ['| N | mode | ' + ' | '.join(codes) + f' | tamp / fastest peer | tamp {threads} threads / 1 |',
         '|---|---|' + '---|' * (len(codes) + 2)]
cpu = ['| N | mode | ' + ' | '.join(f'{c_} per CPU-s' for c_ in codes) + ' | tamp / fastest peer |',
       '|---|---|' + '---|' * (len(codes) + 1)]
mem = ['| N | mode | ' + ' | '.join(f'{c} B/particle' for c in codes) + ' |', '|---|---|' + '---|' * len(codes)]
for (n, mode) in sorted({(k[0], k[1]) for k in v}, key=lambda t: (int(t[0]), t[1])):
    med = {c: statistics.median(v[(n, mode, c)]) for c in codes + ['tamp2'] if (n, mode, c) in v}
    peer = max([med[c] for c in codes[1:] if c in med] or [float('nan')])
    lines.append(f'| {n} | {mode} | ' + ' | '.join(f'{med[c]:.3g}' for c in codes if c in med) +
                 f' | {med["tamp"] / peer:.2f} | {med.get("tamp2", float("nan")) / med["tamp"]:.2f} |')
    cm = {k: statistics.median(c[(n, mode, k)]) for k in codes if (n, mode, k) in c}
    cpu.append(f'| {n} | {mode} | ' + ' | '.join(f'{cm[k]:.3g}' for k in codes if k in cm) +
               f' | {cm["tamp"] / max([cm[k] for k in codes[1:] if k in cm] or [float("nan")]):.2f} |')
    mem.append(f'| {n} | {mode} | ' + ' | '.join(
        f'{1024 * statistics.median(m[(n, mode, c)]) / int(n):.0f}' for c in codes if (n, mode, c) in m) + ' |')
open(out + '/table.md', 'w').write('\n'.join(lines + [''] + cpu + [''] + mem) + '\n')
print('\n'.join(lines + [''] + cpu + [''] + mem))
PY
