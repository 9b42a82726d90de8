#pragma once
// Per-stage latency statistics with bounded memory: a log-spaced histogram (1% bins from 1 us to 1000 s),
// so the mean and the 99th percentile of a voyage of any length cost a few kilobytes.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace lodestar::graph {

class LatencyHistogram {
public:
    void add(double seconds);
    std::uint64_t count() const { return count_; }
    double mean_s() const { return count_ ? sum_s_ / static_cast<double>(count_) : 0.0; }
    double max_s() const { return max_s_; }
    /// Quantile q in [0, 1], accurate to the 1% bin width.
    double quantile_s(double q) const;
    void merge(const LatencyHistogram& other);

private:
    static constexpr double kMin = 1e-6;
    static constexpr double kGrowth = 1.01;
    static constexpr int kBins = 2084;  // log(1e9)/log(1.01)
    std::vector<std::uint64_t> bins_ = std::vector<std::uint64_t>(kBins, 0);
    std::uint64_t count_ = 0;
    double sum_s_ = 0.0;
    double max_s_ = 0.0;
};

/// The stages a frame passes, in order.
enum class Stage : int { Read, Decode, Overlap, Features, SurfacePoints, Descriptor, Registration, MapPoints, Output, Count };
constexpr int kStageCount = static_cast<int>(Stage::Count);
const char* stage_name(Stage stage);

}  // namespace lodestar::graph
