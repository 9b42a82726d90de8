#pragma once
// One `lodestar run`: open the input, stream it through the pipeline, write the outputs, and evaluate against
// the ground truth where the input has one.
#include <atomic>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "eval/metrics.hpp"
#include "graph/pipeline.hpp"
#include "io/open_source.hpp"

namespace lodestar::graph {

struct RunRequest {
    std::string input;  ///< sequence directory, Oxford directory, capture file or stream URI
    std::filesystem::path output_dir;
    Config config;
    io::SourceOptions source_options;
    std::optional<std::filesystem::path> ground_truth;  ///< overrides the one found beside the input
    std::atomic<bool>* stop_requested = nullptr;
    bool progress = true;  ///< progress on standard error
};

struct RunReport {
    PipelineStats stats;
    io::SourceCounters source_counters;
    std::optional<eval::EvaluationReport> evaluation;
    nlohmann::json summary;
    std::uint64_t poses_written = 0;
    std::string fatal_error;  ///< non-empty when the input failed part way (the outputs hold what came before)
};

/// Ground truth beside an input: SEQ/groundtruth.tum, or Oxford's radar_odometry.csv (chained).
std::optional<Trajectory> find_ground_truth(const std::string& input);

/// Runs the job. Throws io::InputError before any work on a bad input or output directory.
RunReport run_job(const RunRequest& request);

}  // namespace lodestar::graph
