#pragma once
// Constant-velocity motion in SE(2) and de-skewing of a radar sweep (points measured at different times).
#include <optional>

#include "model/frame.hpp"
#include "model/points.hpp"
#include "model/pose.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {

/// Body-frame velocity: surge vx (to the bow) and sway vy (to port) in m/s, yaw rate in rad/s (CCW).
struct BodyVelocity {
    double vx = 0.0;
    double vy = 0.0;
    double yaw_rate = 0.0;
    /// Change of the yaw rate, rad/s^2, for de-skewing only: over a sweep the body turns by yaw_rate dt +
    /// yaw_acceleration dt^2 / 2 (dt from the stamp, negative in the past), so a turn that starts, ends or
    /// reverses within a revolution is followed. integrate() and velocity_between() ignore it (constant velocity).
    double yaw_acceleration = 0.0;
};

/// T_b0_b1 after moving for dt seconds at constant body velocity (the SE(2) exponential). dt may be negative.
Pose2 integrate(const BodyVelocity& velocity, double dt_s);

/// The constant body velocity that moves by T_prev_curr in dt seconds (the SE(2) logarithm / dt). dt > 0.
BodyVelocity velocity_between(const Pose2& T_prev_curr, double dt_s);

/// T_stamp_t: the body at `stamp + dt_s` seen from the body at the stamp, for de-skewing: the SE(2) exponential of
/// the velocity with the mean yaw rate over [stamp + dt, stamp] (yaw_rate + yaw_acceleration dt / 2), so the yaw
/// is yaw_rate dt + yaw_acceleration dt^2 / 2. Equals integrate() without acceleration.
Pose2 sweep_motion(const BodyVelocity& velocity, double dt_s);

/// Acquisition time of a point at an azimuth: from the per-sector times when known (and not NaN), otherwise
/// from a uniform clockwise sweep of `meta.rotation_period_s` that ends at `stamp_s` at the bow, i.e.
/// t = stamp - period * azimuth / (2 pi). Empty when neither is known.
std::optional<double> acquisition_time(double azimuth_rad, const AzimuthTimes& times, const RadarMeta& meta,
                                       double stamp_s);

/// Moves each point from the body frame at its acquisition time to the body frame at `stamp_s`, assuming
/// `velocity` over the sweep (sweep_motion) (azimuth and range follow the new position). Points whose time is unknown are
/// left as they are. Thread-safe (pure function).
PointCloud compensate_motion(const PointCloud& points, const AzimuthTimes& times, const RadarMeta& meta,
                             double stamp_s, const BodyVelocity& velocity);

/// De-skews oriented surface points: each mean moves, and its normal and covariance rotate, by the motion at the
/// acquisition time of the mean's azimuth. To first order in the motion during a sweep this equals de-skewing the
/// feature points and fitting the surface points again (the points of one neighbourhood are acquired within
/// r / range of the mean's azimuth), at a fraction of the cost: the serial registration de-skews the surface
/// points that the parallel stages computed once. Thread-safe (pure function).
std::vector<SurfacePoint> compensate_motion(const std::vector<SurfacePoint>& points, const AzimuthTimes& times,
                                            const RadarMeta& meta, double stamp_s, const BodyVelocity& velocity);

}  // namespace lodestar
