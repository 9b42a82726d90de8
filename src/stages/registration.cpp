#include "stages/registration.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>

namespace lodestar {

// ---------------------------------------------------------------------------------------------------------------
// Nearest-neighbour grid of one keyframe

std::int64_t SurfaceIndex::key_of(std::int32_t ix, std::int32_t iy) const {
    return (static_cast<std::int64_t>(ix) << 32) | static_cast<std::uint32_t>(iy);
}

SurfaceIndex::SurfaceIndex(std::vector<SurfacePoint> points_world, double cell_size_m)
    : cell_size_(cell_size_m > 0.0 ? cell_size_m : 1.0) {
    auto key_of_point = [&](const SurfacePoint& p) {
        return key_of(static_cast<std::int32_t>(std::floor(p.mean.x() / cell_size_)),
                      static_cast<std::int32_t>(std::floor(p.mean.y() / cell_size_)));
    };
    std::stable_sort(points_world.begin(), points_world.end(),
                     [&](const SurfacePoint& a, const SurfacePoint& b) { return key_of_point(a) < key_of_point(b); });
    points_ = std::move(points_world);
    for (std::size_t i = 0; i < points_.size(); ++i) {
        const std::int64_t k = key_of_point(points_[i]);
        if (keys_.empty() || keys_.back() != k) {
            keys_.push_back(k);
            begin_.push_back(i);
        }
    }
    begin_.push_back(points_.size());
}

int SurfaceIndex::nearest(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double radius_m,
                          double min_normal_cos) const {
    const auto x0 = static_cast<std::int32_t>(std::floor((p.x() - radius_m) / cell_size_));
    const auto x1 = static_cast<std::int32_t>(std::floor((p.x() + radius_m) / cell_size_));
    const auto y0 = static_cast<std::int32_t>(std::floor((p.y() - radius_m) / cell_size_));
    const auto y1 = static_cast<std::int32_t>(std::floor((p.y() + radius_m) / cell_size_));
    int best = -1;
    double best_d2 = radius_m * radius_m;
    for (std::int32_t ix = x0; ix <= x1; ++ix) {
        // Cells of one column are contiguous in key order: one binary search per column.
        auto it = std::lower_bound(keys_.begin(), keys_.end(), key_of(ix, y0));
        for (; it != keys_.end() && *it <= key_of(ix, y1); ++it) {
            const std::size_t cell = static_cast<std::size_t>(it - keys_.begin());
            for (std::size_t i = begin_[cell]; i < begin_[cell + 1]; ++i) {
                const SurfacePoint& q = points_[i];
                const double d2 = (q.mean - p).squaredNorm();
                if (d2 < best_d2 && q.normal.dot(normal) >= min_normal_cos) {
                    best_d2 = d2;
                    best = static_cast<int>(i);
                }
            }
        }
    }
    return best;
}

void Submap::add(std::vector<SurfacePoint> points_world, const Pose2& T_world_keyframe) {
    keyframes_.emplace_back(std::move(points_world), cell_size_);
    poses_.push_back(T_world_keyframe);
    while (static_cast<int>(keyframes_.size()) > std::max(max_keyframes_, 1)) {
        keyframes_.pop_front();
        poses_.pop_front();
    }
}

void Submap::replace_oldest(std::vector<SurfacePoint> points_world) {
    if (!keyframes_.empty()) keyframes_.front() = SurfaceIndex(std::move(points_world), cell_size_);
}

namespace {

// ---------------------------------------------------------------------------------------------------------------
// Association and weights

struct Match {
    const SurfacePoint* source = nullptr;  ///< body frame
    const SurfacePoint* target = nullptr;  ///< world frame
    double weight = 1.0;                   ///< alpha of Eq. 6
};

/// CFEAR similarity of two positive quantities: 2 min / (a + b), in [0, 1].
double similarity(double a, double b) { return (a + b) > 0.0 ? 2.0 * std::min(a, b) / (a + b) : 0.0; }

/// Eq. 6: the CFEAR combined weight Sim(point counts) + max(n_s . n_t, 0) + Sim(planarity), in [0, 3].
double similarity_weight(const SurfacePoint& source, const Eigen::Vector2d& source_normal_world,
                         const SurfacePoint& target) {
    return similarity(source.point_count, target.point_count) +
           std::max(source_normal_world.dot(target.normal), 0.0) + similarity(source.planarity, target.planarity);
}

std::vector<Match> associate(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                             const Pose2& T_world_body, double radius_m, const RegistrationConfig& config) {
    const double min_cos = std::cos(deg_to_rad(config.max_normal_angle_deg));
    const Eigen::Matrix2d R = T_world_body.rotation();
    std::vector<Match> matches;
    matches.reserve(source_body.size() * submap.size());
    for (std::size_t k = 0; k < submap.size(); ++k) {
        const SurfaceIndex& keyframe = submap.keyframe(k);
        for (const SurfacePoint& s : source_body) {
            const Eigen::Vector2d p = T_world_body * s.mean;
            const Eigen::Vector2d n = R * s.normal;
            const int j = keyframe.nearest(p, n, radius_m, min_cos);
            if (j < 0) continue;
            const SurfacePoint& t = keyframe.points()[static_cast<std::size_t>(j)];
            matches.push_back({&s, &t, config.similarity_weight ? similarity_weight(s, n, t) : 1.0});
        }
    }
    return matches;
}

// ---------------------------------------------------------------------------------------------------------------
// Residuals (pose = (x, y, theta) of T_world_body)

template <typename T>
Eigen::Matrix<T, 2, 1> to_world(const T* pose, const Eigen::Vector2d& p_body) {
    const T c = ceres::cos(pose[2]), s = ceres::sin(pose[2]);
    return {c * p_body.x() - s * p_body.y() + pose[0], s * p_body.x() + c * p_body.y() + pose[1]};
}

/// n_t . (T p_s - mu_t): distance to the target's tangent line.
struct PointToLineResidual {
    Eigen::Vector2d source, target, normal;
    template <typename T>
    bool operator()(const T* pose, T* residual) const {
        const Eigen::Matrix<T, 2, 1> p = to_world(pose, source);
        residual[0] = normal.x() * (p.x() - target.x()) + normal.y() * (p.y() - target.y());
        return true;
    }
};

/// T p_s - mu_t (Eq. 4).
struct PointToPointResidual {
    Eigen::Vector2d source, target;
    template <typename T>
    bool operator()(const T* pose, T* residual) const {
        const Eigen::Matrix<T, 2, 1> p = to_world(pose, source);
        residual[0] = p.x() - target.x();
        residual[1] = p.y() - target.y();
        return true;
    }
};

/// W (T p_s - mu_t) with W = sigma_min C^(-1/2): the Mahalanobis distance to the target's distribution,
/// expressed in metres along its normal (so the loss scale keeps its metric meaning).
struct PointToDistributionResidual {
    Eigen::Vector2d source, target;
    Eigen::Matrix2d whitening;
    template <typename T>
    bool operator()(const T* pose, T* residual) const {
        const Eigen::Matrix<T, 2, 1> p = to_world(pose, source);
        const T dx = p.x() - target.x(), dy = p.y() - target.y();
        residual[0] = whitening(0, 0) * dx + whitening(0, 1) * dy;
        residual[1] = whitening(1, 0) * dx + whitening(1, 1) * dy;
        return true;
    }
};

Eigen::Matrix2d distribution_whitening(const Eigen::Matrix2d& covariance, double regularisation_m2) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(covariance + regularisation_m2 * Eigen::Matrix2d::Identity());
    const Eigen::Vector2d lambda = eig.eigenvalues().cwiseMax(regularisation_m2);
    const Eigen::Vector2d scale = (lambda(0) / lambda.array()).sqrt().matrix();
    return eig.eigenvectors() * scale.asDiagonal() * eig.eigenvectors().transpose();
}

ceres::CostFunction* make_cost(const Match& m, const RegistrationConfig& config) {
    switch (config.cost) {
        case CostType::PointToLine:
            return new ceres::AutoDiffCostFunction<PointToLineResidual, 1, 3>(
                new PointToLineResidual{m.source->mean, m.target->mean, m.target->normal});
        case CostType::PointToPoint:
            return new ceres::AutoDiffCostFunction<PointToPointResidual, 2, 3>(
                new PointToPointResidual{m.source->mean, m.target->mean});
        case CostType::PointToDistribution: {
            const double regularisation = 0.25 * config.loss_scale_m * config.loss_scale_m;
            return new ceres::AutoDiffCostFunction<PointToDistributionResidual, 2, 3>(
                new PointToDistributionResidual{m.source->mean, m.target->mean,
                                                distribution_whitening(m.target->covariance, regularisation)});
        }
    }
    return nullptr;
}

/// Residual norm of a match at a pose, metres (the quantity the loss sees).
double residual_norm(const Match& m, const RegistrationConfig& config, const double* pose) {
    const std::unique_ptr<ceres::CostFunction> cost(make_cost(m, config));
    double r[2] = {0.0, 0.0};
    const double* parameters[] = {pose};
    cost->Evaluate(parameters, r, nullptr);
    return std::hypot(r[0], cost->num_residuals() > 1 ? r[1] : 0.0);
}

/// Robust loss rho of Eq. 5 on the squared residual (Ceres convention), scale in metres; nullptr = none.
std::unique_ptr<ceres::LossFunction> make_loss(LossType type, double scale_m) {
    switch (type) {
        case LossType::Cauchy: return std::make_unique<ceres::CauchyLoss>(scale_m);
        case LossType::Huber: return std::make_unique<ceres::HuberLoss>(scale_m);
        case LossType::None: return nullptr;
    }
    return nullptr;
}

// ---------------------------------------------------------------------------------------------------------------
// One round: a Ceres problem over the pose with the round's matches

struct RoundResult {
    double cost = 0.0;
    int iterations = 0;
    bool usable = false;
};

RoundResult solve_round(const std::vector<Match>& matches, const RegistrationConfig& config, double* pose) {
    const std::unique_ptr<ceres::LossFunction> loss = make_loss(config.loss, config.loss_scale_m);
    std::deque<ceres::ScaledLoss> scaled_losses;  // outlive the problem, which does not own them
    ceres::Problem::Options problem_options;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.disable_all_safety_checks = true;
    ceres::Problem problem(problem_options);  // owns the cost functions
    for (const Match& m : matches) {
        // alpha of Eq. 6 scales the robust loss of each residual.
        scaled_losses.emplace_back(loss.get(), m.weight, ceres::DO_NOT_TAKE_OWNERSHIP);
        problem.AddResidualBlock(make_cost(m, config), &scaled_losses.back(), pose);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // 3 parameters: a 3 x 3 normal matrix
    options.minimizer_type = ceres::TRUST_REGION;
    options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    options.max_num_iterations = config.max_solver_iterations;
    options.num_threads = 1;
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    return {summary.final_cost, static_cast<int>(summary.iterations.size()), summary.IsSolutionUsable()};
}

// ---------------------------------------------------------------------------------------------------------------
// Conditioning of the solution

/// Point-to-line information over (x, y, L theta), whatever residual was optimised: a straight coast
/// constrains neither the along-coast translation nor, with point-to-point, anything the association can see.
void fill_information(const std::vector<Match>& matches, const Pose2& T_world_body, RegistrationResult& out) {
    const Eigen::Matrix2d R = T_world_body.rotation();
    double sum_range2 = 0.0;
    for (const Match& m : matches) sum_range2 += m.source->mean.squaredNorm();
    const double length = matches.empty() ? 1.0 : std::max(std::sqrt(sum_range2 / matches.size()), 1e-6);
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (const Match& m : matches) {
        const Eigen::Vector2d rp = R * m.source->mean;
        const Eigen::Vector2d d_theta(-rp.y(), rp.x());
        const Eigen::Vector3d J(m.target->normal.x(), m.target->normal.y(), m.target->normal.dot(d_theta) / length);
        H += m.weight * J * J.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
    const double lambda_max = eig.eigenvalues()(2);
    out.information = H;
    out.information_length_m = length;
    out.information_ratio = lambda_max > 0.0 ? std::max(eig.eigenvalues()(0), 0.0) / lambda_max : 0.0;
}

double inlier_fraction(const std::vector<Match>& matches, const RegistrationConfig& config, const double* pose) {
    if (matches.empty()) return 0.0;
    int inliers = 0;
    for (const Match& m : matches) inliers += residual_norm(m, config, pose) < config.loss_scale_m ? 1 : 0;
    return static_cast<double>(inliers) / static_cast<double>(matches.size());
}

/// Fraction of the source points with at least one match (matches are grouped by keyframe, in source order).
double matched_fraction(const std::vector<Match>& matches, std::size_t source_count) {
    if (source_count == 0) return 0.0;
    std::vector<const SurfacePoint*> sources;
    sources.reserve(matches.size());
    for (const Match& m : matches) sources.push_back(m.source);
    std::sort(sources.begin(), sources.end());
    const auto distinct = std::unique(sources.begin(), sources.end()) - sources.begin();
    return static_cast<double>(distinct) / static_cast<double>(source_count);
}

/// Association gate of a round: the first round at association_radius + extra, halving down to half the
/// association radius (CFEAR: 2 r then r).
double round_radius(int round, const RegistrationConfig& config, double extra_first_radius_m) {
    const double final_radius = 0.5 * config.association_radius_m;
    const double first = config.association_radius_m + std::max(extra_first_radius_m, 0.0);
    return std::max(final_radius, first * std::pow(0.5, round));
}

/// While the gate is wider than the normal first round (an uncertain guess), the loss scale grows with the gate
/// and the residual is point-to-line whatever the configured one: point-to-point ICP converges only linearly
/// from far away, point-to-line captures large offsets in a few rounds. The configured residual then refines.
RegistrationConfig config_of_round(const RegistrationConfig& config, double radius_m) {
    RegistrationConfig c = config;
    if (radius_m > config.association_radius_m) {
        c.loss_scale_m = config.loss_scale_m * radius_m / config.association_radius_m;
        c.cost = CostType::PointToLine;
    }
    return c;
}

Pose2 to_pose(const double* x) { return {x[0], x[1], wrap_angle(x[2])}; }

/// Pose step between rounds below which the registration has converged.
bool step_converged(const Pose2& a, const Pose2& b, const RegistrationConfig& config) {
    const double translation_tolerance = 1e-3 * config.association_radius_m;
    const double rotation_tolerance = 1e-4;
    return std::hypot(a.x - b.x, a.y - b.y) < translation_tolerance &&
           std::abs(wrap_angle(a.yaw - b.yaw)) < rotation_tolerance;
}

/// Pose step at the end that is still "almost converged" (an association flipping between two neighbours).
bool step_settled(const Pose2& a, const Pose2& b, const RegistrationConfig& config) {
    return std::hypot(a.x - b.x, a.y - b.y) < 0.05 * config.association_radius_m &&
           std::abs(wrap_angle(a.yaw - b.yaw)) < deg_to_rad(0.2);
}

RegistrationResult failed(const Pose2& guess, std::string why, RegistrationResult partial = {}) {
    partial.T_world_body = guess;
    partial.success = false;
    partial.failure = std::move(why);
    return partial;
}

}  // namespace

RegistrationResult register_scan(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                                 const Pose2& T_world_body_guess, const RegistrationConfig& config,
                                 double extra_first_radius_m) {
    if (submap.empty()) return failed(T_world_body_guess, "empty submap");
    if (static_cast<int>(source_body.size()) < config.min_correspondences)
        return failed(T_world_body_guess, fmt::format("only {} surface points", source_body.size()));

    RegistrationResult result;
    double pose[3] = {T_world_body_guess.x, T_world_body_guess.y, T_world_body_guess.yaw};
    std::vector<Match> matches;
    bool converged = false;
    Pose2 previous = T_world_body_guess;
    const int max_rounds = std::max(config.max_rounds, 1);
    for (int round = 0; round < max_rounds && !converged; ++round) {
        const double radius = round_radius(round, config, extra_first_radius_m);
        const RegistrationConfig round_config = config_of_round(config, radius);
        matches = associate(source_body, submap, to_pose(pose), radius, config);
        result.rounds = round + 1;
        result.correspondences = static_cast<int>(matches.size());
        if (result.correspondences < config.min_correspondences)
            return failed(T_world_body_guess,
                          fmt::format("{} correspondences in round {}", result.correspondences, round + 1), result);
        const RoundResult solved = solve_round(matches, round_config, pose);
        result.final_cost = solved.cost;
        result.solver_iterations += solved.iterations;
        if (!solved.usable) return failed(T_world_body_guess, "solver failed", result);
        const Pose2 current = to_pose(pose);
        const bool gate_final = radius <= 0.5 * config.association_radius_m;
        converged = gate_final && round + 1 >= config.min_rounds && step_converged(previous, current, config);
        if (round + 1 == max_rounds && !converged && !step_settled(previous, current, config))
            return failed(T_world_body_guess, fmt::format("no convergence in {} rounds", max_rounds), result);
        previous = current;
    }

    result.T_world_body = to_pose(pose);
    // The final association at the solution decides consistency and conditioning.
    matches = associate(source_body, submap, result.T_world_body, 0.5 * config.association_radius_m, config);
    result.correspondences = static_cast<int>(matches.size());
    if (result.correspondences < config.min_correspondences)
        return failed(T_world_body_guess, fmt::format("{} correspondences at the solution", matches.size()), result);
    result.matched_fraction = matched_fraction(matches, source_body.size());
    if (result.matched_fraction < config.min_matched_fraction)
        return failed(T_world_body_guess, fmt::format("only {:.0f}% of the surface points matched",
                                                      100.0 * result.matched_fraction), result);
    result.inlier_fraction = inlier_fraction(matches, config, pose);
    if (result.inlier_fraction < config.min_inlier_fraction)
        return failed(T_world_body_guess, fmt::format("inlier fraction {:.2f}", result.inlier_fraction), result);
    const Pose2 correction = T_world_body_guess.inverse() * result.T_world_body;
    // The solver may legitimately walk beyond the first gate across rounds, but not arbitrarily far.
    const double max_correction = 2.0 * (config.association_radius_m + std::max(extra_first_radius_m, 0.0));
    if (correction.distance() > max_correction)
        return failed(T_world_body_guess,
                      fmt::format("implausible correction {:.1f} m from the guess", correction.distance()), result);
    fill_information(matches, result.T_world_body, result);
    if (result.information_ratio < config.min_information_ratio) {
        result.degenerate = true;
        result.failure = fmt::format("degenerate geometry (information ratio {:.2g})", result.information_ratio);
        return result;
    }
    result.success = true;
    return result;
}

Pose2 constrained_solution(const Pose2& guess, const RegistrationResult& result, double min_ratio) {
    // Work in the scaled coordinates (x, y, L theta) of the information matrix.
    const double L = result.information_length_m;
    const Eigen::Vector3d delta(result.T_world_body.x - guess.x, result.T_world_body.y - guess.y,
                                L * wrap_angle(result.T_world_body.yaw - guess.yaw));
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(result.information);
    const double lambda_max = eig.eigenvalues()(2);
    Eigen::Vector3d kept = Eigen::Vector3d::Zero();
    for (int i = 0; i < 3; ++i) {
        if (lambda_max > 0.0 && eig.eigenvalues()(i) >= min_ratio * lambda_max) {
            const Eigen::Vector3d v = eig.eigenvectors().col(i);
            kept += v * v.dot(delta);
        }
    }
    return {guess.x + kept.x(), guess.y + kept.y(), wrap_angle(guess.yaw + kept.z() / L)};
}

std::string describe(const RegistrationConfig& c) {
    return fmt::format(
        "residual {}, loss {} (scale {:.2f} m), weight {}, association {:.2f} m then {:.2f} m, normals within "
        "{:.0f} deg, rounds {}..{}, LM <= {} iterations, submap {} keyframes ({:.1f} m / {:.1f} deg), degenerate "
        "below information ratio {:.3g}",
        to_string(c.cost), to_string(c.loss), c.loss_scale_m,
        c.similarity_weight ? "alpha = Sim(count) + max(n.n, 0) + Sim(planarity) (Eq. 6)" : "1",
        c.association_radius_m, 0.5 * c.association_radius_m, c.max_normal_angle_deg, c.min_rounds, c.max_rounds,
        c.max_solver_iterations, c.submap_keyframes, c.keyframe_distance_m, c.keyframe_rotation_deg,
        c.min_information_ratio);
}

}  // namespace lodestar
