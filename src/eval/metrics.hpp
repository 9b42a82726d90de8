#pragma once
// Trajectory error metrics against ground truth, in the conventions of the field so that our figures can be put
// beside published ones:
//   - absolute pose error (APE) after a least-squares rigid alignment, as `evo_ape --align` (evo, M. Grupp);
//   - KITTI relative drift over 100..800 m segments, as the KITTI odometry devkit and the CFEAR evaluation
//     (dan11003/radar_kitti_benchmark, python/kitti_odometry.py) compute it.
// Everything here is a pure function of trajectories in memory (no I/O) and is safe to call concurrently.
// Units: metres, seconds; rotational errors are reported in degrees (deg, deg/100 m) as the tools print them.
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "model/pose.hpp"

namespace lodestar::eval {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ------------------------------------------------------------------------------------------------ association

/// How a ground-truth pose is found for an estimate stamp.
enum class AssociationMode {
    Nearest,      ///< the ground-truth pose with the nearest stamp, within `max_time_difference_s` (evo's way)
    Interpolate,  ///< linear interpolation between the two ground-truth neighbours that bracket the stamp
};

struct AssociationOptions {
    AssociationMode mode = AssociationMode::Nearest;
    /// Nearest: |t_estimate - t_ground_truth| must not exceed this. evo's `--t_max_diff` defaults to 0.01 s; radar
    /// stamps (scan start vs. mid-scan) jitter more, hence 0.02 s.
    double max_time_difference_s = 0.02;
    /// Interpolate: the bracketing ground-truth neighbours may be at most this far apart in time. x, y are
    /// interpolated linearly, yaw along the shorter arc. A stamp that is not bracketed (before the first or after
    /// the last ground-truth pose) or whose neighbours are further apart falls back to the nearest rule above.
    double max_interpolation_gap_s = 0.5;
    /// Below this fraction of matched poses the association is flagged as low coverage.
    double min_coverage = 0.95;
};

/// What the association matched and how much of each trajectory that covers.
struct AssociationStats {
    std::size_t estimate_poses = 0;
    std::size_t ground_truth_poses = 0;
    std::size_t matched = 0;
    std::size_t interpolated = 0;       ///< matched pairs whose ground truth was interpolated
    double coverage_of_estimate = 0.0;  ///< matched / estimate poses
    double coverage_of_ground_truth =
        0.0;  ///< distinct ground-truth poses used (nearest neighbour) / ground-truth poses
    double coverage_of_ground_truth_span = 0.0;  ///< time span of the matched poses / time span of the ground truth
    /// Set when coverage_of_estimate or coverage_of_ground_truth_span is below `min_coverage`, or when the ground
    /// truth is not denser than the estimate and coverage_of_ground_truth is below it. (A ground truth sampled
    /// faster than the estimate, e.g. 100 Hz GNSS beside 4 Hz radar, cannot be covered pose for pose.)
    bool low_coverage = false;
};

/// Pairs of poses at the same time: `estimate[i]` and `ground_truth[i]` belong together.
struct Association {
    Trajectory estimate;                      ///< the matched estimate poses, in time order
    Trajectory ground_truth;                  ///< ground truth for each (stamp = the estimate's stamp)
    std::vector<std::size_t> estimate_index;  ///< index of each pair in the original estimate
    AssociationStats stats;
};

/// Checks that a trajectory has finite values and strictly increasing stamps. Throws std::invalid_argument naming
/// `what` ("estimate", "ground truth") and the offending pose.
void check_trajectory(const Trajectory& trajectory, const std::string& what);

/// Associates each estimate pose with ground truth by time stamp (see AssociationOptions).
/// Throws std::invalid_argument on malformed trajectories (check_trajectory).
Association associate(const Trajectory& estimate, const Trajectory& ground_truth,
                      const AssociationOptions& options = {});

// ------------------------------------------------------------------------------------------------ alignment

enum class AlignmentMode {
    None,       ///< compare in the frames as given
    FirstPose,  ///< move the estimate so that its first pose equals the first ground-truth pose (evo --align_origin)
    RigidSE2,   ///< least-squares rigid fit of the positions, no scale (evo --align, Umeyama 1991 with c = 1)
};

/// Least-squares planar rigid transform T_gt_est minimising sum_i |p_gt_i - T_gt_est * p_est_i|^2 over the matched
/// positions (Umeyama / Kabsch in 2-D: the rotation is atan2 of the summed cross and dot products of the centred
/// points). Needs at least two pairs; with all estimate positions coincident the rotation is 0.
Pose2 fit_rigid_se2(const Trajectory& estimate, const Trajectory& ground_truth);

/// T_gt_est for the mode: identity, gt_0 * est_0^-1, or fit_rigid_se2. Pairs as from `associate`.
Pose2 alignment_transform(AlignmentMode mode, const Trajectory& estimate, const Trajectory& ground_truth);

/// Every pose left-multiplied: T_gt_world_body = T_gt_est * T_est_world_body.
Trajectory transform_trajectory(const Pose2& T_gt_est, const Trajectory& trajectory);

// ------------------------------------------------------------------------------------------------ APE

/// Summary statistics as evo prints them (std is the population standard deviation, numpy's default).
struct ErrorStatistics {
    std::size_t count = 0;
    double rmse = kNaN;
    double mean = kNaN;
    double median = kNaN;
    double std = kNaN;
    double min = kNaN;
    double max = kNaN;
};

ErrorStatistics error_statistics(std::vector<double> values);

/// Per-pair absolute errors: |t_gt - t_est| (metres) and the angle of R_gt^-1 R_est in [0, 180] degrees (evo APE
/// "translation_part" and "rotation_angle_deg"). The estimate is expected to be aligned already.
struct AbsoluteErrors {
    std::vector<double> translation_m;
    std::vector<double> rotation_deg;
};

AbsoluteErrors absolute_errors(const Trajectory& estimate, const Trajectory& ground_truth);

// ------------------------------------------------------------------------------------------------ KITTI drift

struct DriftOptions {
    /// Segment lengths along the ground-truth path (KITTI devkit: 100, 200, ..., 800 m).
    std::vector<double> segment_lengths_m = {100, 200, 300, 400, 500, 600, 700, 800};
    /// Start a segment at every step-th frame (KITTI devkit and CFEAR: 10).
    std::size_t step_frames = 10;
    /// When the ground-truth path is not longer than the shortest segment, scale all lengths by
    /// path / (1.25 * longest) so that the longest is 80 % of the path (100..800 m becomes 10 %..80 %, as if the
    /// sequence were 1000 m long). Off: such a sequence gives no drift figure.
    bool scale_short_paths = true;
};

/// The drift of all segments of one length.
struct SegmentLengthDrift {
    double length_m = 0.0;
    std::size_t segments = 0;
    double translation_percent = kNaN;
    double rotation_deg_per_100m = kNaN;
};

/// KITTI relative drift: for each segment from frame a to the first frame b whose ground-truth path distance exceeds
/// dist(a) + L, E = (T_est_a^-1 T_est_b)^-1 (T_gt_a^-1 T_gt_b); translational error |t(E)| / L and rotational
/// error angle(E) / L, averaged over all segments of all lengths (kitti_odometry.py compute_overall_err).
struct DriftResult {
    std::vector<double> segment_lengths_m;  ///< lengths actually used (scaled when scaled_segments)
    bool scaled_segments = false;           ///< the path was too short for the configured lengths; see note
    std::string note;                       ///< explains the scaling, or why there is no figure
    std::size_t segments = 0;
    double translation_percent = kNaN;    ///< mean of |t(E)| / L, in percent
    double rotation_deg_per_100m = kNaN;  ///< mean of angle(E) / L, in degrees per 100 m
    std::vector<SegmentLengthDrift> per_length;
};

/// Drift of associated pairs (alignment does not matter: the relative poses are invariant to it).
DriftResult kitti_drift(const Trajectory& estimate, const Trajectory& ground_truth, const DriftOptions& options = {});

// ------------------------------------------------------------------------------------------------ path

/// Cumulative path length at each pose (KITTI trajectoryDistances): 0 at the first pose.
std::vector<double> path_distances(const Trajectory& trajectory);

/// Total length of the polyline through the positions, metres.
double path_length(const Trajectory& trajectory);

// ------------------------------------------------------------------------------------------------ report

struct EvaluationOptions {
    AssociationOptions association;
    AlignmentMode alignment = AlignmentMode::RigidSE2;
    DriftOptions drift;
};

/// The errors at one matched pose, for plots (error vs. distance travelled).
struct PoseError {
    std::size_t estimate_index = 0;
    double stamp_s = 0.0;
    double distance_m = 0.0;  ///< ground-truth path distance from the first matched pose
    double translation_m = 0.0;
    double rotation_deg = 0.0;
};

struct EvaluationReport {
    AssociationOptions association_options;
    AssociationStats association;
    AlignmentMode alignment = AlignmentMode::RigidSE2;
    Pose2 T_gt_est;  ///< the alignment applied to the estimate before the APE

