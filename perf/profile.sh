#!/usr/bin/env bash
# Profiles a replay of a sequence with `perf record -g` and prints a readable report (see docs/performance.md).
#
#   bash perf/profile.sh [SEQUENCE] [THREADS]
#       SEQUENCE  a sequence directory (default: a 60-frame steep-turn-harbour voyage simulated on first use)
#       THREADS   worker threads of `lodestar run` (default 1: one stack per sample, easiest to read)
#   BUILD=build-x OUT=/tmp/prof TOP=30 bash perf/profile.sh ...
#
# The Release build as it ships (-O2 -g -fno-omit-frame-pointer) gives frame-pointer call graphs. When the
# machine exposes no hardware counters (virtual machines: `perf stat -e instructions true` says
# "<not supported>"), the software clock event cpu-clock is sampled instead of cycles. Without perf at all
# (or perf_event_paranoid too high), it falls back to valgrind --tool=callgrind on the same replay.
#
# Outputs in $OUT: perf.data, report.txt (flat top entries, self time), callers.txt (top entries with their
# call chains, children time) and folded.txt (folded stacks "a;b;c count", for flame-graph tools).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${BUILD:-build-perf}
OUT=${OUT:-/tmp/lodestar-profile}
TOP=${TOP:-25}
SEQ=${1:-}
THREADS=${2:-1}
mkdir -p "$OUT"

cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD" -j2 --target lodestar >/dev/null
L=$ROOT/$BUILD/bin/lodestar
if [ -z "$SEQ" ]; then
    SEQ=$OUT/steep-turn-harbour-60
    [ -f "$SEQ/radar/timestamp.txt" ] ||
        "$L" simulate --scenario steep-turn-harbour --frames 60 --output "$SEQ" --overwrite --quiet >/dev/null
fi

if ! command -v perf >/dev/null || ! perf stat -e task-clock true >/dev/null 2>&1; then
    echo "profile: perf unavailable (install linux-perf, or lower /proc/sys/kernel/perf_event_paranoid);" \
        "falling back to valgrind --tool=callgrind (about 50x slower than native)"
    valgrind --tool=callgrind --callgrind-out-file="$OUT/callgrind.out" \
        "$L" run "$SEQ" --output "$OUT/run" --threads 1 --quiet >/dev/null 2>&1 || true
    callgrind_annotate --inclusive=yes "$OUT/callgrind.out" | head -n $((TOP + 20)) | tee "$OUT/report.txt"
    exit 0
fi

EVENT=cycles
if perf stat -e instructions true 2>&1 | grep -q "not supported"; then
    EVENT=cpu-clock
    echo "profile: no hardware counters on this machine (instructions <not supported>); sampling $EVENT"
fi

perf record -e "$EVENT" -F 999 -g -o "$OUT/perf.data" \
    "$L" run "$SEQ" --output "$OUT/run" --threads "$THREADS" --quiet 2>&1 | grep -E "frames/s|APE \(" || true

perf report -i "$OUT/perf.data" --stdio --no-children -g none --percent-limit 0.5 2>/dev/null |
    grep -v '^#' | grep -v '^$' | head -n "$TOP" >"$OUT/report.txt"
perf report -i "$OUT/perf.data" --stdio --children -g caller,0.5,callee --percent-limit 3 2>/dev/null |
    grep -v '^$' >"$OUT/callers.txt"
perf script -i "$OUT/perf.data" 2>/dev/null | awk '
    /^[^ \t]/ { if (stack != "") folded[stack]++; stack = ""; next }
    /^[ \t]+[0-9a-f]+ / {
        fn = $0; sub(/^[ \t]+[0-9a-f]+ /, "", fn); sub(/ \([^()]*\)$/, "", fn); sub(/\+0x[0-9a-f]+$/, "", fn)
        gsub(/;/, ",", fn); stack = (stack == "" ? fn : fn ";" stack); next }
    END { if (stack != "") folded[stack]++; for (s in folded) print s, folded[s] }' |
    awk '{ print $NF "\t" $0 }' | sort -t "$(printf '\t')" -k1,1nr | cut -f2- >"$OUT/folded.txt" || true

echo "== top $TOP entries by self time ($EVENT samples; $OUT/report.txt) =="
cat "$OUT/report.txt"
echo "== call chains: $OUT/callers.txt; folded stacks: $OUT/folded.txt =="
python3 - "$OUT/run/summary.json" <<'EOF' || true
import json, sys
s = json.load(open(sys.argv[1]))
print(f"run: {s['frames_per_second']:.1f} frames/s on {s['threads']} threads; stage mean / p99 ms:")
for name, v in s["stages"].items():
    print(f"  {name:<13} {v['mean_ms']:8.2f} {v['p99_ms']:8.2f}")
EOF
