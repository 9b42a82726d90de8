#pragma once
// Renders a simulated voyage into the sequence format, frames rendered in parallel and written in order.
#include <filesystem>

#include "sim/simulator.hpp"

namespace lodestar::graph {

struct SimulateReport {
    int frames = 0;
    double path_length_m = 0.0;
    double wall_time_s = 0.0;
};

/// Writes SEQ (radar/images, timestamp.txt, meta.yaml, azimuth times, groundtruth.tum) with `threads` workers
/// (0 = all cores). The output is identical for any thread count.
SimulateReport simulate_to_sequence(const sim::ScenarioOptions& options, const std::filesystem::path& sequence_dir,
                                    int threads, bool overwrite, bool progress);

}  // namespace lodestar::graph
