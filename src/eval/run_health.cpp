#include "eval/run_health.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

namespace lodestar::eval {

std::string failure_reason_key(const std::string& message) {
    std::string key;
    key.reserve(message.size());
    bool in_number = false;
    for (std::size_t i = 0; i < message.size(); ++i) {
        const char c = message[i];
        const bool digit = std::isdigit(static_cast<unsigned char>(c)) != 0;
        // A decimal point inside a number belongs to it ("36.4 m/s").
        const bool point_in_number = in_number && c == '.' && i + 1 < message.size() &&
                                     std::isdigit(static_cast<unsigned char>(message[i + 1])) != 0;
        if (digit || point_in_number) {
            if (!in_number) key += 'N';
            in_number = true;
            continue;
        }
        in_number = false;
        key += c;
    }
    return key.empty() ? std::string("unknown") : key;
}

RunHealth assess_run_health(const RunHealthInput& in) {
    RunHealth h;
    if (in.frames == 0) return h;
    h.failed_fraction = static_cast<double>(in.failed_frames) / static_cast<double>(in.frames);
    for (const auto& [reason, n] : in.failure_reasons)
        if (n > h.main_reason_frames) {
            h.main_reason = reason;
            h.main_reason_frames = n;
        }
    if (in.frames < 3) return h;
    if (h.failed_fraction > kDegradedFailedFraction) {
        h.degraded = true;
        h.most_frames_failed = h.failed_fraction > kMaxFailedFraction;
        h.warnings.push_back(fmt::format(
            "{} of {} frames ({:.0f} %) failed registration and took the motion model's pose; main reason: {} "
            "({} frames){}",
            in.failed_frames, in.frames, 100.0 * h.failed_fraction, h.main_reason.empty() ? "?" : h.main_reason,
            h.main_reason_frames,
            h.most_frames_failed ? "; the trajectory is not an estimate (is the preset right for this radar?)" : ""));
    }
    // One pixel, or a metre where the resolution is unknown: a moored vessel stays within it, a moving one does not.
    const double still_m = in.resolution_m > 0.0 ? in.resolution_m : 1.0;
    if (in.frames_with_features > 0 && in.max_excursion_m <= still_m && in.path_length_m <= 2.0 * still_m) {
        h.never_moved = true;
        // A moored vessel gives this too; a wrong configuration as well (every frame failing keeps the origin).
        if (in.failed_frames > 0 && h.failed_fraction > kDegradedFailedFraction) h.degraded = true;
        h.warnings.push_back(fmt::format(
            "the estimate never moved ({:.2f} m of path, at most {:.2f} m from the start over {} frames) although "
            "{} frames had features: right for a moored vessel, otherwise the registration is stuck",
            in.path_length_m, in.max_excursion_m, in.frames, in.frames_with_features));
    }
    return h;
}

nlohmann::json to_json(const RunHealth& h) {
    return {{"degraded", h.degraded},
            {"most_frames_failed", h.most_frames_failed},
            {"never_moved", h.never_moved},
            {"failed_fraction", h.failed_fraction},
            {"main_failure_reason", h.main_reason.empty() ? nlohmann::json() : nlohmann::json(h.main_reason)},
            {"main_failure_reason_frames", h.main_reason_frames},
            {"warnings", h.warnings}};
}

}  // namespace lodestar::eval
