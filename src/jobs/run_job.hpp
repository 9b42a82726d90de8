#pragma once
// One `lodestar run`: open the input, stream it through the pipeline, write the outputs, and evaluate against
// the ground truth where the input has one.
//
// Frame accounting (summary.json "frames"): every frame the source produced is counted exactly once:
//   read = processed + skipped + dropped
//   read      = delivered + dropped: what the source produced
//   delivered = frames the source handed to the pipeline (each given a seq; one pose and one frames.csv row each)
//   processed = delivered frames that went through every stage
//   skipped   = delivered frames that failed somewhere (bad file, undecodable PNG, failed registration ...):
//               they keep the motion model's pose; `skipped_by_reason` says why
//   dropped   = frames the source assembled or began but never handed over (incomplete or timed-out
//               revolutions, frames cut off by a stop request); `dropped_by_reason` says why
// The identity is checked against counts kept independently by the source and by the pipeline's sink
// (FrameAccounting::mismatches); a run that does not reconcile is an error (exit status 4).
#include <atomic>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "eval/metrics.hpp"
#include "eval/run_health.hpp"
#include "graph/pipeline.hpp"
#include "io/open_source.hpp"

namespace lodestar::graph {

struct RunRequest {
    std::string input;  ///< sequence directory, Oxford directory, capture file or stream URI
    std::filesystem::path output_dir;
    Config config;
    io::SourceOptions source_options;
    std::optional<std::filesystem::path> ground_truth;  ///< overrides the one found beside the input
    /// Set (e.g. from a signal handler) to stop: the source stops at the next frame boundary, frames in flight
    /// finish, the outputs are written. Watched every 20 ms, also while a stream is silent.
    std::atomic<bool>* stop_requested = nullptr;
    const std::atomic<int>* stop_signal = nullptr;  ///< the signal that set stop_requested (for summary.json)
    bool progress = true;  ///< progress on standard error
    /// Why `config.preset` was chosen, for summary.json (e.g. "input kind: oxford"); empty: given by the user.
    std::string preset_reason;
};

/// Every frame of a run accounted for (see the top of this file).
struct FrameAccounting {
    std::uint64_t read = 0;
    std::uint64_t delivered = 0;
    std::uint64_t processed = 0;
    std::uint64_t skipped = 0;
    std::uint64_t dropped = 0;
    std::map<std::string, std::uint64_t> skipped_by_reason;  ///< sums to `skipped`
    std::map<std::string, std::uint64_t> dropped_by_reason;  ///< sums to `dropped`
    bool reconciled = false;
    std::vector<std::string> mismatches;  ///< why not reconciled, one line each (empty when reconciled)
};

/// Merges the pipeline's and the source's counts. `sink_skip_reasons` are the reasons of the frames the sink saw
/// skipped by a pipeline stage (category "source" left out: those reasons come from the source's own counts).
/// Checks: the source's delivered count equals the frames the pipeline received, every received frame reached the
/// sink as processed or skipped, the sink's "source" skips equal the source's skipped frames, and the reason maps
/// sum to their totals.
FrameAccounting account_frames(const PipelineStats& stats, const io::SourceCounters& source,
                               const std::map<std::string, std::uint64_t>& sink_skip_reasons);

/// The counting key of a frame the pipeline skipped: its category, refined for decoding failures
/// ("decode: unreadable image", "decode: wrong image size", ...).
std::string skip_reason_key(const FrameOutcome& outcome);

nlohmann::json to_json(const FrameAccounting& accounting);

struct RunReport {
    PipelineStats stats;
    io::SourceCounters source_counters;
    FrameAccounting accounting;
    std::optional<eval::EvaluationReport> evaluation;
    /// Loop closure on: the odometry corrected by the pose graph, one pose per frame (trajectory.optimized.tum),
    /// and its evaluation against the ground truth where there is one.
    Trajectory optimised;
    std::optional<eval::EvaluationReport> evaluation_optimised;
    nlohmann::json summary;
    std::uint64_t poses_written = 0;
    std::uint64_t frames_csv_rows = 0;  ///< data rows in frames.csv (the header not counted)
    bool interrupted = false;           ///< a stop was requested (signal) before the input ended
    std::string fatal_error;  ///< non-empty when the input failed part way (the outputs hold what came before)
    std::vector<std::string> output_errors;  ///< files that could not be written (e.g. disk full), one line each
    eval::RunHealth health;  ///< degraded runs (most frames failed, an estimate that never moved): summary "health"
};

/// Ground truth beside an input: SEQ/groundtruth.tum, Oxford's radar_odometry.csv (chained), a Pohang directory's
/// navigation files or a MOANA sequence's GNSS file (in the local metric frame, as `options` say).
std::optional<Trajectory> find_ground_truth(const std::string& input, const io::SourceOptions& options = {});

/// Runs the job. Throws io::InputError before any work on a bad input or output directory. Failures during the
/// run (input broken part way, outputs that cannot be written, accounting that does not reconcile) are reported
/// in the RunReport, after every output that could be written was.
RunReport run_job(const RunRequest& request);

}  // namespace lodestar::graph
