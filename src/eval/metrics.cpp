#include "eval/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace lodestar::eval {
namespace {

std::string format_seconds(double t) {
    std::ostringstream out;
    out.setf(std::ios::fixed);
    out.precision(3);
    out << t << " s";
    return out.str();
}

bool is_finite(const StampedPose& p) {
    return std::isfinite(p.stamp_s) && std::isfinite(p.pose.x) && std::isfinite(p.pose.y) && std::isfinite(p.pose.yaw);
}

/// Ground truth at stamp t between two neighbours a (before) and b (after): positions linear, yaw on the shorter arc.
Pose2 interpolate(const StampedPose& a, const StampedPose& b, double t) {
    const double alpha = (t - a.stamp_s) / (b.stamp_s - a.stamp_s);
    return {a.pose.x + alpha * (b.pose.x - a.pose.x), a.pose.y + alpha * (b.pose.y - a.pose.y),
            wrap_angle(a.pose.yaw + alpha * wrap_angle(b.pose.yaw - a.pose.yaw))};
}

/// Index of the ground-truth pose nearest in time to t, given j = first index with stamp >= t.
std::size_t nearest_index(const Trajectory& gt, std::size_t j, double t) {
    if (j == gt.size()) return j - 1;
    if (j == 0) return 0;
    return (t - gt[j - 1].stamp_s) <= (gt[j].stamp_s - t) ? j - 1 : j;
}

void fill_coverage(AssociationStats& stats, const Association& pairs, const Trajectory& gt,
                   std::size_t distinct_gt_used, double min_coverage) {
    stats.matched = pairs.estimate.size();
    stats.coverage_of_estimate =
        stats.estimate_poses ? static_cast<double>(stats.matched) / static_cast<double>(stats.estimate_poses) : 0.0;
    stats.coverage_of_ground_truth =
        gt.empty() ? 0.0 : static_cast<double>(distinct_gt_used) / static_cast<double>(gt.size());
    const double gt_span = gt.empty() ? 0.0 : gt.back().stamp_s - gt.front().stamp_s;
    if (stats.matched == 0) {
        stats.coverage_of_ground_truth_span = 0.0;
    } else if (gt_span <= 0.0) {
        stats.coverage_of_ground_truth_span = 1.0;
    } else {
        const double span = pairs.estimate.back().stamp_s - pairs.estimate.front().stamp_s;
        stats.coverage_of_ground_truth_span = std::min(1.0, span / gt_span);
    }
    const bool gt_not_denser = stats.ground_truth_poses <= stats.estimate_poses;
    stats.low_coverage = stats.coverage_of_estimate < min_coverage ||
                         stats.coverage_of_ground_truth_span < min_coverage ||
                         (gt_not_denser && stats.coverage_of_ground_truth < min_coverage);
}

}  // namespace

void check_trajectory(const Trajectory& trajectory, const std::string& what) {
    for (std::size_t i = 0; i < trajectory.size(); ++i) {
        if (!is_finite(trajectory[i]))
            throw std::invalid_argument(what + ": pose " + std::to_string(i) + " has a non-finite value");
        if (i > 0 && !(trajectory[i].stamp_s > trajectory[i - 1].stamp_s))
            throw std::invalid_argument(what + ": stamp of pose " + std::to_string(i) + " (" +
                                        format_seconds(trajectory[i].stamp_s) + ") is not after the previous (" +
                                        format_seconds(trajectory[i - 1].stamp_s) + ")");
    }
}

Association associate(const Trajectory& estimate, const Trajectory& ground_truth, const AssociationOptions& options) {
    check_trajectory(estimate, "estimate");
    check_trajectory(ground_truth, "ground truth");
    Association pairs;
    pairs.stats.estimate_poses = estimate.size();
    pairs.stats.ground_truth_poses = ground_truth.size();
    std::vector<bool> gt_used(ground_truth.size(), false);
    std::size_t distinct_gt_used = 0;

    for (std::size_t i = 0; i < estimate.size() && !ground_truth.empty(); ++i) {
        const double t = estimate[i].stamp_s;
        const auto it = std::lower_bound(ground_truth.begin(), ground_truth.end(), t,
                                         [](const StampedPose& p, double s) { return p.stamp_s < s; });
        const auto j = static_cast<std::size_t>(it - ground_truth.begin());
        const std::size_t k = nearest_index(ground_truth, j, t);

        Pose2 gt_pose;
        const bool bracketed = j > 0 && j < ground_truth.size() && ground_truth[j].stamp_s > t;
        if (options.mode == AssociationMode::Interpolate && bracketed &&
            ground_truth[j].stamp_s - ground_truth[j - 1].stamp_s <= options.max_interpolation_gap_s) {
            gt_pose = interpolate(ground_truth[j - 1], ground_truth[j], t);
            ++pairs.stats.interpolated;
        } else if (std::abs(ground_truth[k].stamp_s - t) <= options.max_time_difference_s) {
            gt_pose = ground_truth[k].pose;
        } else {
            continue;
        }
        if (!gt_used[k]) {
            gt_used[k] = true;
            ++distinct_gt_used;
        }
        pairs.estimate.push_back(estimate[i]);
        pairs.ground_truth.push_back({t, gt_pose});
        pairs.estimate_index.push_back(i);
    }
    fill_coverage(pairs.stats, pairs, ground_truth, distinct_gt_used, options.min_coverage);
    return pairs;
}

