#include "stages/registration.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "stages/registration/association.hpp"
#include "stages/registration/ceres_solver.hpp"
#include "stages/registration/gauss_newton_solver.hpp"
#include "stages/registration/point_to_distribution.hpp"
#include "stages/registration/point_to_line.hpp"
#include "stages/registration/point_to_point.hpp"
#include "stages/registration/round_problem.hpp"

namespace lodestar {

SolverSettings SolverSettings::of(const RegistrationConfig& c) {
    SolverSettings s;
    s.max_iterations = c.max_solver_iterations;
    s.min_step_m = c.solver_min_step_m;
    s.min_step_rad = deg_to_rad(c.solver_min_step_deg);
    s.gradient_tolerance = c.solver_gradient_tolerance;
    s.large_step_m = c.solver_large_step_m;
    s.large_step_rad = deg_to_rad(c.solver_large_step_deg);
    s.function_tolerance = c.solver_function_tolerance;
    s.parameter_tolerance = c.solver_parameter_tolerance;
    return s;
}

namespace {

/// One round's problem of the configured residual, by the configured solver.
template <class Residual>
RoundResult solve_round(const std::vector<Match>& matches, const RegistrationConfig& config, double* pose,
                        const ParallelFor& parallel) {
    const RoundProblem<Residual> problem = make_round_problem<Residual>(matches, config);
    const SolverSettings settings = SolverSettings::of(config);
    switch (config.solver) {
        case SolverType::Ceres: return solve_ceres_reweighted(problem, settings, pose, parallel);
        case SolverType::CeresRobust: return solve_ceres(problem, settings, pose, parallel);
        case SolverType::GaussNewton: break;
    }
    return solve_gauss_newton(problem, settings, pose);
}

RoundResult solve_round(const std::vector<Match>& matches, const RegistrationConfig& config, double* pose,
                        const ParallelFor& parallel) {
    switch (config.cost) {
        case CostType::PointToPoint: return solve_round<PointToPoint>(matches, config, pose, parallel);
        case CostType::PointToDistribution: return solve_round<PointToDistribution>(matches, config, pose, parallel);
        case CostType::PointToLine: break;
    }
    return solve_round<PointToLine>(matches, config, pose, parallel);
}

double inlier_fraction(const std::vector<Match>& matches, const RegistrationConfig& config, const double* pose) {
    switch (config.cost) {
        case CostType::PointToPoint:
            return inlier_fraction(make_round_problem<PointToPoint>(matches, config), pose, config.loss_scale_m);
        case CostType::PointToDistribution:
            return inlier_fraction(make_round_problem<PointToDistribution>(matches, config), pose, config.loss_scale_m);
        case CostType::PointToLine: break;
    }
    return inlier_fraction(make_round_problem<PointToLine>(matches, config), pose, config.loss_scale_m);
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

/// Whether the pose step between two rounds is below `fraction` of the association radius and `rotation_deg`.
bool step_below(const Pose2& a, const Pose2& b, const RegistrationConfig& config, double fraction,
                double rotation_deg) {
    return std::hypot(a.x - b.x, a.y - b.y) < fraction * config.association_radius_m &&
           std::abs(wrap_angle(a.yaw - b.yaw)) < deg_to_rad(rotation_deg);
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
                                 double extra_first_radius_m, bool refine, const ParallelFor& parallel,
                                 AssociationWorkspace* workspace) {
    if (submap.empty()) return failed(T_world_body_guess, "empty submap");
    if (static_cast<int>(source_body.size()) < config.min_correspondences)
        return failed(T_world_body_guess, fmt::format("only {} surface points", source_body.size()));

    RegistrationResult result;
    AssociationWorkspace own_workspace;
    Association association(source_body, submap, config, parallel, workspace ? *workspace : own_workspace);
    // The grids are queried for the candidates within the first gate, at least the association radius (twice the
    // final gate), so that the later rounds find their matches among them (see Association).
    const auto associate = [&](const Pose2& pose, double gate) {
        std::vector<Match> m = association.match(pose, gate, std::max(gate, config.association_radius_m));
        result.grid_queries = association.grid_queries();
        return m;
    };
    double pose[3] = {T_world_body_guess.x, T_world_body_guess.y, T_world_body_guess.yaw};
    std::vector<Match> matches;
    bool converged = false;
    Pose2 previous = T_world_body_guess;
    const int max_rounds = std::max(config.max_rounds, 1);
    for (int round = 0; round < max_rounds && !converged; ++round) {
        const double radius = round_radius(round, config, refine ? 0.0 : extra_first_radius_m);
        const RegistrationConfig round_config = config_of_round(config, radius);
        matches = associate(to_pose(pose), radius);
        result.rounds = round + 1;
        result.correspondences = static_cast<int>(matches.size());
        if (result.correspondences < config.min_correspondences)
            return failed(T_world_body_guess,
                          fmt::format("{} correspondences in round {}", result.correspondences, round + 1), result);
        const RoundResult solved = solve_round(matches, round_config, pose, parallel);
        result.final_cost = solved.cost;
        result.solver_iterations += solved.iterations;
        if (!solved.usable) return failed(T_world_body_guess, "solver failed", result);
        const Pose2 current = to_pose(pose);
        const bool gate_final = radius <= 0.5 * config.association_radius_m;
        converged = gate_final && (refine || round + 1 >= config.min_rounds) &&
                    step_below(previous, current, config, config.converged_step_fraction, config.converged_rotation_deg);
        if (round + 1 == max_rounds && !converged &&
            !step_below(previous, current, config, config.settled_step_fraction, config.settled_rotation_deg))
            return failed(T_world_body_guess, fmt::format("no convergence in {} rounds", max_rounds), result);
        previous = current;
    }

    result.T_world_body = to_pose(pose);
    // The final association at the solution decides consistency and conditioning.
    matches = associate(result.T_world_body, 0.5 * config.association_radius_m);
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
