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

/// Writes the voyage as Navico spoke packets into the pcap `path` (io::NavicoPolarWriter) and its ground truth,
/// sampled every 10 ms of the voyage (the frames lodestar assembles from the packets have their own stamps), to
/// `path` with the extension .tum. Rendering is serial (spokes must be written in time order).
SimulateReport simulate_to_navico_pcap(const sim::ScenarioOptions& options, const std::filesystem::path& path,
                                       bool overwrite, bool progress);

}  // namespace lodestar::graph
