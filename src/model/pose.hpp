#pragma once
// Planar poses (SE(2)) and trajectories. Units: metres and radians.
// A pose named T_a_b maps coordinates of frame b into frame a: p_a = T_a_b * p_b.
#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <vector>

namespace lodestar {

/// Wraps an angle to (-pi, pi].
inline double wrap_angle(double angle_rad) {
    double a = std::remainder(angle_rad, 2.0 * std::numbers::pi);
    if (a <= -std::numbers::pi) a += 2.0 * std::numbers::pi;
    return a;
}

inline double deg_to_rad(double deg) { return deg * std::numbers::pi / 180.0; }
inline double rad_to_deg(double rad) { return rad * 180.0 / std::numbers::pi; }

/// A rigid planar transform: rotation by yaw (counter-clockwise), then translation (x, y).
struct Pose2 {
    double x = 0.0;
    double y = 0.0;
    double yaw = 0.0;

    Eigen::Matrix2d rotation() const {
        const double c = std::cos(yaw), s = std::sin(yaw);
        Eigen::Matrix2d r;
        r << c, -s, s, c;
        return r;
    }
    Eigen::Vector2d translation() const { return {x, y}; }

    /// Applies the transform to a point: T * p.
    Eigen::Vector2d operator*(const Eigen::Vector2d& p) const { return rotation() * p + translation(); }

    /// Composition: (T_a_b * T_b_c) = T_a_c.
    Pose2 operator*(const Pose2& other) const {
        const Eigen::Vector2d t = (*this) * other.translation();
        return {t.x(), t.y(), wrap_angle(yaw + other.yaw)};
    }

    Pose2 inverse() const {
        const Eigen::Vector2d t = -(rotation().transpose() * translation());
        return {t.x(), t.y(), wrap_angle(-yaw)};
    }

    double distance() const { return std::hypot(x, y); }
};

/// A pose with its time stamp (seconds, UNIX epoch or sequence time).
struct StampedPose {
    double stamp_s = 0.0;
    Pose2 pose;
};

/// A trajectory: T_world_body at each stamp, in time order.
using Trajectory = std::vector<StampedPose>;

}  // namespace lodestar
