#pragma once
// Whether a run's estimate deserves trust, judged from the run itself (no ground truth needed): a run in which
// most frames failed registration, or whose estimate never moved although its frames had features, must never
// pass silently (a wrong preset gives exactly that: every frame "only 0 surface points", a pose at the origin,
// exit 0).
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lodestar::eval {

/// What the run's frames said, gathered frame by frame.
struct RunHealthInput {
    std::uint64_t frames = 0;         ///< frames that reached the output (one pose each)
    std::uint64_t failed_frames = 0;  ///< of those, frames whose pose is the motion model's (status failed)
    /// Why frames failed: reason key (failure_reason_key) -> count; sums to failed_frames.
    std::map<std::string, std::uint64_t> failure_reasons;
    std::uint64_t frames_with_features = 0;  ///< frames with at least one feature point
    double path_length_m = 0.0;              ///< length of the estimated trajectory
    double max_excursion_m = 0.0;            ///< largest distance of an estimated pose from the first
    double resolution_m = 0.0;               ///< metres per pixel of the input (the scale of "did not move")
};

struct RunHealth {
    bool degraded = false;            ///< the estimate is not to be trusted as it is
    bool most_frames_failed = false;  ///< more than `kMaxFailedFraction` of the frames failed (exit status 5)
    bool never_moved = false;         ///< the estimate stayed within a pixel of the origin although frames had features
    double failed_fraction = 0.0;
    std::string main_reason;           ///< the most frequent failure reason; empty when none failed
    std::uint64_t main_reason_frames = 0;
    std::vector<std::string> warnings;  ///< one line each, for standard error
};

/// Fraction of failed frames above which a run is degraded and `lodestar run` exits with status 5.
constexpr double kMaxFailedFraction = 0.5;
/// Fraction of failed frames above which a run is flagged degraded (a warning, exit status unchanged).
constexpr double kDegradedFailedFraction = 0.25;

/// The counting key of a failure message: numbers folded to 'N', so "only 3 surface points" and "only 0 surface
/// points" count together ("registration: only N surface points").
std::string failure_reason_key(const std::string& message);

/// Judges a run (see RunHealth). A run with fewer than 3 frames is never judged degraded.
RunHealth assess_run_health(const RunHealthInput& input);

nlohmann::json to_json(const RunHealth& health);

}  // namespace lodestar::eval
