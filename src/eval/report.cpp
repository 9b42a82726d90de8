#include "eval/report.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace lodestar::eval {
namespace {

nlohmann::json number(double value) {
    return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json();
}

nlohmann::json statistics_json(const ErrorStatistics& s) {
    return {{"count", s.count},     {"rmse", number(s.rmse)}, {"mean", number(s.mean)}, {"median", number(s.median)},
            {"std", number(s.std)}, {"min", number(s.min)},   {"max", number(s.max)}};
}

nlohmann::json drift_json(const DriftResult& d) {
    nlohmann::json per_length = nlohmann::json::array();
    for (const auto& l : d.per_length)
        per_length.push_back({{"length_m", l.length_m},
                              {"segments", l.segments},
                              {"translation_percent", number(l.translation_percent)},
                              {"rotation_deg_per_100m", number(l.rotation_deg_per_100m)}});
    return {{"segment_lengths_m", d.segment_lengths_m},
            {"scaled_segments", d.scaled_segments},
            {"note", d.note},
            {"segments", d.segments},
            {"translation_percent", number(d.translation_percent)},
            {"rotation_deg_per_100m", number(d.rotation_deg_per_100m)},
            {"per_length", per_length}};
}

nlohmann::json association_json(const EvaluationReport& r) {
    const AssociationStats& a = r.association;
    return {{"mode", to_string(r.association_options.mode)},
            {"max_time_difference_s", r.association_options.max_time_difference_s},
            {"max_interpolation_gap_s", r.association_options.max_interpolation_gap_s},
            {"estimate_poses", a.estimate_poses},
            {"ground_truth_poses", a.ground_truth_poses},
            {"matched", a.matched},
            {"interpolated", a.interpolated},
            {"coverage_of_estimate", a.coverage_of_estimate},
            {"coverage_of_ground_truth", a.coverage_of_ground_truth},
            {"coverage_of_ground_truth_span", a.coverage_of_ground_truth_span},
            {"min_coverage", r.association_options.min_coverage},
            {"low_coverage", a.low_coverage}};
}

std::string format_length(double metres) {
    return std::abs(metres) >= 1000.0 ? fmt::format("{:.2f} km", metres / 1000.0) : fmt::format("{:.1f} m", metres);
}

}  // namespace

nlohmann::json to_json(const EvaluationReport& report, bool include_per_pose) {
    nlohmann::json j;
    j["association"] = association_json(report);
    j["alignment"] = {
        {"mode", to_string(report.alignment)},
        {"T_gt_est",
         {{"x", report.T_gt_est.x}, {"y", report.T_gt_est.y}, {"yaw_deg", rad_to_deg(report.T_gt_est.yaw)}}}};
    j["ape"] = {{"translation_m", statistics_json(report.ape_translation_m)},
                {"rotation_deg", statistics_json(report.ape_rotation_deg)}};
    j["kitti_drift"] = drift_json(report.drift);
    j["ground_truth_path_length_m"] = report.ground_truth_path_length_m;
    j["estimate_path_length_m"] = report.estimate_path_length_m;
    j["duration_s"] = report.duration_s;
    j["final_position_error_m"] = number(report.final_position_error_m);
    j["final_position_drift_percent"] = number(report.final_position_drift_percent);
    if (include_per_pose) {
        nlohmann::json per_pose = nlohmann::json::array();
        for (const auto& e : report.per_pose)
            per_pose.push_back({{"estimate_index", e.estimate_index},
                                {"stamp_s", e.stamp_s},
                                {"distance_m", e.distance_m},
                                {"translation_m", e.translation_m},
                                {"rotation_deg", e.rotation_deg}});
        j["per_pose"] = per_pose;
    }
    return j;
}

std::string format_summary(const EvaluationReport& r) {
    const AssociationStats& a = r.association;
    std::string out = fmt::format(
        "matched {}/{} estimate poses ({:.1f} %), {}/{} ground-truth poses ({:.1f} %){}\n", a.matched, a.estimate_poses,
        100.0 * a.coverage_of_estimate,
        static_cast<std::size_t>(std::lround(a.coverage_of_ground_truth * static_cast<double>(a.ground_truth_poses))),
        a.ground_truth_poses, 100.0 * a.coverage_of_ground_truth, a.low_coverage ? "  WARNING: low coverage" : "");
    out +=
        fmt::format("path {} over {:.1f} s (estimate {}), final position error {:.2f} m ({:.2f} % of path)\n",
                    format_length(r.ground_truth_path_length_m), r.duration_s, format_length(r.estimate_path_length_m),
                    r.final_position_error_m, r.final_position_drift_percent);
    const ErrorStatistics& t = r.ape_translation_m;
    const ErrorStatistics& q = r.ape_rotation_deg;
    out += fmt::format(
        "APE ({} alignment): translation rmse {:.3f} m, mean {:.3f}, median {:.3f}, max {:.3f}, "
        "std {:.3f}\n",
        to_string(r.alignment), t.rmse, t.mean, t.median, t.max, t.std);
    out += fmt::format("APE rotation: rmse {:.3f} deg, mean {:.3f}, median {:.3f}, max {:.3f}, std {:.3f}\n", q.rmse,
                       q.mean, q.median, q.max, q.std);
    const DriftResult& d = r.drift;
    if (d.segments > 0) {
        const auto [shortest, longest] = std::minmax_element(d.segment_lengths_m.begin(), d.segment_lengths_m.end());
        out += fmt::format(
            "KITTI drift: {:.2f} % translation, {:.2f} deg/100 m rotation ({} segments of {:.3g}..{:.3g} m)",
            d.translation_percent, d.rotation_deg_per_100m, d.segments, *shortest, *longest);
    } else {
        out += "KITTI drift: none";
    }
    if (!d.note.empty()) out += "\n  note: " + d.note;
    out += "\n";
    return out;
}

}  // namespace lodestar::eval
