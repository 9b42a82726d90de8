#!/usr/bin/env bash
# What loop closure costs a replay (issue 16: "at most 10 % slower at 2 threads"), measured as ratios in one run:
# `lodestar run` of the same simulated voyage with --loop-closure off and on, alternated PAIRS times so that a
# change of the machine's load hits both alike. Reports wall time, CPU time (user + sys) and peak RSS per setting,
# the ratios on / off (of the summed times), and the loop-closure figures of summary.json.
#
#   bash perf/loop_closure_overhead.sh                       # circuit-laps, 410 frames, 1024 px, 3 pairs, 2 threads
#   SCENARIO=ferry-there-and-back FRAMES=280 PAIRS=5 bash perf/loop_closure_overhead.sh
#   BUILD=build-perf THREADS=2 bash perf/loop_closure_overhead.sh
#   RUN_ARGS="--config my.yaml" bash perf/loop_closure_overhead.sh   # more options for both runs
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
SCENARIO=${SCENARIO:-circuit-laps}
FRAMES=${FRAMES:-410}
SIZE=${SIZE:-1024}
PAIRS=${PAIRS:-3}
THREADS=${THREADS:-2}
DATA=${DATA:-/tmp/lodestar-perf-data}
bin=$BUILD/bin/lodestar
[ -x "$bin" ] || { echo "loop_closure_overhead: $bin not found; build first (bash scripts/build.sh)" >&2; exit 1; }
seq=$DATA/lc-$SCENARIO-$FRAMES-$SIZE
if [ ! -f "$seq/radar/timestamp.txt" ] || [ "$(wc -l <"$seq/radar/timestamp.txt")" -ne "$FRAMES" ]; then
    echo "simulating $SCENARIO ($FRAMES frames, $SIZE px)"
    "$bin" simulate --scenario "$SCENARIO" --frames "$FRAMES" --size "$SIZE" --output "$seq" --overwrite --quiet >/dev/null
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for pair in $(seq 1 "$PAIRS"); do
    for lc in off on; do
        /usr/bin/time -f "%e %U %S %M" -o "$work/time-$lc-$pair" \
            "$bin" run "$seq" --output "$work/out-$lc-$pair" --threads "$THREADS" --loop-closure "$lc" --quiet \
            ${RUN_ARGS:-} >"$work/log-$lc-$pair" 2>&1
    done
done
python3 - "$work" "$PAIRS" "$SCENARIO" "$FRAMES" "$SIZE" "$THREADS" <<'PY'
import json, os, sys
work, pairs, scenario, frames, size, threads = sys.argv[1], int(sys.argv[2]), *sys.argv[3:]
def times(lc):
    rows = [list(map(float, open(os.path.join(work, f"time-{lc}-{p}")).read().split()[-4:])) for p in range(1, pairs + 1)]
    return [sum(r[0] for r in rows), sum(r[1] + r[2] for r in rows), max(r[3] for r in rows) / 1024.0, rows]
off, on = times("off"), times("on")
s = json.load(open(os.path.join(work, f"out-on-{pairs}", "summary.json")))
lc = s["loop_closure"]
print(f"{scenario}, {frames} frames at {size} px, {threads} threads, {pairs} off/on pairs alternated; "
      f"load average {os.getloadavg()[0]:.1f} at the end")
print("| setting | wall per run (s) | CPU per run (s) | peak RSS (MiB) |")
print("|---|---|---|---|")
for name, t in (("off", off), ("on", on)):
    walls = ", ".join(f"{r[0]:.2f}" for r in t[3])
    print(f"| loop closure {name} | {t[0] / pairs:.2f} ({walls}) | {t[1] / pairs:.2f} | {t[2]:.0f} |")
print(f"ratio on / off: wall **{on[0] / off[0]:.3f}**, CPU {on[1] / off[1]:.3f}, peak RSS {on[2] / off[2]:.3f}")
e, o = s.get("evaluation"), s.get("evaluation_optimized")
ape = (f"; APE {e['ape']['translation_m']['rmse']:.2f} m odometry, {o['ape']['translation_m']['rmse']:.2f} m optimised"
       if e and o else "")
print(f"loop closure: {lc['keyframes']} place keyframes, {lc['candidates']} candidates, {lc['loops']} loops, "
      f"{lc['loop_closure_seconds']:.2f} s in the loop-closure node, {lc['place_descriptor_seconds']:.2f} s of place "
      f"descriptors, {lc['memory_bytes_per_km'] / 1e3:.0f} kB per km{ape}")
PY
