#pragma once
// The one configuration aggregate of lodestar, with documented defaults.
//
// Metric parameters are in metres and degrees. A metric parameter left at 0 is "auto": `resolve()` derives
// it from the image resolution (the multiplier is documented beside the field), so one configuration works
// for any radar without hand-tuned units. The effective (resolved) configuration is written with every run.
#include <string>

#include "model/frame.hpp"

namespace lodestar {

/// Which points feed the surface-point estimation (paper Tables III-V rows).
enum class FeatureMode {
    KStrongest,       ///< CFEAR baseline: k strongest returns above z_min per azimuth
    Contour,          ///< contour pixels only
    KNearest,         ///< k nearest returns per azimuth
    ContourKNearest,  ///< k nearest contour pixels per azimuth (the paper's marine feature)
};

enum class CostType { PointToLine, PointToPoint, PointToDistribution };
enum class LossType { Cauchy, Huber, None };
/// How each association round's robust least-squares problem over (x, y, theta) is solved.
/// All minimise the robust cost of Eqs. 5-6 of each round (src/stages/registration/ceres_solver.hpp).
enum class SolverType {
    Ceres,        ///< Ceres Solver (the paper's choice) on the iteratively reweighted problems of the robust cost
    CeresRobust,  ///< Ceres Solver on the robust cost itself, the kernel folded into every residual (slower)
    GaussNewton,  ///< a hand-written iteratively reweighted, damped Gauss-Newton on 3 parameters (same minimum)
};

/// LodeStar descriptor (Eq. 1) and its circular cross-correlation (Eq. 2).
struct DescriptorConfig {
    bool enabled = true;           ///< --lodestar on|off
    int azimuth_bins = 3600;       ///< descriptor length (0.1 degree bins by default)
    double min_range_m = 0.0;      ///< inner radius of the ray integral; 0 = auto: 4 px (skips the centre)
    double max_range_m = 0.0;      ///< outer radius; 0 = auto: the inscribed radius of the image
    double range_step_m = 0.0;     ///< sampling step along a ray; 0 = auto: 1 px
    double min_confidence = 1.3;   ///< peak-to-side-lobe ratio below which theta_L is not trusted
    double max_rotation_deg = 45;  ///< |theta_L| above this between consecutive frames is rejected
};

/// Marine features: contour, k-nearest, and the k-strongest baseline.
struct FeatureConfig {
    FeatureMode mode = FeatureMode::ContourKNearest;  ///< --features
    int k = 20;                                       ///< --k: points per azimuth (paper: 10 and 50)
    int azimuth_bins = 0;          ///< azimuth sectors for the per-azimuth selection; 0 = auto: spokes or 2048
    double min_range_m = 0.0;      ///< returns nearer than this are ignored; 0 = auto: 8 px
    double max_range_m = 0.0;      ///< 0 = auto: the inscribed radius
    int kstrongest_z_min = 60;     ///< k-strongest: minimum intensity (CFEAR z_min)
    int contour_high_threshold = 200;  ///< contour_rcs high: keep intensity >= this (high-pass)
    int contour_low_threshold = 120;   ///< contour_rcs low: keep 0 < intensity <= this (low-pass)
    int return_threshold = 1;          ///< intensity at or above which a pixel is a return at all
    bool contour_boundary = false;      ///< contour = RCS-filtered pixels on the boundary of the return region
};

/// Elimination of sectors that were not refreshed since the previous image.
struct OverlapConfig {
    bool enabled = true;  ///< --overlap on|off
    int sectors = 256;    ///< azimuth sectors compared between consecutive images
    int min_returns = 8;  ///< a sector with fewer return pixels than this in both images is not judged stale
};

/// CFEAR oriented surface points.
struct SurfaceConfig {
    double radius_m = 0.0;         ///< cell size and neighbourhood radius r; 0 = auto: 3 px
    int min_points = 6;            ///< minimum points within r
    double max_condition = 1e4;    ///< reject cells with lambda_max / lambda_min above this
    double min_spread_m = 0.0;     ///< reject cells with det(C)^(1/4) below this; 0 = auto: r / 100
    bool weight_intensity = true;  ///< weight points by intensity above intensity_offset
    int intensity_offset = 0;      ///< w = max(I - offset, 0) when weight_intensity
};

/// Semi-direct registration (Eqs. 4-6) and keyframes.
struct RegistrationConfig {
    CostType cost = CostType::PointToLine;
    SolverType solver = SolverType::Ceres;  ///< --solver ceres|ceres-robust|gauss-newton
    LossType loss = LossType::Cauchy;  ///< Eq. 5
    double loss_scale_m = 0.0;         ///< scale of the robust loss; 0 = auto: 1 px
    bool similarity_weight = true;     ///< alpha of Eq. 6 (CFEAR combined weight)
    double association_radius_m = 0.0;  ///< first round; later rounds use half of it; 0 = auto: 2 r
    double max_normal_angle_deg = 30.0;
    int min_rounds = 3;
    /// At most this many rounds. 12, not 8: with keyframes 16 px apart, a frame at a turn's onset can still be
    /// moving 1-2 deg per round at round 8 ("no convergence", its pose then the motion model's: 0.9 deg of yaw
    /// error on a 2048 px stream). Rounds past convergence are never run.
    int max_rounds = 12;
    /// Rounds stop when the pose step between two rounds is below this fraction of association_radius_m and
    /// converged_rotation_deg: ICP steps shrink about twice per round, so the error left is about one step;
    /// tighter tolerances cost a round per frame and did not change the APE (0.69 m either way on the 60-frame
    /// steep turn).
    double converged_step_fraction = 3e-3;
    double converged_rotation_deg = 0.017188733853924696;  ///< 0.3 mrad
    /// A last round's step below this fraction of association_radius_m and settled_rotation_deg is "almost
    /// converged" (an association flipping between two neighbours), not a failure.
    double settled_step_fraction = 0.05;
    double settled_rotation_deg = 0.2;
    int max_solver_iterations = 20;  ///< per round, either solver
    /// Ceres: relative cost decrease, relative step and gradient below which a round's solve stops.
    double solver_function_tolerance = 1e-6;
    double solver_parameter_tolerance = 1e-8;
    double solver_gradient_tolerance = 1e-10;  ///< both solvers
    /// Gauss-Newton: a round's solve stops on a step below solver_min_step_m and solver_min_step_deg; a step
    /// beyond solver_large_step_m or solver_large_step_deg is accepted only if it lowers the robust cost.
    double solver_min_step_m = 1e-4;
    double solver_min_step_deg = 5.7295779513082323e-05;  ///< 1 microradian
    double solver_large_step_m = 0.5;
    double solver_large_step_deg = 0.5;
    int min_correspondences = 10;  ///< fewer means a failed registration
    /// Weakest / strongest eigenvalue of the point-to-line information matrix over (x, y, L theta) below which
    /// the geometry does not constrain every direction (e.g. a straight featureless coast): degenerate.
    double min_information_ratio = 0.02;
    double min_inlier_fraction = 0.2;  ///< correspondences within loss_scale at the solution, below: failed
    double min_matched_fraction = 0.15;  ///< source surface points with a match at the solution, below: failed
    int submap_keyframes = 3;
    /// A new keyframe after this much motion since the last one; 0 = auto: 16 px (43 m at 2.71 m/px, about five
    /// revolutions of a harbour voyage). Each keyframe freezes its registration error into the chain: at 4 px
    /// nearly every frame was one, and the APE was 1.2-5x larger (docs/results.md, "Keyframe spacing (2026-12-24)").
    double keyframe_distance_m = 0.0;
    /// ... or after this much rotation: in a turn every frame is a keyframe again. At 5 deg a turn's onset,
    /// registered against a keyframe several frames back, could lag behind the turn (the k-nearest ablations
    /// diverged on curved-outport).
    double keyframe_rotation_deg = 2.0;
    bool constant_velocity_prior = true;
    bool motion_compensation = true;  ///< de-skew points with per-spoke times (or the rotation period)
    /// A frame is de-skewed and registered once more with its registered velocity when that differs from the one
    /// it was de-skewed with by more than these (over a 2.5 s revolution a yaw-rate error e biases the yaw at the
    /// stamp by about e * 1.25 s).
    double deskew_refine_speed_m_s = 0.2;
    double deskew_refine_yaw_rate_deg_s = 0.05;
    /// The same for a partial scan (overlapping publication): its sweep spans the refreshed sector only, and
    /// re-de-skewing partial scans on yaw-rate differences of 0.05-0.2 deg/s gave 11.3 m instead of 0.79 m APE on
    /// the 2048 px low-RCS overlap case without spoke times (docs/test-matrix.md).
    double partial_deskew_refine_yaw_rate_deg_s = 0.2;
    /// The first motion turning in place (a yaw change above first_keyframe_deskew_min_deg, a move below
    /// first_keyframe_deskew_max_move_m): the first keyframe is de-skewed before the first motion is registered
    /// again (measured on the synthetic sweeps of test_stages_odometry).
    double first_keyframe_deskew_min_deg = 1.0;
    double first_keyframe_deskew_max_move_m = 1.0;
    /// A partial image's LodeStar rotation is trusted only within this yaw acceleration (deg/s^2) of the constant
    /// yaw rate: large ships change their rate of turn by well under this.
    double max_yaw_acceleration_deg_s2 = 1.5;
    double max_speed_m_s = 30.0;       ///< implausible motion is rejected
    double max_yaw_rate_deg_s = 30.0;  ///< implausible rotation is rejected
    /// Extra association radius for a frame whose prior is uncertain (the first motion, after a failure):
    /// the first round then gates at association_radius_m + this; 0 = auto: max_speed_m_s x 1 s.
    double uncertain_prior_radius_m = 0.0;
};

/// Pipeline execution.
struct PipelineConfig {
    int threads = 0;             ///< worker threads; 0 = all cores
    int max_frames_in_flight = 0;  ///< backpressure bound; 0 = auto: 4 x threads
    double map_voxel_m = 0.0;    ///< voxel of map.pcd; 0 = auto: 2 px
};

// ---- Loop closure (issue 16) ----
enum class PlaceDescriptorKind { SpectrumRange, ScanContext };

const char* to_string(PlaceDescriptorKind kind);
/// "spectrum-range" or "scan-context"; throws std::invalid_argument naming the text otherwise.
PlaceDescriptorKind parse_place_descriptor_kind(const std::string& text);

struct PlaceDescriptorConfig {
    /// Default from the comparison in docs/loop-closure.md (Scan Context: the wider margin between revisits and
    /// distractors; the same verified loops).
    PlaceDescriptorKind kind = PlaceDescriptorKind::ScanContext;
    int harmonics = 32;            ///< SpectrumRange: |F_k| for k = 1..harmonics of the LodeStar descriptor
    double range_weight = 1.0;     ///< SpectrumRange: weight of the (unit) range profile against the spectrum
    int rings = 20;                ///< range rings between min_range_m and max_range_m
    int sectors = 60;              ///< ScanContext: azimuth sectors (6 degrees)
    double min_range_m = 150.0;    ///< returns nearer than this are ignored (sea clutter)
    double max_range_m = 0.0;      ///< 0 = the inscribed radius of the image
    int return_threshold = 100;    ///< intensity (0..255) at or above which a pixel counts as a return
};

struct PlaceDatabaseConfig {
    double min_time_gap_s = 60.0;   ///< a candidate is at least this much older than the query
    double min_path_gap_m = 150.0;  ///< and at least this far back along the path
    int candidates = 5;             ///< candidates returned per query, best first
    int kd_neighbours = 16;         ///< kd-tree neighbours fetched (ScanContext re-ranks among them)
    double max_place_distance = 0.0;  ///< candidates with a larger place distance are dropped; 0 = keep all
    int max_surface_points = 1500;  ///< surface points kept per keyframe (evenly subsampled above)
    int rotation_bins = 720;        ///< bins of the stored LodeStar descriptor (0.5 degree)
};

struct LoopVerificationConfig {
    /// Peak-to-side-lobe ratio of the descriptor correlation below which a candidate is not registered. A weak
    /// pre-filter: the registration's evidence below is what rejects wrong loops (1.5 rejected 153 of the 250
    /// candidates of survey-lawnmower, among them most true ones, whose legs are seen ~130 m apart with opposite
    /// headings; docs/loop-closure.md).
    double min_rotation_confidence = 1.1;
    double grid_cell_m = 8.0;                ///< phase-correlation raster cell
    int grid_cells = 256;                    ///< raster side (cells); power of two
    double min_inlier_fraction = 0.6;
    double min_matched_fraction = 0.4;
    double max_residual_m = 0.0;             ///< 0 = auto: the registration's loss scale
    double min_information_ratio = 0.05;
    double max_rotation_disagreement_deg = 5.0;
    double max_correction_m = 25.0;          ///< correction of the odometry allowed at any path gap
    double max_drift_fraction = 0.03;        ///< plus this fraction of the path between the two visits
    double ambiguity_distance_m = 30.0;      ///< passing candidates of one query farther apart: ambiguous
    double min_sigma_m = 0.3;                ///< covariance floor, translation (registration is optimistic)
    double min_sigma_deg = 0.3;              ///< covariance floor, rotation
};

struct PoseGraphConfig {
    double odometry_sigma_per_m = 0.01;       ///< drift model: translation sigma per metre of edge
    double odometry_sigma_deg_per_m = 0.002;  ///< drift model: yaw sigma (deg) per metre of edge
    /// Prior of the switch variables: switching a loop off costs 0.5 / switch_sigma^2 (50 at 0.1), so a loop is
    /// kept when accommodating it raises the odometry's cost by less than that (see docs/loop-closure.md).
    double switch_sigma = 0.1;
    double loop_loss_scale = 10.0;            ///< Cauchy scale of the loop residuals, in sigmas; 0 = no loss
    double min_switch = 0.5;                  ///< loops switched below this are rejected
    bool reject_and_resolve = true;
    int max_iterations = 100;
};

/// Loop closure (docs/loop-closure.md): place keyframes, candidate retrieval, verification, the pose graph.
/// The stage parts above are used as they are by src/stages (place_descriptor, place_database,
/// loop_verification, pose_graph); this adds what the pipeline decides.
struct LoopClosureConfig {
    bool enabled = true;               ///< --loop-closure on|off
    /// A place keyframe every this much path travelled by the odometry (40 m: better than 45-60 m on the
    /// simulated voyage, docs/loop-closure.md).
    double keyframe_spacing_m = 40.0;
    /// A place keyframe whose returns cover less than this fraction of the descriptor's annulus (open sea) is not
    /// kept: it could only be rejected.
    double min_return_fraction = 0.002;
    /// A candidate is a revisit only when the odometry travelled at least this many times the straight-line
    /// distance between the two keyframes (their odometry positions) to get from one to the other: a keyframe
    /// further back on a straight passage still overlaps the present but is not a place come back to (it is
    /// rejected as "not a revisit" without verification). 0 = every candidate is verified.
    double min_revisit_ratio = 3.0;
    /// Covariance of an odometry edge between consecutive place keyframes before the pose graph's drift model
    /// (PoseGraphConfig) is added: the registrations' local fit, composed over the edge.
    double odometry_sigma_m = 0.05;
    double odometry_sigma_deg = 0.05;
    PlaceDescriptorConfig place;
    PlaceDatabaseConfig database;
    LoopVerificationConfig verification;
    PoseGraphConfig pose_graph;
};

/// Everything, with defaults. `preset` names the radar preset it started from.
struct Config {
    std::string preset = "simulator";
    DescriptorConfig descriptor;
    FeatureConfig features;
    OverlapConfig overlap;
    SurfaceConfig surface;
    RegistrationConfig registration;
    PipelineConfig pipeline;
    LoopClosureConfig loop_closure;
};

/// A preset for a radar type: "simulator", "pohang", "oxford". Throws std::invalid_argument otherwise.
Config preset_config(const std::string& name);

/// Fills every auto (0) field from the radar metadata. Idempotent.
Config resolve(const Config& config, const RadarMeta& meta);

const char* to_string(FeatureMode mode);
const char* to_string(CostType cost);
const char* to_string(LossType loss);
const char* to_string(SolverType solver);
const char* to_string(ContourRcs rcs);
/// Parsers throw std::invalid_argument naming the bad value.
FeatureMode parse_feature_mode(const std::string& text);
CostType parse_cost_type(const std::string& text);
LossType parse_loss_type(const std::string& text);
SolverType parse_solver_type(const std::string& text);
ContourRcs parse_contour_rcs(const std::string& text);

}  // namespace lodestar