Pose2 fit_rigid_se2(const Trajectory& estimate, const Trajectory& ground_truth) {
    if (estimate.size() != ground_truth.size())
        throw std::invalid_argument("fit_rigid_se2: " + std::to_string(estimate.size()) + " estimate poses but " +
                                    std::to_string(ground_truth.size()) + " ground-truth poses");
    if (estimate.size() < 2)
        throw std::invalid_argument("fit_rigid_se2: a rigid alignment needs at least 2 matched poses, got " +
                                    std::to_string(estimate.size()));
    // Umeyama (1991) Eqs. 34-35: centroids; subtracting them first keeps UTM-sized coordinates accurate.
    Eigen::Vector2d mean_est = Eigen::Vector2d::Zero(), mean_gt = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < estimate.size(); ++i) {
        mean_est += estimate[i].pose.translation();
        mean_gt += ground_truth[i].pose.translation();
    }
    mean_est /= static_cast<double>(estimate.size());
    mean_gt /= static_cast<double>(estimate.size());
    // In 2-D the SVD of the cross-covariance reduces to one angle: maximise sum_i b_i . (R a_i)
    //   = cos(theta) sum a.b + sin(theta) sum a x b  =>  theta = atan2(sum a x b, sum a.b).
    double dot = 0.0, cross = 0.0;
    for (std::size_t i = 0; i < estimate.size(); ++i) {
        const Eigen::Vector2d a = estimate[i].pose.translation() - mean_est;
        const Eigen::Vector2d b = ground_truth[i].pose.translation() - mean_gt;
        dot += a.dot(b);
        cross += a.x() * b.y() - a.y() * b.x();
    }
    const double theta = std::atan2(cross, dot);
    Pose2 T_gt_est{0.0, 0.0, theta};
    const Eigen::Vector2d t = mean_gt - T_gt_est.rotation() * mean_est;  // Umeyama Eq. 41 with c = 1
    T_gt_est.x = t.x();
    T_gt_est.y = t.y();
    return T_gt_est;
}

Pose2 alignment_transform(AlignmentMode mode, const Trajectory& estimate, const Trajectory& ground_truth) {
    switch (mode) {
        case AlignmentMode::None: return {};
        case AlignmentMode::FirstPose:
            if (estimate.empty() || ground_truth.empty())
                throw std::invalid_argument("first-pose alignment needs at least one matched pose");
            return ground_truth.front().pose * estimate.front().pose.inverse();  // evo --align_origin
        case AlignmentMode::RigidSE2: return fit_rigid_se2(estimate, ground_truth);
    }
    return {};
}

Trajectory transform_trajectory(const Pose2& T_gt_est, const Trajectory& trajectory) {
    Trajectory out;
    out.reserve(trajectory.size());
    for (const auto& p : trajectory) out.push_back({p.stamp_s, T_gt_est * p.pose});
    return out;
}

ErrorStatistics error_statistics(std::vector<double> values) {
    ErrorStatistics s;
    s.count = values.size();
    if (values.empty()) return s;
    const double n = static_cast<double>(values.size());
    double sum = 0.0, sum_sq = 0.0;
    for (double v : values) {
        sum += v;
        sum_sq += v * v;
    }
    s.mean = sum / n;
    s.rmse = std::sqrt(sum_sq / n);
    double var = 0.0;
    for (double v : values) var += (v - s.mean) * (v - s.mean);
    s.std = std::sqrt(var / n);  // population std, as numpy / evo
    std::sort(values.begin(), values.end());
    const std::size_t m = values.size() / 2;
    s.median = values.size() % 2 ? values[m] : 0.5 * (values[m - 1] + values[m]);
    s.min = values.front();
    s.max = values.back();
    return s;
}

