#include "stages/odometry.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "stages/surface_points.hpp"

namespace lodestar {

const char* to_string(OdometryOutput::Status status) {
    switch (status) {
        case OdometryOutput::Status::Ok: return "ok";
        case OdometryOutput::Status::FirstFrame: return "first";
        case OdometryOutput::Status::Degenerate: return "degenerate";
        case OdometryOutput::Status::Failed: return "failed";
    }
    return "?";
}

Odometry::Odometry(const Config& resolved)
    : config_(resolved), submap_(resolved.registration.submap_keyframes, resolved.surface.radius_m) {
    const RegistrationConfig& r = resolved.registration;
    if (!(resolved.surface.radius_m > 0.0 && r.loss_scale_m > 0.0 && r.association_radius_m > 0.0 &&
          r.keyframe_distance_m > 0.0 && r.uncertain_prior_radius_m > 0.0))
        throw std::invalid_argument("Odometry: configuration not resolved (call resolve() with the radar metadata)");
}

Odometry::Prior Odometry::predict(double stamp_s, const std::optional<double>& theta_L_rad,
                                  const std::optional<YawPrediction>& yaw) const {
    Prior prior;
    prior.dt_s = std::isfinite(stamp_s - last_stamp_s_) ? std::max(stamp_s - last_stamp_s_, 0.0) : 0.0;
    // Constant velocity per second, so irregular frame times scale the motion.
    Pose2 T_prev_curr = config_.registration.constant_velocity_prior ? integrate(velocity_, prior.dt_s) : Pose2{};
    if (yaw) {
        // Eq. 3 with the LodeStar rotation carried from the mean acquisition times to the stamps (predict_yaw).
        T_prev_curr.yaw = wrap_angle(yaw->theta_rad);
        prior.used_lodestar = true;
        prior.theta_L_rad = yaw->theta_rad;
        prior.sweep_yaw_rate = std::make_pair(yaw->yaw_rate, yaw->yaw_acceleration);
    } else if (theta_L_rad) {
        // Eq. 3: the cloud is rotated by theta_L before registration, i.e. the initial yaw is yaw_prev + theta_L.
        T_prev_curr.yaw = wrap_angle(*theta_L_rad);
        prior.used_lodestar = true;
        prior.theta_L_rad = *theta_L_rad;
    }
    prior.T_world_body = last_pose_ * T_prev_curr;
    return prior;
}

BodyVelocity Odometry::compensation_velocity(const Prior& prior) const {
    BodyVelocity v = velocity_;
    // The LodeStar rotation is measured on this very frame; it is a better yaw rate than the previous motion.
    if (prior.sweep_yaw_rate) {
        v.yaw_rate = prior.sweep_yaw_rate->first;
        v.yaw_acceleration = prior.sweep_yaw_rate->second;
    } else if (prior.used_lodestar && prior.dt_s > 0.0) {
        v.yaw_rate = prior.theta_L_rad / prior.dt_s;
    }
    return v;
}

/// Whether two velocities de-skew a sweep differently enough to matter (RegistrationConfig::deskew_refine_*; a
/// partial scan's yaw-rate threshold is partial_deskew_refine_yaw_rate_deg_s).
static bool velocities_differ(const BodyVelocity& a, const BodyVelocity& b, const RegistrationConfig& config,
                              bool partial_scan = false) {
    const double yaw_rate_threshold =
        partial_scan ? config.partial_deskew_refine_yaw_rate_deg_s : config.deskew_refine_yaw_rate_deg_s;
    return std::hypot(a.vx - b.vx, a.vy - b.vy) > config.deskew_refine_speed_m_s ||
           std::abs(rad_to_deg(a.yaw_rate - b.yaw_rate)) > yaw_rate_threshold;
}

/// Mean of (stamp - acquisition time) and of its square over the surface points' azimuths; NaN when no time
/// is known.
struct AcquisitionAges {
    double mean = 0.0;
    double mean_square = 0.0;
};
static AcquisitionAges acquisition_ages(const OdometryInput& in, const std::vector<SurfacePoint>& surface) {
    double sum = 0.0, sum2 = 0.0;
    std::size_t count = 0;
    for (const SurfacePoint& p : surface) {
        double azimuth = std::atan2(p.mean.y(), p.mean.x());
        if (azimuth < 0.0) azimuth += 2.0 * std::numbers::pi;
        const std::optional<double> t = acquisition_time(azimuth, in.azimuth_times, in.meta, in.stamp_s);
        if (!t || !std::isfinite(*t)) continue;
        sum += in.stamp_s - *t;
        sum2 += (in.stamp_s - *t) * (in.stamp_s - *t);
        ++count;
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (count == 0) return {nan, nan};
    return {sum / static_cast<double>(count), sum2 / static_cast<double>(count)};
}

/// The yaw of the de-skew model at `age` seconds before the stamp, relative to the stamp (sweep_motion).
static double deskew_yaw_offset(const BodyVelocity& v, double age_s, double age_square_s2) {
    return -v.yaw_rate * age_s + 0.5 * v.yaw_acceleration * age_square_s2;
}

Odometry::MidSweepYaw Odometry::mid_sweep_yaw(const OdometryInput& in, const std::vector<SurfacePoint>& surface,
                                              const BodyVelocity& used, const Pose2& T_world_body) const {
    const AcquisitionAges ages = acquisition_ages(in, surface);
    if (!std::isfinite(ages.mean) || yaw_history_.empty()) return {};
    const double unwrapped = yaw_history_.back().second + wrap_angle(T_world_body.yaw - last_pose_.yaw);
    return {in.stamp_s - ages.mean, unwrapped + deskew_yaw_offset(used, ages.mean, ages.mean_square), true};
}

std::optional<std::pair<double, double>> Odometry::sweep_yaw_rate(const OdometryInput& in,
                                                                  const std::vector<SurfacePoint>& surface,
                                                                  const BodyVelocity& used,
                                                                  const Pose2& T_world_body) const {
    if (mid_history_.empty()) return std::nullopt;
    const MidSweepYaw now = mid_sweep_yaw(in, surface, used, T_world_body);
    if (!now.valid) return std::nullopt;
    const auto& [t1, y1] = mid_history_.back();
    if (!(now.t_s - t1 > 0.0)) return std::nullopt;
    const double secant = (now.yaw - y1) / (now.t_s - t1);
    if (mid_history_.size() < 2) return std::make_pair(secant, 0.0);
    // The parabola through the last three mid-sweep yaws: its rate at now.t_s, carried to the stamp with its
    // curvature, and its yaw acceleration, so that a sweep whose rate changes is de-skewed along the parabola.
    const auto& [t0, y0] = mid_history_[mid_history_.size() - 2];
    if (!(t1 - t0 > 0.0)) return std::make_pair(secant, 0.0);
    const double previous_secant = (y1 - y0) / (t1 - t0);
    const double curvature = (secant - previous_secant) / (now.t_s - t0);  // = y''/2
    const double mid_rate = secant + curvature * (now.t_s - t1);
    return std::make_pair(mid_rate + 2.0 * curvature * (in.stamp_s - now.t_s), 2.0 * curvature);
}

std::optional<std::pair<double, double>> Odometry::lodestar_rate(const OdometryInput& in) const {
    if (!in.theta_L_rad || !in.theta_L_times_s || in.theta_L_span_s || in.refreshed_fraction < 1.0) return std::nullopt;
    const auto& [from_s, to_s] = *in.theta_L_times_s;
    const double dt = in.stamp_s - last_stamp_s_;
    if (!(std::isfinite(from_s) && std::isfinite(to_s) && to_s > from_s && dt > 0.0)) return std::nullopt;
    // theta_L is scaled to the frame interval; over the skew-corrected span (to - from) it is theta_L (to - from) / dt.
    return std::make_pair(0.5 * (from_s + to_s), *in.theta_L_rad / dt);
}

std::optional<Odometry::YawPrediction> Odometry::predict_yaw(const OdometryInput& in) const {
    const std::optional<std::pair<double, double>> rate = lodestar_rate(in);
    if (!rate || !last_deskew_ || yaw_history_.empty()) return std::nullopt;
    const auto& [from_s, to_s] = *in.theta_L_times_s;
    // This frame's yaw at the second time: the previous frame's yaw at the first time (its de-skew model) plus
    // the rotation between the two times.
    const double last_yaw = yaw_history_.back().second;
    const double back = last_stamp_s_ - from_s;
    const double yaw_to = last_yaw + deskew_yaw_offset(*last_deskew_, back, back * back) + rate->second * (to_s - from_s);
    // The yaw acceleration from the previous frame's LodeStar rate (each is the mean rate over its span, i.e.
    // the rate at the span's middle). Measured by the descriptor alone, it carries no registration error back.
    double acceleration = 0.0;
    if (last_lodestar_rate_ && rate->first - last_lodestar_rate_->first > 0.0)
        acceleration = (rate->second - last_lodestar_rate_->second) / (rate->first - last_lodestar_rate_->first);
    const double rate_to = rate->second + acceleration * (to_s - rate->first);
    const double h = in.stamp_s - to_s;
    YawPrediction p;
    p.theta_rad = yaw_to + rate_to * h + 0.5 * acceleration * h * h - last_yaw;
    p.yaw_rate = rate_to + acceleration * h;
    p.yaw_acceleration = acceleration;
    return p;
}

Odometry::FrameFit Odometry::fit(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw,
                                 const std::optional<BodyVelocity>& velocity, const Pose2& guess,
                                 double extra_radius_m, bool refine) const {
    FrameFit f;
    f.velocity = velocity;
    f.surface = velocity ? compensate_motion(surface_raw, in.azimuth_times, in.meta, in.stamp_s, *velocity)
                         : surface_raw;
    if (!initialised_) return f;
    ++registrations_;
    f.registration = register_scan(f.surface, submap_, guess, config_.registration, extra_radius_m, refine, parallel_,
                                   &association_workspace_);
    return f;
}

void Odometry::refine_compensation(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw,
                                   const Prior& prior, const BodyVelocity& used, FrameFit& f) const {
    // The sweep was de-skewed with the predicted velocity; when the registered motion says otherwise, de-skew
    // once more with the registered velocity and refine from the solution.
    if (!f.registration.success) return;
    BodyVelocity measured = velocity_between(last_pose_.inverse() * f.registration.T_world_body, prior.dt_s);
    // A partial scan: the motion over the last revolution (see revolution_velocity).
    if (const auto revolution = revolution_velocity(f.registration.T_world_body, in.stamp_s, in.refreshed_fraction))
        measured = *revolution;
    // The yaw rate over the sweep from the mid-sweep yaws (see sweep_yaw_rate), where there is a history: the
    // registered motion since the previous stamp carries the previous frame's de-skew error with the opposite
    // sign, and re-de-skewing with it makes the yaw error alternate from frame to frame.
    // Full revolutions only: a partial scan's LodeStar span handling has its own yaw model.
    const bool full = in.refreshed_fraction >= 1.0;
    const std::optional<std::pair<double, double>> history_rate =
        full ? sweep_yaw_rate(in, f.surface, used, f.registration.T_world_body) : std::nullopt;
    if (history_rate) {
        measured.yaw_rate = history_rate->first;
        measured.yaw_acceleration = history_rate->second;
    }
    // (A rate measured within the sweep itself, by registering its earlier and later halves apart, was tried and
    // dropped: external-sim harbour-steep-turns 7.39 m / 1.04 deg without it, 10.90 m / 1.70 deg with it; the
    // real 4G capture in a +-20 deg zigzag 0.36 deg RMS without, 0.61 with; constant 3 deg/s 0.23 against 0.18.)
    // An acceleration difference changes the rate by its product with the half sweep (about half the interval).
    const bool acceleration_differs =
        std::abs(rad_to_deg(measured.yaw_acceleration - used.yaw_acceleration)) * 0.5 * prior.dt_s >
        config_.registration.deskew_refine_yaw_rate_deg_s;
    if (!acceleration_differs && !velocities_differ(measured, used, config_.registration)) return;
    if (in.refreshed_fraction < 1.0 && !velocities_differ(measured, used, config_.registration, true)) return;
    FrameFit refined = fit(in, surface_raw, measured, f.registration.T_world_body, 0.0, true);
    if (refined.registration.success) f = std::move(refined);
}

std::vector<Eigen::Vector2d> world_points(const OdometryInput& in, const OdometryOutput& out) {
    const PointCloud points = out.deskew_velocity ? compensate_motion(in.points, in.azimuth_times, in.meta,
                                                                      in.stamp_s, *out.deskew_velocity)
                                                  : in.points;
    std::vector<Eigen::Vector2d> world;
    world.reserve(points.size());
    for (const RadarPoint& p : points) world.push_back(out.T_world_body * p.position_m);
    return world;
}

/// Refreshed fractions that make a revolution of partial scans (a little under 1: the fractions are measured
/// on sectors and add up to 0.98-1.02 over a revolution).
constexpr double kRevolutionCovered = 0.95;

/// Mean time between the acquisition of each point's azimuth in `earlier` and in `later`; NaN when unknown.
static double acquisition_span(const OdometryInput& earlier, const OdometryInput& later) {
    double sum = 0.0;
    std::size_t count = 0;
    for (const RadarPoint& p : later.points) {
        const std::optional<double> t1 = acquisition_time(p.azimuth_rad, later.azimuth_times, later.meta, later.stamp_s);
        const std::optional<double> t0 =
            acquisition_time(p.azimuth_rad, earlier.azimuth_times, earlier.meta, earlier.stamp_s);
        if (!t0 || !t1 || !std::isfinite(*t1 - *t0)) continue;
        sum += *t1 - *t0;
        ++count;
    }
    return count > 0 ? sum / static_cast<double>(count) : std::numeric_limits<double>::quiet_NaN();
}

void Odometry::first_motion(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw,
                            const Prior& prior, FrameFit& f) {
    if (!f.registration.success) return;
    const OdometryInput& first = *first_input_;
    const double span = acquisition_span(first, in);
    // A full-revolution pair spans one frame: the registered motion is already the frame's, and
    // refine_compensation handles the residual skew as for every other frame -- except for a turning boat: the
    // first keyframe is still as acquired, and the skew of its sweep (a whole revolution's rotation) biases this
    // registration by about half of it. De-skewed with the same velocity as this scan, the residual skews of both
    // agree and cancel to first order, so the registered motion is the frame's; de-skew both with it and register
    // once more.
    if (!(span > 0.0) || std::abs(span - prior.dt_s) <= 0.25 * prior.dt_s) {
        BodyVelocity v = compensation_velocity(prior);
        const Pose2 first_move = last_pose_.inverse() * f.registration.T_world_body;
        const bool turning = std::abs(rad_to_deg(first_move.yaw)) > config_.registration.first_keyframe_deskew_min_deg &&
                             first_move.distance() < config_.registration.first_keyframe_deskew_max_move_m;
        for (int pass = 0; pass < (turning ? 2 : 0); ++pass) {
            deskew_first_keyframe(v);
            // From the prior (LodeStar's rotation) first: the wide-gate registration against the skewed keyframe
            // may have walked off.
            FrameFit g = fit(in, surface_raw, v, pass == 0 ? prior.T_world_body : f.registration.T_world_body, 0.0,
                             false);
            if (!g.registration.success) {
                restore_first_keyframe();
                refine_compensation(in, surface_raw, prior, compensation_velocity(prior), f);
                return;
            }
            f = std::move(g);
            const BodyVelocity measured =
                velocity_between(last_pose_.inverse() * f.registration.T_world_body, prior.dt_s);
            if (!velocities_differ(measured, v, config_.registration)) break;
            v = measured;
        }
        if (!turning) {
            // Registered raw against raw, the motion is the frame's where the two skews cancel; re-de-skewing this
            // sweep alone against the still raw keyframe brings the keyframe's skew back, about half of one
            // revolution's motion (Oxford sample: a first step of 1.86 m where the raw pair gives 2.31 and the
            // ground truth 2.40; simulated survey-lawnmower and aliasing-marina at 8.3 and 9.0 m per revolution:
            // 12.2 and 12.9 m where the raw pair gives 8.3 and 8.6). So de-skew both with the registered velocity
            // and refine from the solution; keep that when its correspondences are at least as consistent.
            // Otherwise keep the raw pair's registration, or this sweep de-skewed alone where its correspondences
            // are more consistent than the raw pair's: a first motion far from the zero prior, where the raw
            // registration stopped short and the skews, which depend on where each landmark is seen, did not
            // cancel (20 m per revolution in test_stages_odometry's slow sweep: raw 10.0 m, alone 14.6 m).
            const BodyVelocity measured =
                velocity_between(last_pose_.inverse() * f.registration.T_world_body, prior.dt_s);
            if (!velocities_differ(measured, v, config_.registration)) return;
            deskew_first_keyframe(measured);
            FrameFit both = fit(in, surface_raw, measured, f.registration.T_world_body, 0.0, true);
            if (both.registration.success && both.registration.inlier_fraction >= f.registration.inlier_fraction) {
                f = std::move(both);
                return;
            }
            restore_first_keyframe();
            FrameFit alone = f;
            refine_compensation(in, surface_raw, prior, v, alone);
            if (alone.registration.success && alone.registration.inlier_fraction > f.registration.inlier_fraction) {
                f = std::move(alone);
                return;
            }
            // The raw pair's pose, and this sweep's points de-skewed with the registered velocity: they become a
            // keyframe of the submap, map points and a place keyframe, where a raw sweep would carry half a
            // revolution's motion (loops to it came out 4-6 m off along track on circuit-laps over TCP).
            // `both` holds them already (fit de-skews with `measured` before registering).
            f.velocity = both.velocity;
            f.surface = std::move(both.surface);
        }
        return;
    }
    const BodyVelocity v = velocity_between(last_pose_.inverse() * f.registration.T_world_body, span);
    deskew_first_keyframe(v);
    FrameFit g = fit(in, surface_raw, v, last_pose_ * integrate(v, prior.dt_s), 0.0, false);
    if (g.registration.success) {
        refine_compensation(in, surface_raw, prior, v, g);
        f = std::move(g);
    } else {
        restore_first_keyframe();
    }
}

OdometryOutput Odometry::process(const OdometryInput& in) {
    const auto t0 = std::chrono::steady_clock::now();
    registrations_ = 0;
    std::optional<double> theta_L = in.theta_L_rad;
    if (theta_L && in.theta_L_span_s) theta_L = yaw_change_from_span(in);
    if (theta_L && velocity_known_ && in.refreshed_fraction < 1.0) {
        // A partial image's LodeStar rotation rests on a fraction of the circle and is weaker than a full one:
        // trust it only where it agrees with the constant yaw rate within a physical yaw acceleration.
        const double dt = std::max(in.stamp_s - last_stamp_s_, 0.0);
        const double predicted = velocity_.yaw_rate * dt;
        if (std::abs(*theta_L - predicted) > deg_to_rad(config_.registration.max_yaw_acceleration_deg_s2) * std::max(dt * dt, 0.25))
            theta_L.reset();
    }
    const std::optional<YawPrediction> yaw_prediction =
        theta_L && !in.theta_L_span_s ? predict_yaw(in) : std::nullopt;
    const Prior prior = predict(in.stamp_s, theta_L, yaw_prediction);
    last_lodestar_rate_ = lodestar_rate(in);
    const bool timing_known = !in.azimuth_times.empty() || in.meta.rotation_period_s > 0.0;
    const bool compensate = initialised_ && config_.registration.motion_compensation && timing_known;
    const std::optional<BodyVelocity> velocity =
        compensate ? std::optional<BodyVelocity>(compensation_velocity(prior)) : std::nullopt;
    const double extra_radius = velocity_known_ ? 0.0 : config_.registration.uncertain_prior_radius_m;
    const std::vector<SurfacePoint> computed =
        in.surface_body ? std::vector<SurfacePoint>{} : compute_surface_points(in.points, config_.surface);
    const std::vector<SurfacePoint>& surface_raw = in.surface_body ? *in.surface_body : computed;
    FrameFit f = fit(in, surface_raw, velocity, prior.T_world_body, extra_radius, false);
    if (!initialised_) {
        OdometryOutput out = first_frame(in, f.surface);
        out.registration_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return out;
    }
    if (compensate && prior.dt_s > 0.0) {
        if (first_input_ && !velocity_known_)
            first_motion(in, surface_raw, prior, f);
        else
            refine_compensation(in, surface_raw, prior, *velocity, f);
    }

    OdometryOutput out;
    out.seq = in.seq;
    out.stamp_s = in.stamp_s;
    out.input_points = static_cast<int>(in.points.size());
    out.surface_points = static_cast<int>(f.surface.size());
    out.motion_compensated = f.velocity.has_value();
    out.deskew_velocity = f.velocity;
    out.correspondences = f.registration.correspondences;
    out.registration_rounds = f.registration.rounds;
    out.solver_iterations = f.registration.solver_iterations;
    out.registrations = registrations_;
    judge(f.registration, prior, out);
    out.registration_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

    // The yaw change is theta_L + theta_P (paper, after Eq. 6).
    out.used_lodestar = prior.used_lodestar;
    out.theta_L_rad = prior.theta_L_rad;
    out.theta_P_rad = wrap_angle(out.T_world_body.yaw - last_pose_.yaw - prior.theta_L_rad);
    out.keyframe = out.status != OdometryOutput::Status::Failed && is_keyframe(out.T_world_body, in.refreshed_fraction >= 1.0);
    const bool partial = in.refreshed_fraction < 1.0;
    if (out.status != OdometryOutput::Status::Failed && partial) {
        RecentScan scan;
        scan.fraction = std::max(in.refreshed_fraction, 0.0);
        scan.points_world = f.velocity ? compensate_motion(in.points, in.azimuth_times, in.meta, in.stamp_s, *f.velocity)
                                       : in.points;
        for (RadarPoint& p : scan.points_world) p.position_m = out.T_world_body * p.position_m;
        remember(std::move(scan));
    } else if (!partial) {
        recent_.clear();
    }
    if (out.keyframe) {
        if (partial && !recent_.empty())
            submap_.add(keyframe_surface_world(), out.T_world_body);
        else
            submap_.add(transform(f.surface, out.T_world_body), out.T_world_body);
    }
    // Mid-sweep yaws of registered, de-skewed frames (the first keyframe's once the first motion is known).
    MidSweepYaw mid;
    if (out.status != OdometryOutput::Status::Failed && f.velocity)
        mid = mid_sweep_yaw(in, f.surface, *f.velocity, out.T_world_body);
    std::optional<MidSweepYaw> first_mid;
    if (first_input_ && mid.valid && f.velocity) {
        const AcquisitionAges first_ages = acquisition_ages(*first_input_, first_surface_raw_);
        first_mid = MidSweepYaw{first_input_->stamp_s - first_ages.mean,
                                deskew_yaw_offset(*f.velocity, first_ages.mean, first_ages.mean_square), true};
    }
    accept(out, prior, in.refreshed_fraction);
    if (!mid.valid) {
        mid_history_.clear();
    } else {
        if (first_mid && first_mid->valid && std::isfinite(first_mid->t_s)) mid_history_.assign(1, {first_mid->t_s, first_mid->yaw});
        mid_history_.emplace_back(mid.t_s, mid.yaw);
        while (mid_history_.size() > 3) mid_history_.pop_front();
    }
    if (first_input_ && velocity_known_) compensate_first_keyframe(velocity_);
    if (in.want_map_points) out.map_points_world = world_points(in, out);
    return out;
}

OdometryOutput Odometry::first_frame(const OdometryInput& in, const std::vector<SurfacePoint>& surface) {
    OdometryOutput out;
    out.seq = in.seq;
    out.stamp_s = in.stamp_s;
    out.status = OdometryOutput::Status::FirstFrame;
    out.input_points = static_cast<int>(in.points.size());
    out.surface_points = static_cast<int>(surface.size());
    out.keyframe = true;
    submap_.add(surface, Pose2{});
    if (config_.registration.motion_compensation) {
        first_input_ = in;
        first_input_->surface_body.reset();
        first_surface_raw_ = surface;
    }
    initialised_ = true;
    velocity_known_ = false;
    last_deskew_.reset();
    last_lodestar_rate_.reset();
    last_pose_ = Pose2{};
    last_stamp_s_ = in.stamp_s;
    yaw_history_.assign(1, {in.stamp_s, 0.0});
    if (in.want_map_points) out.map_points_world = world_points(in, out);
    return out;
}

void Odometry::judge(const RegistrationResult& r, const Prior& prior, OdometryOutput& out) const {
    using Status = OdometryOutput::Status;
    if (r.success) {
        out.status = Status::Ok;
        out.T_world_body = r.T_world_body;
    } else if (r.degenerate) {
        out.status = Status::Degenerate;
        out.T_world_body = constrained_solution(prior.T_world_body, r, config_.registration.min_information_ratio);
        out.message = r.failure;
    } else {
        out.status = Status::Failed;
        out.T_world_body = prior.T_world_body;
        out.message = "registration: " + r.failure;
        return;
    }
    if (prior.dt_s <= 0.0) return;
    const Pose2 motion = last_pose_.inverse() * out.T_world_body;
    const double speed = motion.distance() / prior.dt_s;
    const double yaw_rate = std::abs(rad_to_deg(motion.yaw)) / prior.dt_s;
    if (speed > config_.registration.max_speed_m_s || yaw_rate > config_.registration.max_yaw_rate_deg_s) {
        out.status = Status::Failed;
        out.T_world_body = prior.T_world_body;
        out.message = fmt::format("implausible motion: {:.1f} m/s, {:.1f} deg/s", speed, yaw_rate);
    }
}

std::optional<double> Odometry::yaw_at(double t_s) const {
    if (yaw_history_.empty() || !std::isfinite(t_s)) return std::nullopt;
    if (t_s < yaw_history_.front().first || t_s > yaw_history_.back().first) return std::nullopt;
    for (std::size_t i = 1; i < yaw_history_.size(); ++i) {
        const auto& [t1, y1] = yaw_history_[i];
        if (t_s > t1) continue;
        const auto& [t0, y0] = yaw_history_[i - 1];
        return t1 > t0 ? y0 + (y1 - y0) * (t_s - t0) / (t1 - t0) : y1;
    }
    return yaw_history_.back().second;
}

std::optional<double> Odometry::yaw_change_from_span(const OdometryInput& in) const {
    const auto& [from_s, to_s] = *in.theta_L_span_s;
    const std::optional<double> yaw_from = yaw_at(from_s);
    if (!yaw_from || yaw_history_.empty() || !(to_s > from_s)) return std::nullopt;
    // yaw(to) = yaw(from) + theta_L, then on to the stamp at the current yaw rate.
    const double yaw_to = *yaw_from + *in.theta_L_rad;
    return yaw_to - yaw_history_.back().second + velocity_.yaw_rate * (in.stamp_s - to_s);
}

std::optional<BodyVelocity> Odometry::revolution_velocity(const Pose2& T_world_body, double stamp_s,
                                                          double refreshed_fraction) const {
    if (!(refreshed_fraction < 1.0)) return std::nullopt;
    // Walk back until the fractions refreshed after the older scan add up to a revolution.
    double covered = std::max(refreshed_fraction, 0.0);
    for (auto it = partial_poses_.rbegin(); it != partial_poses_.rend(); ++it) {
        if (covered >= kRevolutionCovered && stamp_s - it->stamp_s > 0.0)
            return velocity_between(it->T_world_body.inverse() * T_world_body, stamp_s - it->stamp_s);
        covered += it->fraction;
    }
    return std::nullopt;
}

void Odometry::accept(const OdometryOutput& out, const Prior& prior, double refreshed_fraction) {
    const double unwrapped =
        yaw_history_.empty() ? out.T_world_body.yaw
                             : yaw_history_.back().second + wrap_angle(out.T_world_body.yaw - last_pose_.yaw);
    yaw_history_.emplace_back(out.stamp_s, unwrapped);
    while (yaw_history_.size() > 16) yaw_history_.pop_front();
    last_deskew_ = out.status == OdometryOutput::Status::Failed ? std::nullopt : out.deskew_velocity;
    if (out.status == OdometryOutput::Status::Failed) {
        velocity_known_ = false;  // the next frame gates wide: the prior may be off
    } else if (prior.dt_s > 0.0) {
        const BodyVelocity frame_velocity = velocity_between(last_pose_.inverse() * out.T_world_body, prior.dt_s);
        velocity_ = frame_velocity;
        if (const auto revolution = revolution_velocity(out.T_world_body, out.stamp_s, refreshed_fraction)) {
            // The prior's translation over the revolution, its yaw rate the last frame's (a sector's yaw is well
            // constrained, and a ship's rate of turn changes within a revolution).
            velocity_ = *revolution;
            velocity_.yaw_rate = frame_velocity.yaw_rate;
        }
        velocity_known_ = true;
    }
    if (!(refreshed_fraction < 1.0)) {
        partial_poses_.clear();
    } else if (out.status != OdometryOutput::Status::Failed) {
        partial_poses_.push_back({out.stamp_s, out.T_world_body, std::max(refreshed_fraction, 0.0)});
        // Keep what the longest baseline needs (a revolution of sectors), bounded.
        double covered = 0.0;
        for (const PartialPose& p : partial_poses_) covered += p.fraction;
        while (partial_poses_.size() > 1 && covered - partial_poses_.front().fraction >= 2.0 * kRevolutionCovered) {
            covered -= partial_poses_.front().fraction;
            partial_poses_.pop_front();
        }
        while (partial_poses_.size() > 32) partial_poses_.pop_front();
    }
    last_pose_ = out.T_world_body;
    last_stamp_s_ = out.stamp_s;
}

void Odometry::compensate_first_keyframe(const BodyVelocity& velocity) {
    if (submap_.first_pose().distance() == 0.0 && submap_.first_pose().yaw == 0.0) deskew_first_keyframe(velocity);
    first_input_.reset();
    first_surface_raw_.clear();
}

void Odometry::deskew_first_keyframe(const BodyVelocity& velocity) {
    const OdometryInput& first = *first_input_;
    submap_.replace_oldest(compensate_motion(first_surface_raw_, first.azimuth_times, first.meta, first.stamp_s, velocity));
}

void Odometry::restore_first_keyframe() { submap_.replace_oldest(first_surface_raw_); }

void Odometry::remember(RecentScan scan) {
    recent_.push_back(std::move(scan));
    // Drop the oldest scans while the others still cover a revolution.
    double covered = 0.0;
    for (const RecentScan& r : recent_) covered += r.fraction;
    while (recent_.size() > 1 && covered - recent_.front().fraction >= 1.0) {
        covered -= recent_.front().fraction;
        recent_.pop_front();
    }
}

std::vector<SurfacePoint> Odometry::keyframe_surface_world() const {
    PointCloud all;
    std::size_t total = 0;
    for (const RecentScan& r : recent_) total += r.points_world.size();
    all.reserve(total);
    for (const RecentScan& r : recent_) all.insert(all.end(), r.points_world.begin(), r.points_world.end());
    return compute_surface_points(all, config_.surface);
}

bool Odometry::is_keyframe(const Pose2& T_world_body, bool full_revolution) const {
    if (submap_.empty()) return true;
    // The first keyframe is taken before any velocity is known (its sweep not de-skewed, or de-skewed with a
    // guess): the first full revolution registered after it is a keyframe too, whatever the spacing. (A partial
    // scan is not: its keyframe would hold less than a revolution of de-skewed points.)
    // The first keyframe is the origin (first_frame); with submap_keyframes 1 the submap always holds one, so the
    // size alone does not say that the only keyframe is still the first.
    const Pose2 last = submap_.last_pose();
    if (full_revolution && submap_.size() == 1 && last.distance() == 0.0 && last.yaw == 0.0) return true;
    const Pose2 since = submap_.last_pose().inverse() * T_world_body;
    return since.distance() > config_.registration.keyframe_distance_m ||
           std::abs(since.yaw) > deg_to_rad(config_.registration.keyframe_rotation_deg);
}

OdometryOutput Odometry::skip(std::uint64_t seq, double stamp_s, std::string reason) {
    OdometryOutput out;
    out.seq = seq;
    out.stamp_s = stamp_s;
    out.status = OdometryOutput::Status::Failed;
    out.message = std::move(reason);
    if (!initialised_) return out;  // nothing to predict from: the next good frame becomes the origin
    const Prior prior = predict(stamp_s, std::nullopt);
    last_lodestar_rate_.reset();
    out.T_world_body = prior.T_world_body;
    out.theta_P_rad = wrap_angle(out.T_world_body.yaw - last_pose_.yaw);
    // A frame lost upstream does not end a run of partial scans.
    accept(out, prior, partial_poses_.empty() ? 1.0 : partial_poses_.back().fraction);
    return out;
}

std::string Odometry::describe() const {
    const Config& c = config_;
    return fmt::format(
        "features {} (k {}), surface points r {:.2f} m (>= {} points, condition <= {:.0g}, intensity weight {}), "
        "{}, LodeStar rotation prior {}, motion prior {}, motion compensation {}",
        to_string(c.features.mode), c.features.k, c.surface.radius_m, c.surface.min_points, c.surface.max_condition,
        c.surface.weight_intensity ? fmt::format("max(I - {}, 0)", c.surface.intensity_offset) : std::string("off"),
        lodestar::describe(c.registration), c.descriptor.enabled ? "on" : "off",
        c.registration.constant_velocity_prior ? "constant velocity" : "none",
        c.registration.motion_compensation ? "on" : "off");
}

}  // namespace lodestar
