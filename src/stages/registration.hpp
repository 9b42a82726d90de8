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
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"
#include "stages/parallel_for.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {

/// Surface points of one keyframe in the world frame with a grid for nearest-neighbour queries. Immutable after
/// construction; const methods are thread-safe.
class SurfaceIndex {
public:
    /// `cell_size_m` is the grid cell (typically the surface radius r).
    SurfaceIndex(std::vector<SurfacePoint> points_world, double cell_size_m);

    /// Index of the nearest point within `radius_m` of `p` whose normal n satisfies n . normal >= min_normal_cos,
    /// or -1 when there is none.
    int nearest(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double radius_m,
                double min_normal_cos) const;

    const std::vector<SurfacePoint>& points() const { return points_; }

private:
    /// Position and normal of one point, packed for the query loop (same order as points_).
    struct Packed {
        double x, y, normal_x, normal_y;
    };
    std::vector<SurfacePoint> points_;  ///< sorted by cell: column (x) major, then row (y), both ascending
    std::vector<Packed> packed_;
    double cell_size_;
    // Dense grid over the bounding box of the points: cell (ix, iy) is column ix - min_x_, row iy - min_y_ and
    // covers points_[cell_begin_[c] .. cell_begin_[c + 1]) with c = (ix - min_x_) * rows_ + (iy - min_y_), so
    // the cells of one column are one contiguous range of points.
    std::int32_t min_x_ = 0, min_y_ = 0, columns_ = 0, rows_ = 0;
    std::vector<std::uint32_t> cell_begin_;
};

/// The sliding window of the last keyframes (bounded FIFO).
class Submap {
public:
    explicit Submap(int max_keyframes, double cell_size_m) : max_keyframes_(max_keyframes), cell_size_(cell_size_m) {}
    /// Adds a keyframe (its surface points already in the world frame); drops the oldest beyond the bound.
    void add(std::vector<SurfacePoint> points_world, const Pose2& T_world_keyframe);
    std::size_t size() const { return keyframes_.size(); }
    bool empty() const { return keyframes_.empty(); }
    const SurfaceIndex& keyframe(std::size_t i) const { return keyframes_[i]; }
    /// Replaces the points of the oldest keyframe still held (e.g. re-made once the motion is known).
    void replace_oldest(std::vector<SurfacePoint> points_world);
    /// Pose of the oldest and of the newest keyframe (identity when empty).
    Pose2 first_pose() const { return poses_.empty() ? Pose2{} : poses_.front(); }
    Pose2 last_pose() const { return poses_.empty() ? Pose2{} : poses_.back(); }

private:
    int max_keyframes_;
    double cell_size_;
    std::deque<SurfaceIndex> keyframes_;
    std::deque<Pose2> poses_;
};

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
                                 const ParallelFor& parallel = ParallelFor{});

/// For a degenerate registration: the guess moved toward the solution only along the directions the geometry
/// constrains (eigenvectors of the scaled information matrix with eigenvalue >= min_ratio * the largest).
Pose2 constrained_solution(const Pose2& T_world_body_guess, const RegistrationResult& result, double min_ratio);

/// One-line description of the residual, loss and weights a configuration uses.
std::string describe(const RegistrationConfig& resolved);

}  // namespace lodestar
