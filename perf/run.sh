#!/usr/bin/env bash
# All lodestar benchmarks in one command; the measured tables go into perf/RESULTS.md between the markers
# "<!-- measured:begin -->" and "<!-- measured:end -->" (the analysis around them is kept).
#
#   bash perf/run.sh                      # build dir build-perf, data in /tmp/lodestar-perf-data
#   BUILD=build-x DATA=/data/perf bash perf/run.sh
#   QUICK=1 bash perf/run.sh              # shorter voyages (smoke test of the workflow)
#
# Throughput is wall clock (frames per second of `lodestar run`, and of read + decode only, bench_decode);
# stage times are thread CPU time (bench_stages), so a loaded machine distorts them less. On a shared machine
# compare ratios measured in the same run, not absolute figures between runs.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${BUILD:-build-perf}
DATA=${DATA:-/tmp/lodestar-perf-data}
QUICK=${QUICK:-0}
OUT=$DATA/results
mkdir -p "$DATA" "$OUT"

if [ "$QUICK" = 1 ]; then N1024=40; N2048=20; NLONG=400; NSHORT=40; else N1024=200; N2048=80; NLONG=2000; NSHORT=200; fi

cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD" -j2 --target lodestar bench_decode bench_stages bench_correlation >/dev/null
BIN=$ROOT/$BUILD/bin
L=$BIN/lodestar

simulate() {  # name frames size resolution
    local dir=$DATA/$1
    if [ ! -f "$dir/radar/timestamp.txt" ] || [ "$(wc -l <"$dir/radar/timestamp.txt")" -ne "$2" ]; then
        echo "simulating $1 ($2 frames, $3 px at $4 m/px)"
        "$L" simulate --scenario steep-turn-harbour --frames "$2" --size "$3" --resolution "$4" --output "$dir" \
            --overwrite --quiet --threads 2 >/dev/null
    fi
}
simulate s1024 "$N1024" 1024 2.71
simulate s2048 "$N2048" 2048 1.355
simulate s512_short "$NSHORT" 512 5.42
simulate s512_long "$NLONG" 512 5.42
simulate ape60 60 1024 2.71

json() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }

# End to end and the I/O bound.
for seq in s1024 s2048; do
    for t in 1 2; do
        echo "run $seq threads $t"
        /usr/bin/time -f "%U %S %M" -o "$OUT/decode_${seq}_t$t.time" \
            "$BIN/bench_decode" "$DATA/$seq" --threads "$t" --repeat 2 --json "$OUT/decode_${seq}_t$t.json" >/dev/null
        /usr/bin/time -f "%U %S %M" -o "$OUT/run_${seq}_t$t.time" \
            "$L" run "$DATA/$seq" --output "$OUT/run_${seq}_t$t" --threads "$t" --quiet >"$OUT/run_${seq}_t$t.log" 2>&1
    done
done
echo "stages"
"$BIN/bench_stages" "$DATA/s1024" --json "$OUT/stages_s1024.json" >"$OUT/stages_s1024.txt"
"$BIN/bench_stages" "$DATA/s2048" --frames 40 --json "$OUT/stages_s2048.json" >"$OUT/stages_s2048.txt"
echo "correlation"
"$BIN/bench_correlation" --bins 3600 --json "$OUT/correlation.json" >"$OUT/correlation.txt"
echo "memory"
for seq in s512_short s512_long; do
    "$L" run "$DATA/$seq" --output "$OUT/run_$seq" --threads 2 --quiet >"$OUT/run_$seq.log" 2>&1
done
echo "accuracy"
"$L" run "$DATA/ape60" --output "$OUT/run_ape60" --threads 2 --quiet >"$OUT/run_ape60.log" 2>&1

python3 - "$OUT" "$ROOT/perf/RESULTS.md" "$N1024" "$N2048" "$NSHORT" "$NLONG" <<'EOF'
import json, os, platform, subprocess, sys, datetime
out, results, n1024, n2048, nshort, nlong = sys.argv[1:7]
load = lambda p: json.load(open(os.path.join(out, p)))
cpu = next((l.split(':', 1)[1].strip() for l in open('/proc/cpuinfo') if l.startswith('model name')), platform.processor())
mem_gb = os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES') / 2**30
lines = []
lines.append(f"Measured {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')} on {cpu}, {os.cpu_count()} cores, "
             f"{mem_gb:.0f} GB, load average {os.getloadavg()[0]:.1f} at the end (shared machine).")
lines.append("")
lines.append(f"Voyages: steep-turn-harbour, {n1024} frames at 1024 px (2.71 m/px), {n2048} frames at 2048 px (1.355 m/px).")
lines.append("")
lines.append("| image | threads | read + decode only (frames/s) | `lodestar run` (frames/s) | run / decode |")
lines.append("|---|---|---|---|---|")
fps = {}
for seq, px in (("s1024", 1024), ("s2048", 2048)):
    for t in (1, 2):
        d = load(f"decode_{seq}_t{t}.json")["frames_per_second"]
        r = load(f"run_{seq}_t{t}/summary.json")["frames_per_second"]
        fps[(px, t)] = (d, r)
        lines.append(f"| {px} px | {t} | {d:.1f} | {r:.1f} | {r / d:.3f} |")
