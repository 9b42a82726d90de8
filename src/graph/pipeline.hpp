#pragma once
// The oneTBB flow graph that streams radar frames through the stages of src/stages:
//
//   source -> limiter (frames in flight) -> decode (parallel) -> sequencer -> overlap elimination (ordered)
//     -> { features + surface points (parallel) , LodeStar descriptor + FFT (parallel) } -> join -> sequencer
//     -> correlation + registration (the only serial algorithm; it de-skews the surface points)
//     -> map points and place descriptor of a place keyframe (parallel) -> sequencer -> output sink (ordered)
//     -> limiter release
//   output sink -> loop closure (serial, place keyframes only, in sequence order; nothing waits for it)
//
// A frame that fails anywhere still travels as a placeholder carrying its sequence number and the reason,
// so the sequencers never stall, and it is reported. The trajectory is identical for any thread count.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "graph/stage_timing.hpp"
#include "io/frame_source.hpp"
#include "model/config.hpp"
#include "stages/loop_closure.hpp"
#include "stages/odometry.hpp"
#include "stages/place_database.hpp"

namespace lodestar::graph {

/// The LodeStar rotation between the previous and this frame (Eq. 2), as computed.
struct LodestarReport {
    double theta_rad = 0.0;
    double confidence = 0.0;
    bool valid = false;
};

/// What the pipeline hands the sink for every frame, in sequence order.
struct FrameOutcome {
    std::uint64_t seq = 0;
    std::uint64_t source_index = 0;
    double stamp_s = 0.0;
    std::string origin;
    bool processed = false;    ///< false: skipped, `skip_reason` says why (the pose is the motion model's)
    std::string skip_reason;   ///< one line naming the frame and the problem
    std::string skip_category; ///< short key for counting (e.g. "decode", "registration")
    int stale_sectors = 0;
    std::optional<double> heading_rad;  ///< the frame's heading from the source (Navico), not used by the odometry
    std::optional<LodestarReport> lodestar;  ///< theta_L and its confidence, when computed
    OdometryOutput odometry;
    std::array<double, kStageCount> stage_seconds{};
    double latency_s = 0.0;  ///< admission to output
    /// Set on a place keyframe when loop closure is on (Config::loop_closure): what the loop closure keeps of it.
    /// The sink hands it to the loop-closure node after `on_frame`.
    std::shared_ptr<PlaceKeyframe> place_keyframe;
    double place_seconds = 0.0;  ///< place descriptor and keyframe, wall clock (0 when not a place keyframe)
};

/// The loop closure of a run (Config::loop_closure.enabled), finished after the last frame: the keyframes with
/// their odometry and optimised poses, every candidate with its decision, the counts.
struct LoopClosureRun {
    std::unique_ptr<LoopClosure> loop_closure;  ///< empty until the first place keyframe
    std::uint64_t place_keyframes = 0;          ///< handed to the loop closure
    std::uint64_t place_keyframes_skipped = 0;  ///< not kept: open sea (LoopClosureConfig::min_return_fraction)
    double place_seconds = 0.0;                 ///< place descriptors, summed over keyframes (parallel part)
    std::string error;                          ///< non-empty when the loop closure failed (then it stopped)
};

/// Counters and timing of one run.
struct PipelineStats {
    std::uint64_t frames_received = 0;  ///< frames the source handed over (each given a pipeline seq)
    std::uint64_t frames_read = 0;      ///< frames that reached the output sink (= processed + skipped)
    std::uint64_t frames_processed = 0;
    std::map<std::string, std::uint64_t> skipped;  ///< category -> count
    std::uint64_t frames_skipped = 0;
    double wall_time_s = 0.0;
    int threads = 0;
    int max_frames_in_flight = 0;
    int peak_frames_in_flight = 0;
    std::array<LatencyHistogram, kStageCount> stage_latency;
    LatencyHistogram frame_latency;
    Config effective_config;  ///< resolved against the first frame's metadata
    bool config_resolved = false;
    /// Loop closure of the run; null when it was off.
    std::shared_ptr<LoopClosureRun> loop_closure;
};

/// A fatal source error (e.g. a malformed timestamp file part way through); carries the statistics of the
/// frames before it, which were all processed.
struct PipelineSourceError : io::InputError {
    PipelineStats stats;
    PipelineSourceError(const std::string& message, PipelineStats s) : io::InputError(message), stats(std::move(s)) {}
};

struct PipelineControl {
    /// Set from a signal handler or another thread: the source stops, frames in flight finish.
    std::atomic<bool>* stop_requested = nullptr;
    /// Called in order for every frame (serially, from a worker thread).
    std::function<void(const FrameOutcome&)> on_frame;
};

/// Runs the whole source through the graph with `config.pipeline.threads` workers in a task arena.
/// Fatal source errors (io::InputError) propagate after the frames in flight are finished.
PipelineStats run_pipeline(io::FrameSource& source, const Config& config, const PipelineControl& control);

}  // namespace lodestar::graph
