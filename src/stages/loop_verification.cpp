#include "stages/loop_verification.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace lodestar {

namespace {

DescriptorConfig rotation_config(const LoopVerificationConfig& c) {
    DescriptorConfig d;
    d.min_confidence = c.min_rotation_confidence;
    d.max_rotation_deg = 180.0;  // a revisit may come from any heading
    return d;
}

Descriptor as_descriptor(const std::vector<float>& reduced) {
    Descriptor d;
    d.ray_sum.assign(reduced.begin(), reduced.end());
    return d;
}

}  // namespace

const char* to_string(LoopVerification::Decision decision) {
    return decision == LoopVerification::Decision::Accepted ? "accepted" : "rejected";
}

Eigen::Matrix3d registration_covariance(const RegistrationResult& r, double min_sigma_m, double min_sigma_rad) {
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    const double weight_sum = r.information(0, 0) + r.information(1, 1);  // sum of weights (unit normals)
    const double length = r.information_length_m > 0.0 ? r.information_length_m : 1.0;
    if (weight_sum > 0.0 && std::isfinite(weight_sum)) {
        // The information is over u = (x, y, L theta); over (x, y, theta) it is D H D with D = diag(1, 1, L)
        // (d u / d theta = L), so var(theta) = var(L theta) / L^2.
        const Eigen::Vector3d d(1.0, 1.0, length);
        const Eigen::Matrix3d H = d.asDiagonal() * r.information * d.asDiagonal();
        const double sigma2 = std::max(2.0 * r.final_cost / weight_sum, 0.0);
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
        const double lambda_max = std::max(eig.eigenvalues()(2), 1e-300);
        Eigen::Vector3d inv;
        for (int i = 0; i < 3; ++i) {
            const double l = eig.eigenvalues()(i);
            inv(i) = l > 1e-9 * lambda_max ? sigma2 / l : 1e6;
        }
        cov = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
        cov = cov.cwiseMin(1e6).cwiseMax(-1e6);
    } else {
        cov = Eigen::Matrix3d::Identity() * 1e6;
    }
    cov(0, 0) += min_sigma_m * min_sigma_m;
    cov(1, 1) += min_sigma_m * min_sigma_m;
    cov(2, 2) += min_sigma_rad * min_sigma_rad;
    return cov;
}

LoopVerifier::LoopVerifier(const LoopVerificationConfig& config, const RegistrationConfig& registration,
                           double surface_radius_m, int rotation_bins)
    : config_(config),
      registration_(registration),
      surface_radius_m_(surface_radius_m),
      correlator_(rotation_bins, rotation_config(config)) {
    if (!(registration.association_radius_m > 0.0) || !(registration.loss_scale_m > 0.0) || !(surface_radius_m > 0.0))
        throw std::invalid_argument("loop verification: the registration settings are not resolved");
    if (!(config.grid_cell_m > 0.0) || config.grid_cells < 16 || (config.grid_cells & (config.grid_cells - 1)) != 0)
        throw std::invalid_argument("loop verification: need grid_cell_m > 0 and grid_cells a power of two >= 16");
    if (!(config.ambiguity_distance_m > 0.0) || !(config.max_correction_m >= 0.0) || !(config.max_drift_fraction >= 0.0))
        throw std::invalid_argument("loop verification: ambiguity_distance_m > 0, max_correction_m and "
                                    "max_drift_fraction >= 0 required");
    if (config_.max_residual_m <= 0.0) config_.max_residual_m = registration.loss_scale_m;
}

