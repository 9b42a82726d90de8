#!/usr/bin/env bash
# Latency of the streaming path: a simulated voyage served by `lodestar replay` at a chosen rate over the TCP spoke
# protocol into `lodestar run tcp://...`. The pipeline's frame latency (admission of an assembled revolution, i.e.
# its last spoke, to its pose written) is read from summary.json: median-like mean and p99.
#   bash perf/stream_latency.sh [FRAMES] [RATE]      (defaults: 60 frames, --rate 10 = ten times real time)
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-60}
rate=${2:-10}
bin=build/bin/lodestar
[ -x "$bin" ] || { echo "stream_latency: build first (bash scripts/build.sh)"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" simulate --scenario curved-outport --frames "$frames" --output "$work/seq" --quiet >/dev/null
port=$((20000 + RANDOM % 20000))
"$bin" replay "$work/seq" --listen "tcp://127.0.0.1:$port" --rate "$rate" >"$work/replay.log" 2>&1 &
replay_pid=$!
sleep 1
"$bin" run "tcp://127.0.0.1:$port" --output "$work/out" --ground-truth "$work/seq/groundtruth.tum" --quiet >"$work/run.log"
wait "$replay_pid"
python3 - "$work/out/summary.json" "$rate" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
lat = s["frame_latency_ms"]
ev = s.get("evaluation", {})
print(f"stream latency at --rate {sys.argv[2]}: {s['frames']['read']} frames, last spoke -> pose "
      f"mean {lat['mean']:.1f} ms, p99 {lat['p99']:.1f} ms; registration p99 {s['stages']['registration']['p99_ms']:.1f} ms; "
      f"APE {ev.get('ape', {}).get('translation_m', {}).get('rmse', float('nan')):.2f} m")
PY
