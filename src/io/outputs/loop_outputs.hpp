#pragma once
// The loop-closure outputs of `lodestar run` (docs/loop-closure.md), beside those of run_outputs.hpp:
//   trajectory.optimized.tum, trajectory.optimized.kitti (+ trajectory.optimized.times.txt)
//                      one pose per input frame, the odometry corrected by the pose graph
//   loops.csv          every loop-closure candidate: frame pair, relative pose, scores, decision and reason
//   map.optimized.pcd  the place keyframes' surface points at their optimised poses
// Each file is written atomically (a reader never sees a torn file).
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "model/pose.hpp"
#include "stages/loop_closure.hpp"

namespace lodestar::io {

/// loops.csv: a header and one row per candidate, in the order verified. Throws OutputError naming the file.
void write_loops_csv(const std::filesystem::path& path, const std::vector<LoopCandidateRecord>& candidates);
/// The CSV text of write_loops_csv.
std::string loops_csv(const std::vector<LoopCandidateRecord>& candidates);

/// map.optimized.pcd: the points (x, y, z = 0, intensity 1), binary PCD. Throws OutputError naming the file.
void write_points_pcd(const std::filesystem::path& path, const std::vector<Eigen::Vector2d>& points_world);

}  // namespace lodestar::io