AbsoluteErrors absolute_errors(const Trajectory& estimate, const Trajectory& ground_truth) {
    if (estimate.size() != ground_truth.size())
        throw std::invalid_argument("absolute_errors: trajectories of different length");
    AbsoluteErrors e;
    e.translation_m.reserve(estimate.size());
    e.rotation_deg.reserve(estimate.size());
    for (std::size_t i = 0; i < estimate.size(); ++i) {
        // evo APE: E_i = P_gt_i^-1 P_est_i; translation_part = |t(E_i)| = |t_est - t_gt|; angle of R(E_i).
        const Pose2 error = ground_truth[i].pose.inverse() * estimate[i].pose;
        e.translation_m.push_back(error.distance());
        e.rotation_deg.push_back(std::abs(rad_to_deg(wrap_angle(error.yaw))));
    }
    return e;
}

std::vector<double> path_distances(const Trajectory& trajectory) {
    std::vector<double> dist(trajectory.size(), 0.0);
    for (std::size_t i = 1; i < trajectory.size(); ++i)
        dist[i] = dist[i - 1] + (trajectory[i].pose.translation() - trajectory[i - 1].pose.translation()).norm();
    return dist;
}

double path_length(const Trajectory& trajectory) {
    const auto dist = path_distances(trajectory);
    return dist.empty() ? 0.0 : dist.back();
}

namespace {

/// The configured segment lengths, or lengths scaled to a path too short for them (DriftOptions::scale_short_paths).
std::vector<double> drift_segment_lengths(const DriftOptions& options, double path_m, DriftResult& result) {
    std::vector<double> lengths = options.segment_lengths_m;
    if (lengths.empty()) return lengths;
    const double shortest = *std::min_element(lengths.begin(), lengths.end());
    const double longest = *std::max_element(lengths.begin(), lengths.end());
    if (options.scale_short_paths && path_m > 0.0 && path_m <= shortest) {
        const double scale = path_m / (1.25 * longest);
        for (double& l : lengths) l *= scale;
        result.scaled_segments = true;
        std::ostringstream note;
        note.precision(3);
        note << "path of " << path_m << " m is shorter than the shortest standard segment (" << shortest
             << " m): segment lengths scaled by " << scale << " to " << lengths.front() << ".." << lengths.back()
             << " m; not comparable with published KITTI figures";
        result.note = note.str();
    }
    return lengths;
}

}  // namespace

DriftResult kitti_drift(const Trajectory& estimate, const Trajectory& ground_truth, const DriftOptions& options) {
    if (estimate.size() != ground_truth.size())
        throw std::invalid_argument("kitti_drift: trajectories of different length");
    DriftResult result;
    const std::vector<double> dist = path_distances(ground_truth);  // KITTI: distances along the ground truth
    const double path_m = dist.empty() ? 0.0 : dist.back();
    result.segment_lengths_m = drift_segment_lengths(options, path_m, result);
    const std::size_t step = std::max<std::size_t>(1, options.step_frames);

    std::vector<SegmentLengthDrift> per_length;
    std::vector<double> sum_t(result.segment_lengths_m.size(), 0.0), sum_r(result.segment_lengths_m.size(), 0.0);
    for (double l : result.segment_lengths_m) per_length.push_back({l, 0, kNaN, kNaN});
    double total_t = 0.0, total_r = 0.0;

    for (std::size_t first = 0; first < dist.size(); first += step) {
        for (std::size_t k = 0; k < result.segment_lengths_m.size(); ++k) {
            const double length = result.segment_lengths_m[k];
            // KITTI lastFrameFromSegmentLength: the first frame with dist > dist[first] + length.
            const auto it =
                std::upper_bound(dist.begin() + static_cast<std::ptrdiff_t>(first), dist.end(), dist[first] + length);
            if (it == dist.end()) continue;
            const auto last = static_cast<std::size_t>(it - dist.begin());
            const Pose2 delta_gt = ground_truth[first].pose.inverse() * ground_truth[last].pose;
            const Pose2 delta_est = estimate[first].pose.inverse() * estimate[last].pose;
            const Pose2 error = delta_est.inverse() * delta_gt;
            const double t_err = error.distance() / length;
            const double r_err = std::abs(wrap_angle(error.yaw)) / length;
            sum_t[k] += t_err;
            sum_r[k] += r_err;
            ++per_length[k].segments;
            total_t += t_err;
            total_r += r_err;
            ++result.segments;
        }
    }
    // Percent and deg/100 m as CFEAR reports them (kitti_odometry.py: t * 100, r / pi * 180 * 100).
    const auto to_percent = [](double per_m) { return per_m * 100.0; };
    const auto to_deg_per_100m = [](double rad_per_m) { return rad_to_deg(rad_per_m) * 100.0; };
    for (std::size_t k = 0; k < per_length.size(); ++k) {
        if (per_length[k].segments == 0) continue;
        const double n = static_cast<double>(per_length[k].segments);
        per_length[k].translation_percent = to_percent(sum_t[k] / n);
        per_length[k].rotation_deg_per_100m = to_deg_per_100m(sum_r[k] / n);
    }
    result.per_length = std::move(per_length);
    if (result.segments > 0) {
        const double n = static_cast<double>(result.segments);
        result.translation_percent = to_percent(total_t / n);
        result.rotation_deg_per_100m = to_deg_per_100m(total_r / n);
    } else if (result.note.empty()) {
        std::ostringstream note;
        note.precision(4);
        note << "no segment fits the ground-truth path of " << path_m << " m";
        result.note = note.str();
    }
    return result;
}

