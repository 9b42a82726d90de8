#!/usr/bin/env bash
# Builds and runs the libFuzzer targets of every parser of outside data (tests/fuzz, docs/reliability.md).
#
#   scripts/fuzz.sh --short                   CI: every target for a bounded time (default 25 s each)
#   scripts/fuzz.sh --long [--runs N]         the long run: N executions per target (default 10,000,000)
#
# The short run uses libFuzzer seed 1 (LODESTAR_FUZZ_SEED=N for another, 0 for a random one); the long run a
# random seed.
# Options: --time S (seconds per target; in --long a cap besides --runs), --targets "a b" (names without
# fuzz_), --parallel P (targets run at once, default 1), --timeout S (an input slower than this is a finding;
# default 10; libFuzzer measures wall time, so raise it when the fuzzers share a loaded machine or run under
# nice), --no-build, --summary (only print the table of the last run from the logs).
# Everything goes under build-fuzz/: seeds/ (made by fuzz_make_seeds from the simulator, the writers and
# ../shared/data when present), corpus/<target>/ (grows across runs), artifacts/<target>/ (crash, leak, timeout and oom inputs),
# (inputs that once broke a parser, tests/fuzz/regressions/<target>/, are replayed at every start),
# logs/<target>.log and summary.md. Exits non-zero when any target found a crash, leak, timeout or oom.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD="$ROOT/build-fuzz"

MODE=short
RUNS=10000000
TIME=""
PARALLEL=1
UNIT_TIMEOUT=10
BUILD_FIRST=1
SUMMARY_ONLY=0
TARGETS="config_yaml meta_yaml timestamps azimuth_times trajectory oxford_polar png_frame navico_frame pcap spoke_protocol pohang moana rosbag stream_uri"
while [[ $# -gt 0 ]]; do
    case "$1" in
        --short) MODE=short ;;
        --long) MODE=long ;;
        --runs) RUNS="$2"; shift ;;
        --time) TIME="$2"; shift ;;
        --targets) TARGETS="$2"; shift ;;
        --parallel) PARALLEL="$2"; shift ;;
        --timeout) UNIT_TIMEOUT="$2"; shift ;;
        --no-build) BUILD_FIRST=0 ;;
        --summary) SUMMARY_ONLY=1 ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done
[[ "$MODE" == short && -z "$TIME" ]] && TIME=25

# The largest input each target is given: big enough for its real records (a Navico frame is 17,160 bytes, the
# capture seeds about 60 KB), small enough that a decompression bomb is caught by our own size checks.
max_len() {
    case "$1" in
        navico_frame) echo 20000 ;;
        pcap) echo 65536 ;;
        azimuth_times) echo 32768 ;;
        oxford_polar|png_frame|spoke_protocol|rosbag) echo 16384 ;;
        *) echo 4096 ;;
    esac
}

