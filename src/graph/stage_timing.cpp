#include "graph/stage_timing.hpp"

#include <algorithm>

namespace lodestar::graph {

void LatencyHistogram::add(double seconds) {
    const double s = std::max(seconds, 0.0);
    int bin = s <= kMin ? 0 : static_cast<int>(std::log(s / kMin) / std::log(kGrowth));
    bin = std::clamp(bin, 0, kBins - 1);
    ++bins_[bin];
    ++count_;
    sum_s_ += s;
    max_s_ = std::max(max_s_, s);
}

double LatencyHistogram::quantile_s(double q) const {
    if (count_ == 0) return 0.0;
    const auto target = static_cast<std::uint64_t>(std::ceil(std::clamp(q, 0.0, 1.0) * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (int i = 0; i < kBins; ++i) {
        seen += bins_[i];
        if (seen >= std::max<std::uint64_t>(target, 1)) {
            // Upper edge of the bin, but never above the largest value seen.
            return std::min(kMin * std::pow(kGrowth, i + 1), max_s_);
        }
    }
    return max_s_;
}

void LatencyHistogram::merge(const LatencyHistogram& other) {
    for (int i = 0; i < kBins; ++i) bins_[i] += other.bins_[i];
    count_ += other.count_;
    sum_s_ += other.sum_s_;
    max_s_ = std::max(max_s_, other.max_s_);
}

const char* stage_name(Stage stage) {
    switch (stage) {
        case Stage::Read: return "read";
        case Stage::Decode: return "decode";
        case Stage::Overlap: return "overlap";
        case Stage::Features: return "features";
        case Stage::SurfacePoints: return "surface_points";
        case Stage::Descriptor: return "descriptor";
        case Stage::Registration: return "registration";
        case Stage::MapPoints: return "map_points";
        case Stage::Output: return "output";
        case Stage::Count: break;
    }
    return "?";
}

}  // namespace lodestar::graph
