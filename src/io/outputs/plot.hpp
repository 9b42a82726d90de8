#pragma once
// Trajectory and error plots as PNG, drawn with OpenCV: white background, antialiased lines, equal axis scaling,
// a scale bar with a round length, start and end marks, legend and title. The layout is made for about 1200 x 900;
// smaller plots are drawn at that size and shrunk. Files are written atomically (a temporary name beside the target,
// then a rename), so a reader never sees half a PNG.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "model/pose.hpp"

namespace lodestar::io {

struct PlotOptions {
    int width_px = 1200;
    int height_px = 900;
    std::string title = "Trajectory";
    std::string subtitle;  ///< optional second line under the title, e.g. the APE and drift figures
    std::string estimate_label = "estimate";
    std::string ground_truth_label = "ground truth";
    /// Applied to the estimate (and to the map points) before drawing, e.g. the alignment T_gt_est from
    /// eval::evaluate, so that the aligned estimate is drawn over the ground truth. Identity by default.
    Pose2 T_gt_est;
    /// Translational error of each estimate pose in metres (NaN where unknown), as many as estimate poses, e.g. from
    /// eval::translation_error_by_estimate_pose. Non-empty: the estimate path is coloured by it (with a colour bar)
    /// and, when `error_panel`, a panel of error vs. distance travelled is drawn under the map.
    std::vector<double> estimate_error_m;
    bool error_panel = true;
    /// Map points in the estimate's world frame, drawn faintly underneath (e.g. the coastline). Points far outside
    /// the trajectories' extent are clipped, they do not change the scale.
    std::vector<Eigen::Vector2d> map_points_world;
    /// Loop closure (docs/loop-closure.md): the optimised trajectory, drawn with the estimate (the odometry) when
    /// non-empty, aligned by `T_gt_optimised`; the accepted loops as lines between the two keyframes' optimised
    /// positions (the optimised trajectory's world frame).
    Trajectory optimised;
    std::string optimised_label = "optimised (loop closure)";
    Pose2 T_gt_optimised;
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> loops_world;
};

/// Writes the trajectory plot to `png`. Throws io::InputError when the estimate is empty, a ground truth is given
/// but empty, a pose is not finite, `estimate_error_m` has the wrong size or the image size is below 400 x 300;
/// io::OutputError (a std::runtime_error) when the file cannot be written.
void write_trajectory_plot(const std::filesystem::path& png, const Trajectory& estimate, const Trajectory* ground_truth,
                           const PlotOptions& options = {});

struct ErrorPlotOptions {
    int width_px = 1200;
    int height_px = 600;
    std::string title = "Error along the path";
    std::string x_label = "distance travelled [m]";
};

/// Writes translational error (and, when `rotation_error_deg` is not empty, rotational error in a second panel)
/// against distance travelled. The vectors have one entry per pose; NaN entries leave a gap. Throws io::InputError
/// on empty or mismatched input, io::OutputError (a std::runtime_error) when the file cannot be written.
void write_error_plot(const std::filesystem::path& png, const std::vector<double>& distance_m,
                      const std::vector<double>& translation_error_m, const std::vector<double>& rotation_error_deg,
                      const ErrorPlotOptions& options = {});

}  // namespace lodestar::io
