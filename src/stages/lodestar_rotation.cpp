#include "stages/lodestar_rotation.hpp"

#include <cmath>

#include "model/pose.hpp"

namespace lodestar {

LodestarRotation lodestar_rotation(const DescriptorCorrelator& correlator, const DescriptorSpectrum& prev,
                                   const DescriptorSpectrum& curr, double rotation_period_s,
                                   const DescriptorConfig& config) {
    LodestarRotation out;
    out.estimate = correlator.correlate(prev, curr);
    const double peak_rad = out.estimate.theta_rad;
    const bool partial = !curr.refreshed.empty();
    const double dt = curr.stamp_s - prev.stamp_s;
    const double period = rotation_period_s > 0.0 ? rotation_period_s : 0.0;
    double span = mean_acquisition_span(prev.bin_times_s, curr.bin_times_s, curr.refreshed);
    const bool span_measured = std::isfinite(span) && span > 0.0;
    if (!span_measured) span = partial && period > 0.0 ? period : dt;
    out.estimate.theta_rad = yaw_change_over_interval(peak_rad, span, dt, period);
    out.estimate.valid = out.estimate.confidence >= config.min_confidence &&
                         std::abs(out.estimate.theta_rad) <= deg_to_rad(config.max_rotation_deg);
    if (!out.estimate.valid) return out;
    out.theta_L_rad = out.estimate.theta_rad;
    if (!span_measured || prev.bin_times_s.size() != curr.bin_times_s.size()) return out;
    // The mean acquisition times of the compared azimuths (the bins of mean_acquisition_span).
    double from = 0.0, to = 0.0;
    std::size_t count = 0;
    for (std::size_t t = 0; t < curr.bin_times_s.size(); ++t) {
        if (partial && (t >= curr.refreshed.size() || !curr.refreshed[t])) continue;
        if (!std::isfinite(curr.bin_times_s[t] - prev.bin_times_s[t])) continue;
        from += prev.bin_times_s[t];
        to += curr.bin_times_s[t];
        ++count;
    }
    if (count == 0) return out;
    out.mean_times_s = std::make_pair(from / static_cast<double>(count), to / static_cast<double>(count));
    if (!partial) return out;
    // Partial image: the rotation over the acquisition span itself, anchored at the mean acquisition times.
    out.theta_L_rad = yaw_change_over_interval(peak_rad, span, span, period);
    out.span_s = out.mean_times_s;
    return out;
}

}  // namespace lodestar
