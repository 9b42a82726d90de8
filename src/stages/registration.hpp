#pragma once
// Scan-to-submap registration of oriented surface points (paper Eqs. 4-6, CFEAR) over (x, y, theta) by
// Levenberg-Marquardt with analytic Jacobians (3 parameters: a 3 x 3 normal matrix per iteration).
//
// The source is the current scan's surface points in its body frame; the target is the submap, the surface
// points of the last keyframes in the world frame. Each round associates every source point with its nearest
// compatible target point in every keyframe (at most one match per source point per keyframe), then solves
//   min_T  sum  alpha * rho(|e(T)|^2)                                                          (Eq. 5, Eq. 6)
// with e the point-to-line (default), point-to-point (Eq. 4) or point-to-distribution residual, rho the robust
// loss (Cauchy as in the paper, Huber as in the released code, or none) and alpha the CFEAR similarity weight.
//
// The parts, one concern per file (src/stages/registration/): the grid (cell_grid, shared with the surface
// points), the keyframe submap and its index (submap), the association and Eq. 6 (association), one residual per
// file with its linearisation (point_to_line, point_to_point, point_to_distribution, residual), the robust
// kernels (robust_kernel), a round's problem (round_problem) and the two solvers that consume it
// (ceres_solver, gauss_newton_solver). This file holds the rounds and the checks of the result.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"
#include "stages/parallel_for.hpp"
#include "stages/registration/association.hpp"
#include "stages/registration/submap.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {

/// Outcome of one registration. A failed or degenerate registration is reported, never silently accepted.
struct RegistrationResult {
    Pose2 T_world_body;           ///< the solution (for a failure: the guess)
    bool success = false;         ///< converged, enough consistent correspondences, well-conditioned
    bool degenerate = false;      ///< solved, but some direction is not constrained by the geometry
    std::string failure;          ///< why not successful; empty on success
    int correspondences = 0;      ///< of the last round
    int rounds = 0;               ///< association rounds run
    double final_cost = 0.0;      ///< robust cost 0.5 sum alpha rho(e^2) of the last round
    double inlier_fraction = 0.0;  ///< correspondences with |e| < loss_scale at the solution
    double matched_fraction = 0.0;  ///< source points with at least one correspondence at the solution
    double information_ratio = 0.0;  ///< weakest / strongest eigenvalue of the scaled information matrix
    /// Point-to-line information matrix sum alpha J^T J over (x, y, L * theta), L = information_length_m.
    Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
    double information_length_m = 1.0;  ///< RMS range of the matched source points
    int solver_iterations = 0;           ///< summed over rounds
    std::size_t grid_queries = 0;        ///< nearest-neighbour grid queries (source points x keyframes)
};

/// Registers `source_body` (surface points in the body frame) to the submap, starting at `T_world_body_guess`.
/// `extra_first_radius_m` widens the first round's association gate when the guess is uncertain; the gate then
/// halves every round down to association_radius_m / 2. While the gate is wider than association_radius_m the
/// loss scale grows with it and the residual is point-to-line (fast capture); the configured residual refines.
/// Failure: empty submap, too few correspondences or matched source points, solver failure, no convergence in
/// max_rounds, inlier fraction too low, a correction from the guess beyond twice the first gate. Degenerate:
/// the point-to-line information matrix is ill-conditioned (information_ratio < min_information_ratio).
/// `refine`: the guess is already a registered solution (e.g. of the same scan de-skewed slightly differently):
/// every round gates at association_radius_m / 2 with the configured residual, and one round may suffice.
/// `resolved` must be resolved (association_radius_m, loss_scale_m > 0). Thread-safe (pure function).
/// `parallel` runs the association and the Ceres residual evaluation in chunks (the Gauss-Newton solver stays
/// serial); the result is the same, bit for bit, with any ParallelFor.
RegistrationResult register_scan(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                                 const Pose2& T_world_body_guess, const RegistrationConfig& resolved,
                                 double extra_first_radius_m = 0.0, bool refine = false,
                                 const ParallelFor& parallel = ParallelFor{},
                                 AssociationWorkspace* workspace = nullptr);

/// For a degenerate registration: the guess moved toward the solution only along the directions the geometry
/// constrains (eigenvectors of the scaled information matrix with eigenvalue >= min_ratio * the largest).
Pose2 constrained_solution(const Pose2& T_world_body_guess, const RegistrationResult& result, double min_ratio);

/// One-line description of the residual, loss and weights a configuration uses.
std::string describe(const RegistrationConfig& resolved);

}  // namespace lodestar
