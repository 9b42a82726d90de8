#pragma once
// Geometric verification of loop-closure candidates (docs/loop-closure.md).
//
// For a query keyframe q and a candidate keyframe c from the place database:
// 1. Rotation: the circular cross-correlation (paper Eq. 2) of the two visits' LodeStar descriptors (Eq. 1,
//    kept reduced to PlaceDatabaseConfig::rotation_bins bins) gives theta_L, the yaw of q relative to c
//    (T_c_q.yaw), whatever the headings of the two visits; its peak-to-side-lobe confidence must reach
//    min_rotation_confidence.
// 2. Translation: both keyframes' surface points are rasterised (cells of grid_cell_m, q's rotated by theta_L)
//    and phase-correlated; the peak is the translation of T_c_q to within a cell or two. This is what makes a
//    loop independent of the odometry's drift.
// 3. Registration: the project's scan registration (register_scan, Eqs. 4-6) of q's surface points to c's,
//    started from (translation, theta_L), with the odometry's resolved registration settings.
// 4. Evidence, all required: registration success (not degenerate), inlier fraction >= min_inlier_fraction,
//    matched fraction >= min_matched_fraction, residual <= max_residual_m, information ratio
//    >= min_information_ratio, the registered yaw within max_rotation_disagreement_deg of theta_L, and the
//    correction the loop implies on the odometry pose of q within max_correction_m + max_drift_fraction x the
//    path travelled between the visits (a loop asking for more correction than the odometry can have drifted
//    is an alias).
// 5. Consistency with the neighbouring candidates (`verify_candidates`): every candidate of a query is
//    verified; if two that pass imply poses of q (in the odometry's world frame, T_world_c x T_c_q) farther
//    apart than ambiguity_distance_m, the place is ambiguous (repeated piers, a row of identical buoys) and
//    every candidate of that query is rejected. Otherwise the passing candidate with the most inliers is
//    accepted and the other passing ones are reported as "redundant".
//
// The accepted relative pose T_c_q comes with a covariance from the registration's point-to-line information
// (`registration_covariance`).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"
#include "stages/descriptor.hpp"
#include "stages/place_database.hpp"
#include "stages/registration.hpp"

namespace lodestar {


/// One candidate's verification and the decision, as written to loops.csv.
struct LoopVerification {
    enum class Decision { Accepted, Rejected };
    std::size_t query_index = 0, candidate_index = 0;  ///< database indices
    std::uint64_t query_seq = 0, candidate_seq = 0;
    double place_distance = 0.0;
    double theta_L_rad = 0.0;            ///< descriptor rotation, T_c_q.yaw
    double rotation_confidence = 0.0;
    Pose2 T_candidate_query;             ///< the registered relative pose (the initial guess when not registered)
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  ///< of (x, y, yaw) of T_candidate_query
    bool registered = false;             ///< the registration converged and passed its own checks
    double inlier_fraction = 0.0, matched_fraction = 0.0, residual_m = 0.0, information_ratio = 0.0;
    int correspondences = 0;
    double correction_m = 0.0;           ///< |correction| the loop implies on the odometry pose of q
    Decision decision = Decision::Rejected;
    std::string reason;                  ///< "accepted", or why not
    bool passed() const { return decision == Decision::Accepted; }
};

const char* to_string(LoopVerification::Decision decision);

/// Covariance of (x, y, yaw) of a registration's solution: sigma^2 (D H D)^-1 with H the point-to-line
/// information over (x, y, L theta), D = diag(1, 1, L) (d(L theta)/d theta = L, so var(theta) = var(L theta) / L^2),
/// sigma^2 the residual variance per unit weight (2 final_cost / sum of weights), plus the floors min_sigma_m^2,
/// min_sigma_rad^2 on the diagonal. An ill-conditioned H gives a large (1e6) variance along its weak directions,
/// never a non-finite one.
Eigen::Matrix3d registration_covariance(const RegistrationResult& r, double min_sigma_m, double min_sigma_rad);

class LoopVerifier {
public:
    /// `registration` and `surface_radius_m` are the odometry's resolved settings (register_scan, Submap cell);
    /// `rotation_bins` is PlaceDatabaseConfig::rotation_bins. Throws std::invalid_argument on a bad configuration.
    LoopVerifier(const LoopVerificationConfig& config, const RegistrationConfig& registration,
                 double surface_radius_m, int rotation_bins);

    /// Steps 1-4 for one pair (no consistency check): decision Accepted means "passes on its own".
    LoopVerification verify(const PlaceKeyframe& query, const PlaceKeyframe& candidate, double place_distance = 0.0) const;

    /// Every candidate of `query` (database indices from PlaceDatabase::query), then step 5: at most one is
    /// Accepted. The result has one entry per candidate, in the given order, with query_index set to
    /// `query_index` (the query's index in the database, or any label when it is not in it).
    std::vector<LoopVerification> verify_candidates(const PlaceDatabase& database, const PlaceKeyframe& query,
                                                    std::size_t query_index,
                                                    const std::vector<PlaceCandidate>& candidates) const;

    const LoopVerificationConfig& config() const { return config_; }

private:
    /// Translation of T_c_q by phase correlation of the rasterised points (q's rotated by yaw); `response`
    /// receives the peak's strength.
    Eigen::Vector2d translation_by_phase_correlation(const std::vector<SurfacePoint>& query_body,
                                                     const std::vector<SurfacePoint>& candidate_body, double yaw,
                                                     double& response) const;
    LoopVerificationConfig config_;
    RegistrationConfig registration_;
    double surface_radius_m_;
    DescriptorCorrelator correlator_;
};

}  // namespace lodestar