Eigen::Vector2d LoopVerifier::translation_by_phase_correlation(const std::vector<SurfacePoint>& query_body,
                                                               const std::vector<SurfacePoint>& candidate_body,
                                                               double yaw, double& response) const {
    const int n = config_.grid_cells;
    const double cell = config_.grid_cell_m, half = 0.5 * n;
    auto rasterise = [&](const std::vector<SurfacePoint>& points, const Pose2& T) {
        cv::Mat grid(n, n, CV_32FC1, cv::Scalar(0));
        for (const SurfacePoint& p : points) {
            const Eigen::Vector2d q = T * p.mean;
            const int col = static_cast<int>(std::floor(q.x() / cell + half));
            const int row = static_cast<int>(std::floor(q.y() / cell + half));
            if (col < 0 || row < 0 || col >= n || row >= n) continue;
            grid.at<float>(row, col) += 1.0f;
        }
        cv::GaussianBlur(grid, grid, cv::Size(5, 5), 1.0);
        return grid;
    };
    const cv::Mat rotated_query = rasterise(query_body, Pose2{0.0, 0.0, yaw});
    const cv::Mat candidate = rasterise(candidate_body, Pose2{});
    // phaseCorrelate(a, b) returns the shift d with b(x) ~ a(x - d): here candidate = rotated query + t.
    const cv::Point2d shift = cv::phaseCorrelate(rotated_query, candidate, cv::noArray(), &response);
    return {shift.x * cell, shift.y * cell};
}

LoopVerification LoopVerifier::verify(const PlaceKeyframe& query, const PlaceKeyframe& candidate,
                                      double place_distance) const {
    LoopVerification v;
    v.query_seq = query.seq;
    v.candidate_seq = candidate.seq;
    v.place_distance = place_distance;
    auto reject = [&](std::string why) {
        v.decision = LoopVerification::Decision::Rejected;
        v.reason = std::move(why);
        return v;
    };
    if (static_cast<int>(query.rotation_descriptor.size()) != correlator_.bins() ||
        static_cast<int>(candidate.rotation_descriptor.size()) != correlator_.bins())
        return reject("rotation descriptors of the wrong length");

    // 1. Rotation from the LodeStar correlation (Eq. 2): prev = candidate, curr = query gives T_c_q.yaw.
    const RotationEstimate rotation = correlator_.correlate(correlator_.spectrum(as_descriptor(candidate.rotation_descriptor)),
                                                            correlator_.spectrum(as_descriptor(query.rotation_descriptor)));
    v.theta_L_rad = rotation.theta_rad;
    v.rotation_confidence = rotation.confidence;
    v.T_candidate_query = Pose2{0.0, 0.0, rotation.theta_rad};
    if (!rotation.valid) return reject(fmt::format("rotation confidence {:.2f} below {:.2f}", rotation.confidence,
                                                   config_.min_rotation_confidence));

    // 2. Translation by phase correlation.
    const std::vector<SurfacePoint> query_points = query.surface_points();
    const std::vector<SurfacePoint> candidate_points = candidate.surface_points();
    if (static_cast<int>(query_points.size()) < registration_.min_correspondences ||
        static_cast<int>(candidate_points.size()) < registration_.min_correspondences)
        return reject("too few surface points");
    double response = 0.0;
    const Eigen::Vector2d t = translation_by_phase_correlation(query_points, candidate_points, rotation.theta_rad, response);
    const Pose2 guess{t.x(), t.y(), rotation.theta_rad};
    v.T_candidate_query = guess;

    // 3. Registration of q to c, from the guess.
    Submap target(1, surface_radius_m_);
    target.add(candidate_points, Pose2{});
    const RegistrationResult r = register_scan(query_points, target, guess, registration_, 2.0 * config_.grid_cell_m);
    v.correspondences = r.correspondences;
    v.inlier_fraction = r.inlier_fraction;
    v.matched_fraction = r.matched_fraction;
    v.information_ratio = r.information_ratio;
    const double weight_sum = r.information(0, 0) + r.information(1, 1);
    v.residual_m = weight_sum > 0.0 ? std::sqrt(std::max(2.0 * r.final_cost / weight_sum, 0.0)) : 0.0;
    if (!r.success) return reject("registration: " + r.failure);
    v.registered = true;
    v.T_candidate_query = r.T_world_body;
    v.covariance = registration_covariance(r, config_.min_sigma_m, deg_to_rad(config_.min_sigma_deg));

    // The correction the loop implies on the odometry pose of q.
    const Pose2 T_world_q_loop = candidate.T_world_body * v.T_candidate_query;
    v.correction_m = (query.T_world_body.inverse() * T_world_q_loop).distance();

    // 4. Evidence.
    if (v.inlier_fraction < config_.min_inlier_fraction)
        return reject(fmt::format("inlier fraction {:.2f} below {:.2f}", v.inlier_fraction, config_.min_inlier_fraction));
    if (v.matched_fraction < config_.min_matched_fraction)
        return reject(fmt::format("matched fraction {:.2f} below {:.2f}", v.matched_fraction, config_.min_matched_fraction));
    if (v.residual_m > config_.max_residual_m)
        return reject(fmt::format("residual {:.2f} m above {:.2f} m", v.residual_m, config_.max_residual_m));
    if (v.information_ratio < config_.min_information_ratio)
        return reject(fmt::format("information ratio {:.3f} below {:.3f}", v.information_ratio,
                                  config_.min_information_ratio));
    const double disagreement = std::abs(wrap_angle(v.T_candidate_query.yaw - rotation.theta_rad));
    if (disagreement > deg_to_rad(config_.max_rotation_disagreement_deg))
        return reject(fmt::format("registered yaw {:.1f} deg from the descriptor rotation", rad_to_deg(disagreement)));
    const double allowed = config_.max_correction_m + config_.max_drift_fraction * std::abs(query.path_m - candidate.path_m);
    if (v.correction_m > allowed)
        return reject(fmt::format("correction {:.1f} m exceeds the possible drift {:.1f} m", v.correction_m, allowed));
    v.decision = LoopVerification::Decision::Accepted;
    v.reason = "accepted";
    return v;
}

