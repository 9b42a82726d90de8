#pragma once
// The evaluation report for machines (JSON) and for the terminal (a few lines).
#include <nlohmann/json.hpp>
#include <string>

#include "eval/metrics.hpp"

namespace lodestar::eval {

/// The report as JSON: association, alignment, APE (translation m, rotation deg), KITTI drift (with the segment
/// lengths used and whether they were scaled), path length, duration and final drift. NaN becomes null.
/// With `include_per_pose`, also the per-pose errors (array "per_pose").
nlohmann::json to_json(const EvaluationReport& report, bool include_per_pose = false);

/// A few lines for the terminal, e.g.
///   matched 412/412 estimate poses (100.0 %), 412/412 ground truth (100.0 %)
///   APE (se2 alignment): translation rmse 1.234 m ...
std::string format_summary(const EvaluationReport& report);

}  // namespace lodestar::eval