lines.append("")
for px in (1024, 2048):
    (d1, r1), (d2, r2) = fps[(px, 1)], fps[(px, 2)]
    lines.append(f"- {px} px, 1 -> 2 threads: pipeline x{r2 / r1:.2f}, decode-only x{d2 / d1:.2f}.")
lines.append("")
# CPU time per frame (user + sys from /usr/bin/time): independent of how many cores the other users left us.
# bench_decode reads the sequence 3 times (warm-up + 2 passes).
def cpu(name):
    u, s_, _ = open(os.path.join(out, name)).read().split()[-3:]
    return float(u) + float(s_)
lines.append("CPU time per frame (user + sys of the whole process, /usr/bin/time), and what it implies on 2 free cores:")
lines.append("")
# The pipeline bound is two cores over the CPU time per frame: the serial stage is not a bound of its own any more,
# since the free thread runs chunks of its association and residual evaluation (src/stages/parallel_for.hpp).
lines.append("| image | decode only (ms CPU/frame) | `lodestar run` (ms CPU/frame) | serial stage on one thread (bench_stages mean, ms) | decode bound, 2 cores (frames/s) | pipeline bound by CPU time, 2 cores (frames/s) |")
lines.append("|---|---|---|---|---|---|")
for seq, px, n in (("s1024", 1024, int(n1024)), ("s2048", 2048, int(n2048))):
    dec = 1e3 * cpu(f"decode_{seq}_t2.time") / (3 * n)
    run = 1e3 * cpu(f"run_{seq}_t2.time") / n
    st = load(f"stages_{seq}.json")["stages"]
    serial = st["odometry (surface + registration)"]["mean_ms"] + st["correlation"]["mean_ms"]
    lines.append(f"| {px} px | {dec:.2f} | {run:.2f} | {serial:.2f} | {2e3 / dec:.0f} | {2e3 / run:.0f} |")
lines.append("")
lines.append("Per-stage wall-clock times inside `lodestar run` at 2 threads (summary.json, ms; contended by the other stages):")
lines.append("")
lines.append("| image | stage | mean_ms | p99_ms |")
lines.append("|---|---|---|---|")
for seq, px in (("s1024", 1024), ("s2048", 2048)):
    st = load(f"run_{seq}_t2/summary.json")["stages"]
    for name in ("decode", "overlap", "features", "descriptor", "registration"):
        if name in st:
            lines.append(f"| {px} px | {name} | {st[name]['mean_ms']:.2f} | {st[name]['p99_ms']:.2f} |")
lines.append("")
for seq, px in (("s1024", 1024), ("s2048", 2048)):
    s = load(f"stages_{seq}.json")
    lines.append(f"Stages one frame at a time on one thread, thread CPU time per frame, {px} px ({s['frames']} frames, bench_stages):")
    lines.append("")
    lines.append("| stage | median_ms | p99_ms | mean_ms |")
    lines.append("|---|---|---|---|")
    for name, v in s["stages"].items():
        lines.append(f"| {name} | {v['median_ms']:.3f} | {v['p99_ms']:.3f} | {v['mean_ms']:.3f} |")
    lines.append("")
c = load("correlation.json")
lines.append(f"LodeStar correlation at {c['bins']} bins (bench_correlation, thread CPU time per call): FFT spectrum + "
             f"correlate {c['fft_spectrum_plus_correlate_ms']:.4f} ms, correlate alone {c['fft_correlate_ms']:.4f} ms, "
             f"direct O(n^2) {c['direct_ms']:.3f} ms: **{c['speedup']:.0f}x** (same rotation: {c['agree']}).")
lines.append("")
ms = load("run_s512_short/summary.json")["peak_memory_bytes"]
ml = load("run_s512_long/summary.json")["peak_memory_bytes"]
lines.append(f"Peak RSS against voyage length (512 px, 5.42 m/px, 2 threads, summary.json peak_memory_bytes): "
             f"{nshort} frames {ms / 2**20:.1f} MiB, {nlong} frames {ml / 2**20:.1f} MiB: ratio **{ml / ms:.3f}**.")
lines.append("")
ape = load("run_ape60/summary.json")["evaluation"]["ape"]
lines.append(f"Accuracy check (steep-turn-harbour, 60 frames, 1024 px): APE translation rmse "
             f"{ape['translation_m']['rmse']:.3f} m (max {ape['translation_m']['max']:.2f} m), rotation rmse "
             f"{ape['rotation_deg']['rmse']:.3f} deg.")
text = open(results).read() if os.path.exists(results) else "# Performance results\n\n<!-- measured:begin -->\n<!-- measured:end -->\n"
begin, end = "<!-- measured:begin -->", "<!-- measured:end -->"
if begin not in text or end not in text:
    text += f"\n{begin}\n{end}\n"
head, rest = text.split(begin, 1)
_, tail = rest.split(end, 1)
open(results, "w").write(head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
print("\n".join(lines))
EOF