std::vector<LoopVerification> LoopVerifier::verify_candidates(const PlaceDatabase& database, const PlaceKeyframe& query,
                                                              std::size_t query_index,
                                                              const std::vector<PlaceCandidate>& candidates) const {
    std::vector<LoopVerification> out;
    out.reserve(candidates.size());
    for (const PlaceCandidate& c : candidates) {
        LoopVerification v = verify(query, database.keyframe(c.index), c.place_distance);
        v.query_index = query_index;
        v.candidate_index = c.index;
        out.push_back(std::move(v));
    }
    // 5. Consistency: the passing candidates must agree on where q is.
    std::vector<std::size_t> passing;
    for (std::size_t i = 0; i < out.size(); ++i)
        if (out[i].passed()) passing.push_back(i);
    if (passing.empty()) return out;
    auto implied = [&](std::size_t i) {
        return (database.keyframe(out[i].candidate_index).T_world_body * out[i].T_candidate_query).translation();
    };
    double spread = 0.0;
    for (std::size_t a = 0; a < passing.size(); ++a)
        for (std::size_t b = a + 1; b < passing.size(); ++b)
            spread = std::max(spread, (implied(passing[a]) - implied(passing[b])).norm());
    if (spread > config_.ambiguity_distance_m) {
        for (std::size_t i : passing) {
            out[i].decision = LoopVerification::Decision::Rejected;
            out[i].reason = fmt::format("ambiguous: {} passing candidates imply places {:.0f} m apart", passing.size(),
                                        spread);
        }
        return out;
    }
    std::size_t best = passing.front();
    for (std::size_t i : passing)
        if (out[i].inlier_fraction * out[i].correspondences > out[best].inlier_fraction * out[best].correspondences)
            best = i;
    for (std::size_t i : passing)
        if (i != best) {
            out[i].decision = LoopVerification::Decision::Rejected;
            out[i].reason = fmt::format("redundant: consistent with the accepted candidate {}", out[best].candidate_seq);
        }
    return out;
}

}  // namespace lodestar
