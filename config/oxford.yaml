# lodestar configuration (metres, degrees; 0 = auto from the image resolution)
preset: "oxford"
descriptor:
  enabled: true
  azimuth_bins: 3600
  min_range_m: 0
  max_range_m: 0
  range_step_m: 0
  min_confidence: 2
  max_rotation_deg: 45
features:
  mode: kstrongest
  k: 40
  azimuth_bins: 0
  min_range_m: 0
  max_range_m: 0
  kstrongest_z_min: 60
  contour_high_threshold: 200
  contour_low_threshold: 120
  return_threshold: 1
  contour_boundary: false
overlap:
  enabled: false
  sectors: 256
  min_returns: 8
surface:
  radius_m: 0
  min_points: 6
  max_condition: 10000
  min_spread_m: 0
  weight_intensity: true
  intensity_offset: 60
registration:
  cost: p2p
  solver: ceres
  loss: cauchy
  loss_scale_m: 0
  similarity_weight: true
  association_radius_m: 0
  max_normal_angle_deg: 30
  min_rounds: 3
  max_rounds: 12
  converged_step_fraction: 0.003
  converged_rotation_deg: 0.017188733853924696
  settled_step_fraction: 0.05
  settled_rotation_deg: 0.2
  max_solver_iterations: 20
  solver_function_tolerance: 1e-06
  solver_parameter_tolerance: 1e-08
  solver_gradient_tolerance: 1e-10
  solver_min_step_m: 0.0001
  solver_min_step_deg: 5.7295779513082324e-05
  solver_large_step_m: 0.5
  solver_large_step_deg: 0.5
  min_correspondences: 10
  min_information_ratio: 0.02
  min_inlier_fraction: 0.2
  min_matched_fraction: 0.15
  submap_keyframes: 4
  keyframe_distance_m: 1.5
  keyframe_rotation_deg: 2
  constant_velocity_prior: true
  motion_compensation: true
  deskew_refine_speed_m_s: 0.2
  deskew_refine_yaw_rate_deg_s: 0.05
  partial_deskew_refine_yaw_rate_deg_s: 0.2
  first_keyframe_deskew_min_deg: 1
  first_keyframe_deskew_max_move_m: 1
  max_yaw_acceleration_deg_s2: 1.5
  max_speed_m_s: 30
  max_yaw_rate_deg_s: 30
  uncertain_prior_radius_m: 0
pipeline:
  threads: 0
  max_frames_in_flight: 0
  map_voxel_m: 0
loop_closure:
  enabled: true
  keyframe_spacing_m: 40
  min_return_fraction: 0.002
  min_revisit_ratio: 3
  odometry_sigma_m: 0.05
  odometry_sigma_deg: 0.05
place_descriptor:
  kind: scan-context
  harmonics: 32
  range_weight: 1
  rings: 20
  sectors: 60
  min_range_m: 150
  max_range_m: 0
  return_threshold: 100
place_database:
  min_time_gap_s: 60
  min_path_gap_m: 150
  candidates: 5
  kd_neighbours: 16
  max_place_distance: 0
  max_surface_points: 1500
  rotation_bins: 720
loop_verification:
  min_rotation_confidence: 1.1
  grid_cell_m: 8
  grid_cells: 256
  min_inlier_fraction: 0.6
  min_matched_fraction: 0.4
  max_residual_m: 0
  min_information_ratio: 0.05
  max_rotation_disagreement_deg: 5
  max_correction_m: 25
  max_drift_fraction: 0.03
  ambiguity_distance_m: 30
  min_sigma_m: 0.3
  min_sigma_deg: 0.3
pose_graph:
  odometry_sigma_per_m: 0.01
  odometry_sigma_deg_per_m: 0.002
  switch_sigma: 0.1
  loop_loss_scale: 10
  min_switch: 0.5
  reject_and_resolve: true
  max_iterations: 100
