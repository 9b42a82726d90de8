#pragma once
// The configuration aggregate (model/config.hpp) as YAML:
//
//   preset: simulator
//   descriptor:
//     enabled: true
//     azimuth_bins: 3600
//     ...
//
// Sections and keys are the struct and field names; enums are written as their to_string names.
#include <filesystem>
#include <string>

#include "io/frame_source.hpp"
#include "model/config.hpp"

namespace lodestar::io {

/// Calls `visit(section, key, field)` for every field of the configuration, in file order. `section` is "" for
/// top-level fields. The one list of fields behind loading, saving and the tests; `ConfigT` is Config or
/// const Config.
template <class ConfigT, class Visitor>
void visit_config_fields(ConfigT& c, Visitor&& visit) {
    visit("", "preset", c.preset);

    visit("descriptor", "enabled", c.descriptor.enabled);
    visit("descriptor", "azimuth_bins", c.descriptor.azimuth_bins);
    visit("descriptor", "min_range_m", c.descriptor.min_range_m);
    visit("descriptor", "max_range_m", c.descriptor.max_range_m);
    visit("descriptor", "range_step_m", c.descriptor.range_step_m);
    visit("descriptor", "min_confidence", c.descriptor.min_confidence);
    visit("descriptor", "max_rotation_deg", c.descriptor.max_rotation_deg);

    visit("features", "mode", c.features.mode);
    visit("features", "k", c.features.k);
    visit("features", "azimuth_bins", c.features.azimuth_bins);
    visit("features", "min_range_m", c.features.min_range_m);
    visit("features", "max_range_m", c.features.max_range_m);
    visit("features", "kstrongest_z_min", c.features.kstrongest_z_min);
    visit("features", "contour_high_threshold", c.features.contour_high_threshold);
    visit("features", "contour_low_threshold", c.features.contour_low_threshold);
    visit("features", "return_threshold", c.features.return_threshold);
    visit("features", "contour_boundary", c.features.contour_boundary);

    visit("overlap", "enabled", c.overlap.enabled);
    visit("overlap", "sectors", c.overlap.sectors);
    visit("overlap", "min_returns", c.overlap.min_returns);

    visit("surface", "radius_m", c.surface.radius_m);
    visit("surface", "min_points", c.surface.min_points);
    visit("surface", "max_condition", c.surface.max_condition);
    visit("surface", "min_spread_m", c.surface.min_spread_m);
    visit("surface", "weight_intensity", c.surface.weight_intensity);
    visit("surface", "intensity_offset", c.surface.intensity_offset);

    visit("registration", "cost", c.registration.cost);
    visit("registration", "solver", c.registration.solver);
    visit("registration", "loss", c.registration.loss);
    visit("registration", "loss_scale_m", c.registration.loss_scale_m);
    visit("registration", "similarity_weight", c.registration.similarity_weight);
    visit("registration", "association_radius_m", c.registration.association_radius_m);
    visit("registration", "max_normal_angle_deg", c.registration.max_normal_angle_deg);
    visit("registration", "min_rounds", c.registration.min_rounds);
    visit("registration", "max_rounds", c.registration.max_rounds);
    visit("registration", "converged_step_fraction", c.registration.converged_step_fraction);
    visit("registration", "converged_rotation_deg", c.registration.converged_rotation_deg);
    visit("registration", "settled_step_fraction", c.registration.settled_step_fraction);
    visit("registration", "settled_rotation_deg", c.registration.settled_rotation_deg);
    visit("registration", "max_solver_iterations", c.registration.max_solver_iterations);
    visit("registration", "solver_function_tolerance", c.registration.solver_function_tolerance);
    visit("registration", "solver_parameter_tolerance", c.registration.solver_parameter_tolerance);
    visit("registration", "solver_gradient_tolerance", c.registration.solver_gradient_tolerance);
    visit("registration", "solver_min_step_m", c.registration.solver_min_step_m);
    visit("registration", "solver_min_step_deg", c.registration.solver_min_step_deg);
    visit("registration", "solver_large_step_m", c.registration.solver_large_step_m);
    visit("registration", "solver_large_step_deg", c.registration.solver_large_step_deg);
    visit("registration", "min_correspondences", c.registration.min_correspondences);
    visit("registration", "min_information_ratio", c.registration.min_information_ratio);
    visit("registration", "min_inlier_fraction", c.registration.min_inlier_fraction);
    visit("registration", "min_matched_fraction", c.registration.min_matched_fraction);
    visit("registration", "submap_keyframes", c.registration.submap_keyframes);
    visit("registration", "keyframe_distance_m", c.registration.keyframe_distance_m);
    visit("registration", "keyframe_rotation_deg", c.registration.keyframe_rotation_deg);
    visit("registration", "constant_velocity_prior", c.registration.constant_velocity_prior);
    visit("registration", "motion_compensation", c.registration.motion_compensation);
    visit("registration", "deskew_refine_speed_m_s", c.registration.deskew_refine_speed_m_s);
    visit("registration", "deskew_refine_yaw_rate_deg_s", c.registration.deskew_refine_yaw_rate_deg_s);
    visit("registration", "partial_deskew_refine_yaw_rate_deg_s", c.registration.partial_deskew_refine_yaw_rate_deg_s);
    visit("registration", "first_keyframe_deskew_min_deg", c.registration.first_keyframe_deskew_min_deg);
    visit("registration", "first_keyframe_deskew_max_move_m", c.registration.first_keyframe_deskew_max_move_m);
    visit("registration", "max_yaw_acceleration_deg_s2", c.registration.max_yaw_acceleration_deg_s2);
    visit("registration", "max_speed_m_s", c.registration.max_speed_m_s);
    visit("registration", "max_yaw_rate_deg_s", c.registration.max_yaw_rate_deg_s);
    visit("registration", "uncertain_prior_radius_m", c.registration.uncertain_prior_radius_m);

    visit("pipeline", "threads", c.pipeline.threads);
    visit("pipeline", "max_frames_in_flight", c.pipeline.max_frames_in_flight);
    visit("pipeline", "map_voxel_m", c.pipeline.map_voxel_m);

    // Loop closure (docs/loop-closure.md, thresholds documented there and in model/config.hpp).
    auto& lc = c.loop_closure;
    visit("loop_closure", "enabled", lc.enabled);
    visit("loop_closure", "keyframe_spacing_m", lc.keyframe_spacing_m);
    visit("loop_closure", "min_return_fraction", lc.min_return_fraction);
    visit("loop_closure", "min_revisit_ratio", lc.min_revisit_ratio);
    visit("loop_closure", "odometry_sigma_m", lc.odometry_sigma_m);
    visit("loop_closure", "odometry_sigma_deg", lc.odometry_sigma_deg);
    visit("place_descriptor", "kind", lc.place.kind);
    visit("place_descriptor", "harmonics", lc.place.harmonics);
    visit("place_descriptor", "range_weight", lc.place.range_weight);
    visit("place_descriptor", "rings", lc.place.rings);
    visit("place_descriptor", "sectors", lc.place.sectors);
    visit("place_descriptor", "min_range_m", lc.place.min_range_m);
    visit("place_descriptor", "max_range_m", lc.place.max_range_m);
    visit("place_descriptor", "return_threshold", lc.place.return_threshold);
    visit("place_database", "min_time_gap_s", lc.database.min_time_gap_s);
    visit("place_database", "min_path_gap_m", lc.database.min_path_gap_m);
    visit("place_database", "candidates", lc.database.candidates);
    visit("place_database", "kd_neighbours", lc.database.kd_neighbours);
    visit("place_database", "max_place_distance", lc.database.max_place_distance);
    visit("place_database", "max_surface_points", lc.database.max_surface_points);
    visit("place_database", "rotation_bins", lc.database.rotation_bins);
    auto& v = lc.verification;
    visit("loop_verification", "min_rotation_confidence", v.min_rotation_confidence);
    visit("loop_verification", "grid_cell_m", v.grid_cell_m);
    visit("loop_verification", "grid_cells", v.grid_cells);
    visit("loop_verification", "min_inlier_fraction", v.min_inlier_fraction);
    visit("loop_verification", "min_matched_fraction", v.min_matched_fraction);
    visit("loop_verification", "max_residual_m", v.max_residual_m);
    visit("loop_verification", "min_information_ratio", v.min_information_ratio);
    visit("loop_verification", "max_rotation_disagreement_deg", v.max_rotation_disagreement_deg);
    visit("loop_verification", "max_correction_m", v.max_correction_m);
    visit("loop_verification", "max_drift_fraction", v.max_drift_fraction);
    visit("loop_verification", "ambiguity_distance_m", v.ambiguity_distance_m);
    visit("loop_verification", "min_sigma_m", v.min_sigma_m);
    visit("loop_verification", "min_sigma_deg", v.min_sigma_deg);
    auto& g = lc.pose_graph;
    visit("pose_graph", "odometry_sigma_per_m", g.odometry_sigma_per_m);
    visit("pose_graph", "odometry_sigma_deg_per_m", g.odometry_sigma_deg_per_m);
    visit("pose_graph", "switch_sigma", g.switch_sigma);
    visit("pose_graph", "loop_loss_scale", g.loop_loss_scale);
    visit("pose_graph", "min_switch", g.min_switch);
    visit("pose_graph", "reject_and_resolve", g.reject_and_resolve);
    visit("pose_graph", "max_iterations", g.max_iterations);
}

/// Reads a YAML configuration on top of `base`: keys present override, keys absent keep base's value.
/// An unknown section or key, a wrong type or an unknown enum name is an InputError "file:line: key: ...".
Config load_config_yaml(const std::filesystem::path& path, const Config& base);
/// Same from text; `origin` names it in messages.
Config parse_config_yaml(const std::string& yaml_text, const std::string& origin, const Config& base);
/// Every field as YAML (lossless: doubles in shortest round-trip form).
std::string config_to_yaml(const Config& config);
/// Writes config_to_yaml atomically.
void save_config_yaml(const std::filesystem::path& path, const Config& config);

}  // namespace lodestar::io
