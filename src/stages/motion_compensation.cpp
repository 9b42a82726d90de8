#include "stages/motion_compensation.hpp"

#include <Eigen/Core>
#include <Eigen/LU>
#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace lodestar {
namespace {

/// V(theta) of the SE(2) exponential: t = V (v dt), with theta = w dt.
Eigen::Matrix2d exp_translation_jacobian(double theta) {
    double a, b;  // sin(theta) / theta and (1 - cos(theta)) / theta
    if (std::abs(theta) < 1e-6) {
        a = 1.0 - theta * theta / 6.0;
        b = theta / 2.0;
    } else {
        a = std::sin(theta) / theta;
        b = (1.0 - std::cos(theta)) / theta;
    }
    Eigen::Matrix2d V;
    V << a, -b, b, a;
    return V;
}

}  // namespace

Pose2 integrate(const BodyVelocity& v, double dt) {
    const double theta = v.yaw_rate * dt;
    const Eigen::Vector2d t = exp_translation_jacobian(theta) * Eigen::Vector2d(v.vx * dt, v.vy * dt);
    return {t.x(), t.y(), wrap_angle(theta)};
}

BodyVelocity velocity_between(const Pose2& T_prev_curr, double dt) {
    const double theta = T_prev_curr.yaw;
    const Eigen::Vector2d u = exp_translation_jacobian(theta).inverse() * T_prev_curr.translation();
    return {u.x() / dt, u.y() / dt, theta / dt};
}

Pose2 sweep_motion(const BodyVelocity& v, double dt) {
    if (v.yaw_acceleration == 0.0) return integrate(v, dt);
    BodyVelocity mean = v;
    mean.yaw_rate = v.yaw_rate + 0.5 * v.yaw_acceleration * dt;
    return integrate(mean, dt);
}

std::optional<double> acquisition_time(double azimuth_rad, const AzimuthTimes& times, const RadarMeta& meta,
                                       double stamp_s) {
    if (!times.empty()) {
        const double t = times.at(azimuth_rad);
        if (std::isfinite(t)) return t;
    }
    if (meta.rotation_period_s > 0.0) {
        const double two_pi = 2.0 * std::numbers::pi;
        double a = std::fmod(azimuth_rad, two_pi);
        if (a < 0.0) a += two_pi;
        return stamp_s - meta.rotation_period_s * a / two_pi;
    }
    return std::nullopt;
}

PointCloud compensate_motion(const PointCloud& points, const AzimuthTimes& times, const RadarMeta& meta,
                             double stamp_s, const BodyVelocity& velocity) {
    PointCloud out = points;
    // Points come sorted by azimuth sector, and the points of one spoke share its time: the transform of the
    // last time is kept, so the sines and cosines are evaluated once per spoke instead of once per point (the
    // same values, so the same result).
    std::optional<std::uint64_t> cached_t;  // the bits of the time, so -0 and 0 stay apart
    Eigen::Matrix2d R_stamp_t = Eigen::Matrix2d::Identity();
    Eigen::Vector2d t_stamp_t = Eigen::Vector2d::Zero();
    for (RadarPoint& p : out) {
        const std::optional<double> t = acquisition_time(p.azimuth_rad, times, meta, stamp_s);
        if (!t) continue;
        if (cached_t != std::bit_cast<std::uint64_t>(*t)) {
            // T_stamp_t: the body at the point's time, seen from the body at the stamp.
            const Pose2 T_stamp_t = sweep_motion(velocity, *t - stamp_s);
            R_stamp_t = T_stamp_t.rotation();
            t_stamp_t = T_stamp_t.translation();
            cached_t = std::bit_cast<std::uint64_t>(*t);
        }
        p.position_m = R_stamp_t * p.position_m + t_stamp_t;  // Pose2::operator*
        double azimuth = std::atan2(p.position_m.y(), p.position_m.x());
        if (azimuth < 0.0) azimuth += 2.0 * std::numbers::pi;
        p.azimuth_rad = static_cast<float>(azimuth);
        p.range_m = static_cast<float>(p.position_m.norm());
    }
    return out;
}

std::vector<SurfacePoint> compensate_motion(const std::vector<SurfacePoint>& points, const AzimuthTimes& times,
                                            const RadarMeta& meta, double stamp_s, const BodyVelocity& velocity) {
    std::vector<SurfacePoint> out = points;
    for (SurfacePoint& p : out) {
        double azimuth = std::atan2(p.mean.y(), p.mean.x());
        if (azimuth < 0.0) azimuth += 2.0 * std::numbers::pi;
        const std::optional<double> t = acquisition_time(azimuth, times, meta, stamp_s);
        if (!t) continue;
        const Pose2 T_stamp_t = sweep_motion(velocity, *t - stamp_s);
        const Eigen::Matrix2d R = T_stamp_t.rotation();
        p.mean = T_stamp_t * p.mean;
        p.normal = R * p.normal;
        p.covariance = R * p.covariance * R.transpose();
    }
    return out;
}

}  // namespace lodestar
