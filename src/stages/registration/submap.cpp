#include "stages/registration/submap.hpp"

#include <algorithm>

namespace lodestar {
namespace {

std::vector<Eigen::Vector2d> means(const std::vector<SurfacePoint>& points) {
    std::vector<Eigen::Vector2d> out(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) out[i] = points[i].mean;
    return out;
}

}  // namespace

SurfaceIndex::SurfaceIndex(std::vector<SurfacePoint> points_world, double cell_size_m)
    : grid_(means(points_world), cell_size_m) {
    points_.resize(points_world.size());
    packed_.resize(points_world.size());
    shapes_.resize(points_world.size());
    for (std::size_t slot = 0; slot < points_world.size(); ++slot) {
        points_[slot] = std::move(points_world[grid_.order()[slot]]);
        const SurfacePoint& q = points_[slot];
        packed_[slot] = {q.mean.x(), q.mean.y(), q.normal.x(), q.normal.y()};
        shapes_[slot] = {static_cast<double>(q.point_count), q.planarity};
    }
}

int SurfaceIndex::nearest(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double radius_m,
                          double min_normal_cos) const {
    const double px = p.x(), py = p.y(), nx = normal.x(), ny = normal.y();
    int best = -1;
    double best_d2 = radius_m * radius_m;
    grid_.for_each_in_square(px, py, radius_m, [&](std::uint32_t first, std::uint32_t last) {
        for (std::uint32_t i = first; i < last; ++i) {
            const Packed& q = packed_[i];
            const double dx = q.x - px, dy = q.y - py;
            const double d2 = dx * dx + dy * dy;
            if (d2 < best_d2 && q.normal_x * nx + q.normal_y * ny >= min_normal_cos) {
                best_d2 = d2;
                best = static_cast<int>(i);
            }
        }
    });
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

}  // namespace lodestar