EvaluationReport evaluate(const Trajectory& estimate, const Trajectory& ground_truth,
                          const EvaluationOptions& options) {
    const Association pairs = associate(estimate, ground_truth, options.association);
    if (pairs.estimate.empty()) {
        const auto range = [](const Trajectory& t) {
            return t.empty() ? std::string("no poses")
                             : format_seconds(t.front().stamp_s) + " .. " + format_seconds(t.back().stamp_s);
        };
        throw std::invalid_argument("evaluate: no estimate pose has ground truth within " +
                                    format_seconds(options.association.max_time_difference_s) + " (estimate " +
                                    range(estimate) + ", ground truth " + range(ground_truth) + ")");
    }
    EvaluationReport report;
    report.association_options = options.association;
    report.association = pairs.stats;
    report.alignment = options.alignment;
    report.T_gt_est = alignment_transform(options.alignment, pairs.estimate, pairs.ground_truth);

    const Trajectory aligned = transform_trajectory(report.T_gt_est, pairs.estimate);
    const AbsoluteErrors errors = absolute_errors(aligned, pairs.ground_truth);
    report.ape_translation_m = error_statistics(errors.translation_m);
    report.ape_rotation_deg = error_statistics(errors.rotation_deg);
    report.drift = kitti_drift(pairs.estimate, pairs.ground_truth, options.drift);

    const std::vector<double> dist = path_distances(pairs.ground_truth);
    report.ground_truth_path_length_m = dist.back();
    report.estimate_path_length_m = path_length(pairs.estimate);
    report.duration_s = pairs.estimate.back().stamp_s - pairs.estimate.front().stamp_s;

    const Pose2 T_origin = alignment_transform(AlignmentMode::FirstPose, pairs.estimate, pairs.ground_truth);
    const Eigen::Vector2d end_est = T_origin * pairs.estimate.back().pose.translation();
    report.final_position_error_m = (pairs.ground_truth.back().pose.translation() - end_est).norm();
    if (report.ground_truth_path_length_m > 0.0)
        report.final_position_drift_percent = 100.0 * report.final_position_error_m / report.ground_truth_path_length_m;

    report.per_pose.reserve(pairs.estimate.size());
    for (std::size_t i = 0; i < pairs.estimate.size(); ++i)
        report.per_pose.push_back({pairs.estimate_index[i], pairs.estimate[i].stamp_s, dist[i], errors.translation_m[i],
                                   errors.rotation_deg[i]});
    return report;
}

std::vector<double> translation_error_by_estimate_pose(const EvaluationReport& report, std::size_t estimate_size) {
    std::vector<double> out(estimate_size, kNaN);
    for (const auto& e : report.per_pose)
        if (e.estimate_index < estimate_size) out[e.estimate_index] = e.translation_m;
    return out;
}

const char* to_string(AlignmentMode mode) {
    switch (mode) {
        case AlignmentMode::None: return "none";
        case AlignmentMode::FirstPose: return "first-pose";
        case AlignmentMode::RigidSE2: return "se2";
    }
    return "?";
}

const char* to_string(AssociationMode mode) {
    switch (mode) {
        case AssociationMode::Nearest: return "nearest";
        case AssociationMode::Interpolate: return "interpolate";
    }
    return "?";
}

AlignmentMode parse_alignment_mode(const std::string& text) {
    if (text == "none") return AlignmentMode::None;
    if (text == "first-pose" || text == "origin") return AlignmentMode::FirstPose;
    if (text == "se2" || text == "rigid") return AlignmentMode::RigidSE2;
    throw std::invalid_argument("unknown alignment '" + text + "' (expected none, first-pose or se2)");
}

AssociationMode parse_association_mode(const std::string& text) {
    if (text == "nearest") return AssociationMode::Nearest;
    if (text == "interpolate") return AssociationMode::Interpolate;
    throw std::invalid_argument("unknown association '" + text + "' (expected nearest or interpolate)");
}

}  // namespace lodestar::eval