    ErrorStatistics ape_translation_m;
    ErrorStatistics ape_rotation_deg;
    DriftResult drift;

    double ground_truth_path_length_m = 0.0;  ///< over the matched poses
    double estimate_path_length_m = 0.0;      ///< over the matched poses
    double duration_s = 0.0;                  ///< time span of the matched poses
    /// End-point error with the estimate started at the first ground-truth pose (FirstPose alignment, whatever
    /// `alignment` is): how far a navigator starting from a known position would be off at the end.
    double final_position_error_m = kNaN;
    double final_position_drift_percent = kNaN;  ///< final_position_error_m / ground-truth path length * 100

    std::vector<PoseError> per_pose;
};

/// Associates, aligns and measures. Throws std::invalid_argument on malformed trajectories, when nothing matches
/// (the message gives both stamp ranges), or when RigidSE2 has fewer than two pairs.
EvaluationReport evaluate(const Trajectory& estimate, const Trajectory& ground_truth,
                          const EvaluationOptions& options = {});

/// The translational error of each estimate pose (NaN where unmatched), e.g. to colour a plot of the estimate.
std::vector<double> translation_error_by_estimate_pose(const EvaluationReport& report, std::size_t estimate_size);

const char* to_string(AlignmentMode mode);
const char* to_string(AssociationMode mode);
/// "none", "first-pose" (also "origin"), "se2" (also "rigid"); throws std::invalid_argument otherwise.
AlignmentMode parse_alignment_mode(const std::string& text);
/// "nearest", "interpolate"; throws std::invalid_argument otherwise.
AssociationMode parse_association_mode(const std::string& text);

}  // namespace lodestar::eval
