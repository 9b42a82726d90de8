#include "stages/sweep_timing.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <vector>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace lodestar {

AzimuthTimes derive_azimuth_times(int bins, double stamp_s, double rotation_period_s, double antenna_azimuth_rad) {
    if (bins <= 0) throw std::invalid_argument(fmt::format("derive_azimuth_times: {} bins", bins));
    if (!(rotation_period_s > 0.0) || !std::isfinite(rotation_period_s))
        throw std::invalid_argument(fmt::format("derive_azimuth_times: rotation period {} s", rotation_period_s));
    const double two_pi = 2.0 * std::numbers::pi;
    AzimuthTimes times;
    times.derived = true;
    times.time_s.resize(static_cast<std::size_t>(bins));
    for (int b = 0; b < bins; ++b) {
        const double centre = two_pi * (b + 0.5) / bins;
        double behind = std::fmod(centre - antenna_azimuth_rad, two_pi);  // swept this long ago, in angle
        if (behind < 0.0) behind += two_pi;
        times.time_s[static_cast<std::size_t>(b)] = stamp_s - rotation_period_s * behind / two_pi;
    }
    return times;
}

std::optional<double> refreshed_fraction_from_evidence(const StaleSectors& stale) {
    if (stale.changed.size() != stale.stale.size()) return std::nullopt;
    int changed = 0, judged = 0;
    for (std::size_t i = 0; i < stale.stale.size(); ++i) {
        if (stale.changed[i]) ++changed;
        if (stale.changed[i] || stale.stale[i]) ++judged;
    }
    if (judged == 0) return std::nullopt;
    return static_cast<double>(changed) / judged;
}

std::optional<double> antenna_azimuth_from_refresh(const StaleSectors& stale, double refreshed_fraction) {
    const int n = stale.sectors();
    if (n == 0 || stale.changed.size() != stale.stale.size() || !(refreshed_fraction > 0.0 && refreshed_fraction < 1.0))
        return std::nullopt;
    if (stale.count() == 0) return std::nullopt;
    std::vector<int> evidence(static_cast<std::size_t>(n), 0);
    bool any_change = false;
    for (int i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        evidence[k] = stale.changed[k] ? 1 : (stale.stale[k] ? -1 : 0);
        any_change = any_change || stale.changed[k];
    }
    if (!any_change) return std::nullopt;
    const int length = std::clamp(static_cast<int>(std::lround(refreshed_fraction * n)), 1, n - 1);
    // Window [s, s + length) counter-clockwise; a running sum over the circle. Ties: the first best start, so the
    // result depends on the evidence alone.
    int score = 0;
    for (int j = 0; j < length; ++j) score += evidence[static_cast<std::size_t>(j)];
    int best = score, best_start = 0;
    for (int s = 1; s < n; ++s) {
        score += evidence[static_cast<std::size_t>((s + length - 1) % n)] - evidence[static_cast<std::size_t>(s - 1)];
        if (score > best) {
            best = score;
            best_start = s;
        }
    }
    // Among equally good starts the arc may slide over sectors without evidence; centre it on the run of best
    // starts that contains the first one, so that the error is at most half that run.
    int run_end = best_start;
    {
        int s_score = best;
        for (int step = 1; step < n; ++step) {
            const int s = (best_start + step) % n;
            s_score += evidence[static_cast<std::size_t>((s + length - 1) % n)] -
                       evidence[static_cast<std::size_t>((s - 1 + n) % n)];
            if (s_score != best) break;
            run_end = best_start + step;
        }
    }
    const double start = 0.5 * (best_start + run_end);
    return 2.0 * std::numbers::pi * std::fmod(start, n) / n;
}

std::optional<double> rotation_period_from_interval(double dt_s, double refreshed_fraction) {
    if (!(dt_s > 0.0) || !(refreshed_fraction > 0.0) || !std::isfinite(dt_s)) return std::nullopt;
    return dt_s / std::min(refreshed_fraction, 1.0);
}

void RotationPeriodEstimator::add(double dt_s, double refreshed_fraction) {
    const std::optional<double> p = rotation_period_from_interval(dt_s, refreshed_fraction);
    if (!p) return;
    estimates_.push_back(*p);
    if (estimates_.size() > window_) estimates_.pop_front();
}

std::optional<double> RotationPeriodEstimator::period_s() const {
    if (estimates_.empty()) return std::nullopt;
    std::vector<double> sorted(estimates_.begin(), estimates_.end());
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    return sorted[sorted.size() / 2];
}

}  // namespace lodestar