if [[ $SUMMARY_ONLY -eq 0 ]]; then
# --- Tools (idempotent; installs only when run as root and something is missing).
need=()
for pkg in clang libclang-rt-14-dev; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [[ ${#need[@]} -gt 0 ]]; then
    if [[ $(id -u) -eq 0 ]]; then
        apt-get install -y "${need[@]}" || { apt-get update && apt-get install -y "${need[@]}"; }
    else
        echo "fuzz.sh: missing packages ${need[*]} (run as root to install them)" >&2
        exit 1
    fi
fi

# --- Build: only the fuzz targets and the seed maker.
if [[ $BUILD_FIRST -eq 1 ]]; then
    mkdir -p "$BUILD"
    CC=clang CXX=clang++ cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DLODESTAR_FUZZ=ON \
        -DLODESTAR_BUILD_TESTS=OFF -DLODESTAR_BUILD_PERF=OFF \
        -DLODESTAR_SANITIZE=address,undefined,fuzzer-no-link >"$BUILD/configure.log" 2>&1 ||
        { cat "$BUILD/configure.log" >&2; exit 1; }
    cmake --build "$BUILD" -j"$(nproc)" --target lodestar_fuzz_targets
fi

# --- Seeds.
DATA="${LODESTAR_DATA_DIR:-$ROOT/../shared/data}"
rm -rf "$BUILD/seeds"
"$BUILD/bin/fuzz_make_seeds" "$BUILD/seeds" "$DATA"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
mkdir -p "$BUILD/logs"

run_target() {
    local t="$1"
    local corpus="$BUILD/corpus/$t" artifacts="$BUILD/artifacts/$t/" log="$BUILD/logs/$t.log"
    mkdir -p "$corpus" "$artifacts"
    local args=(-max_len="$(max_len "$t")" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout="$UNIT_TIMEOUT"
        -print_final_stats=1 -artifact_prefix="$artifacts")
    if [[ "$MODE" == long ]]; then
        args+=(-runs="$RUNS")
        [[ -n "$TIME" ]] && args+=(-max_total_time="$TIME")
    else
        # CI's short run is a regression check and starts every target from one fixed seed, so that a red CI
        # means a change broke something, not that this run's random walk was luckier than the last; the long
        # run explores with a new seed each time. LODESTAR_FUZZ_SEED overrides it (0: a random seed).
        args+=(-max_total_time="$TIME" -seed="${LODESTAR_FUZZ_SEED:-1}")
    fi
    # Inputs that once crashed a parser (tests/fuzz/regressions/<target>) are replayed first, with the seeds.
    local dirs=("$corpus" "$BUILD/seeds/$t")
    [[ -d "$ROOT/tests/fuzz/regressions/$t" ]] && dirs+=("$ROOT/tests/fuzz/regressions/$t")
    # yaml-cpp (a system library) has no frame pointers: ASan's fast unwinder records garbage allocation stacks
    # through it, every one new, and its stack depot grows about 1.4 KB per execution (measured; flat without
    # ASan or with no allocation stacks). The YAML targets therefore keep no allocation stacks; re-run a finding
    # with the default ASAN_OPTIONS to see them.
    local asan="$ASAN_OPTIONS"
    case "$t" in config_yaml|meta_yaml) asan="$asan:malloc_context_size=0" ;; esac
    local start=$SECONDS rc=0
    ASAN_OPTIONS="$asan" "$BUILD/bin/fuzz_$t" "${args[@]}" "${dirs[@]}" >"$log" 2>&1 || rc=$?
    echo "rc=$rc seconds=$((SECONDS - start))" >>"$log"
    return 0
}

echo "fuzz.sh: $MODE run of: $TARGETS"
running=0
for t in $TARGETS; do
    [[ -x "$BUILD/bin/fuzz_$t" ]] || { echo "fuzz.sh: no target fuzz_$t" >&2; exit 2; }
    run_target "$t" &
    running=$((running + 1))
    if [[ $running -ge $PARALLEL ]]; then
        wait -n || true
        running=$((running - 1))
    fi
done
wait

fi

# --- Summary: executions, coverage (libFuzzer cov: edges, ft: features), corpus, time.
summary="$BUILD/summary.md"
failed=0
{
    echo "| target | executions | exec/s | cov | ft | corpus (units/size) | corpus dir files | peak RSS MB | seconds | result |"
    echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    for t in $TARGETS; do
        log="$BUILD/logs/$t.log"
        [[ -f "$log" ]] || { echo "| fuzz_$t | | | | | | | | | not run |"; continue; }
        execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{print $2}' | tail -1 || true)
        rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | awk '{print $2}' | tail -1 || true)
        rss=$(grep -o 'stat::peak_rss_mb: *[0-9]*' "$log" | awk '{print $2}' | tail -1 || true)
        last=$(grep -E '^#[0-9]+' "$log" | grep 'cov:' | tail -1 || true)
        cov=$(sed -n 's/.*cov: \([0-9]*\).*/\1/p' <<<"$last")
        ft=$(sed -n 's/.*ft: \([0-9]*\).*/\1/p' <<<"$last")
        corp=$(sed -n 's/.*corp: \([0-9]*\/[0-9A-Za-z]*\).*/\1/p' <<<"$last")
        files=$(find "$BUILD/corpus/$t" -type f | wc -l)
        rc=$(sed -n 's/^rc=\([0-9]*\).*/\1/p' "$log" | tail -1)
        [[ -z "$rc" ]] && rc="running"
        secs=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "$log" | tail -1)
        [[ -z "$secs" ]] && secs=$(sed -n 's/^rc=[0-9]* seconds=\([0-9]*\)/\1/p' "$log" | tail -1)
        result=ok
        if [[ "$rc" == running ]]; then
            result="still running"
        elif [[ "$rc" != 0 ]]; then
            result="FAILED (rc $rc: $(grep -m1 -oE 'ERROR: [A-Za-z]+: [a-z-]+|ERROR: libFuzzer: [a-z-]+|fuzz invariant failed' "$log" || echo see log))"
            failed=1
        fi
        echo "| fuzz_$t | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | ${corp:-?} | $files | ${rss:-?} | ${secs:-?} | $result |"
    done
} >"$summary"
cat "$summary"
if [[ $failed -ne 0 ]]; then
    echo "fuzz.sh: a target failed; logs in $BUILD/logs, reproducing inputs in $BUILD/artifacts" >&2
    exit 1
fi
echo "fuzz.sh: all targets ran without a crash, leak, timeout or oom"
