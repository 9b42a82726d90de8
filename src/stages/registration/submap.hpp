#pragma once
// The registration's target: the surface points of the last keyframes in the world frame, each keyframe with a
// grid (cell_grid.hpp) for nearest-neighbour queries.
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <vector>

#include "model/pose.hpp"
#include "stages/registration/cell_grid.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {

/// Surface points of one keyframe in the world frame with a grid for nearest-neighbour queries. Immutable after
/// construction; const methods are thread-safe.
class SurfaceIndex {
public:
    /// Position and normal of one point, packed for the query loops (same order as points()).
    struct Packed {
        double x, y, normal_x, normal_y;
    };
    /// What the similarity weight alpha (Eq. 6) reads of one point besides its normal (same order as points()).
    struct Shape {
        double point_count, planarity;
    };

    /// `cell_size_m` is the grid cell (typically the surface radius r).
    SurfaceIndex(std::vector<SurfacePoint> points_world, double cell_size_m);

    /// Index of the nearest point within `radius_m` of `p` whose normal n satisfies n . normal >= min_normal_cos,
    /// or -1 when there is none. Of equally near points, the first in points() order.
    int nearest(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double radius_m,
                double min_normal_cos) const;

    /// Calls visit(i) for every point i with squared distance below radius_m^2 from (px, py), i ascending.
    template <class Visit>
    void for_each_within(double px, double py, double radius_m, Visit&& visit) const {
        const double r2 = radius_m * radius_m;
        grid_.for_each_in_square(px, py, radius_m, [&](std::uint32_t first, std::uint32_t last) {
            for (std::uint32_t i = first; i < last; ++i) {
                const double dx = packed_[i].x - px, dy = packed_[i].y - py;
                if (dx * dx + dy * dy < r2) visit(i);
            }
        });
    }

    /// Sorted by grid cell (column major, then row, then input order).
    const std::vector<SurfacePoint>& points() const { return points_; }
    const std::vector<Packed>& packed() const { return packed_; }
    const std::vector<Shape>& shapes() const { return shapes_; }

private:
    std::vector<SurfacePoint> points_;
    std::vector<Packed> packed_;
    std::vector<Shape> shapes_;
    CellGrid grid_;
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

}  // namespace lodestar
