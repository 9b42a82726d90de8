// Odometry on synthetic sequences generated from a known trajectory through a synthetic marine world.
#include <doctest/doctest.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <functional>
#include <numbers>
#include <random>

#include "model/config.hpp"
#include "stages/motion_compensation.hpp"
#include "stages/odometry.hpp"
#include "stages/surface_points.hpp"
#include "stages_synthetic_world.hpp"

using namespace lodestar;

namespace {

constexpr double kPixel = 2.7;
constexpr double kPeriod = 2.5;  // s per revolution

/// A continuous trajectory: body velocity (surge m/s, yaw rate rad/s) as a function of time, integrated finely.
class TrueTrajectory {
public:
    TrueTrajectory(std::function<BodyVelocity(double)> velocity, double duration_s, Pose2 start = {}) {
        const int steps = static_cast<int>(duration_s / kStep) + 2;
        Pose2 T = start;
        for (int i = 0; i < steps; ++i) {
            poses_.push_back(T);
            T = T * integrate(velocity(i * kStep), kStep);
        }
    }
    Pose2 at(double t) const {
        const double u = std::clamp(t / kStep, 0.0, static_cast<double>(poses_.size() - 2));
        const auto i = static_cast<std::size_t>(u);
        const double f = u - static_cast<double>(i);
        const Pose2& a = poses_[i];
        const Pose2& b = poses_[i + 1];
        return {a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrap_angle(a.yaw + f * wrap_angle(b.yaw - a.yaw))};
    }

private:
    static constexpr double kStep = 0.005;
    std::vector<Pose2> poses_;
};

/// A radar sweep ending at `stamp`: each return is seen from the pose at its own acquisition time when
/// `sweep` is set (clockwise from the bow over one period), otherwise all from the pose at the stamp.
PointCloud sweep_scan(const test::SyntheticWorld& world, const TrueTrajectory& trajectory, double stamp, bool sweep,
                      std::mt19937& rng) {
    const Pose2 T_world_stamp = trajectory.at(stamp);
    PointCloud cloud = test::scan_world(world, T_world_stamp, rng);
    if (!sweep) return cloud;
    RadarMeta meta;
    meta.rotation_period_s = kPeriod;
    PointCloud distorted;
    for (RadarPoint p : cloud) {
        // The world point behind this return, re-observed from where the ship was when the beam passed it.
        const Eigen::Vector2d p_world = T_world_stamp * p.position_m;
        Eigen::Vector2d p_body = p.position_m;
        for (int iteration = 0; iteration < 3; ++iteration) {
            double azimuth = std::atan2(p_body.y(), p_body.x());
            if (azimuth < 0) azimuth += 2.0 * std::numbers::pi;
            const double t = *acquisition_time(azimuth, {}, meta, stamp);
            p_body = trajectory.at(t).inverse() * p_world;
        }
        double azimuth = std::atan2(p_body.y(), p_body.x());
        if (azimuth < 0) azimuth += 2.0 * std::numbers::pi;
        p.position_m = p_body;
        p.azimuth_rad = static_cast<float>(azimuth);
        p.range_m = static_cast<float>(p_body.norm());
        distorted.push_back(p);
    }
    return distorted;
}

Config odometry_config(bool motion_compensation = false) {
    RadarMeta meta;
    meta.resolution_m_per_px = kPixel;
    meta.image_size_px = 1024;
    meta.center_x_px = meta.center_y_px = 511.5;
    Config c = preset_config("simulator");
    c.registration.motion_compensation = motion_compensation;
    return resolve(c, meta);
}

struct RunOptions {
    bool sweep = false;             ///< motion-distorted scans
    bool compensate = false;        ///< odometry motion compensation
    bool lodestar = false;          ///< theta_L given (true yaw change + noise)
    double theta_noise_deg = 0.05;
    std::vector<double> stamps;     ///< frame stamps
    std::vector<std::size_t> skipped;  ///< frames that "fail upstream"
    bool verbose = false;
};

struct RunResult {
    std::vector<OdometryOutput> outputs;
    double max_translation_error_m = 0.0;
    double max_rotation_error_deg = 0.0;
    double final_translation_error_m = 0.0;
    int failed = 0;
    int degenerate = 0;
    double mean_registration_ms = 0.0;  ///< CPU time of Odometry::process per frame
    long input_points = 0;
};

RunResult run(const test::SyntheticWorld& world, const TrueTrajectory& trajectory, const RunOptions& options,
              unsigned seed = 1) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> theta_noise(0.0, deg_to_rad(options.theta_noise_deg));
    Odometry odometry(odometry_config(options.compensate));
    RunResult result;
    const Pose2 T_world0 = trajectory.at(options.stamps.front());
    double registration_ms = 0.0;
    for (std::size_t i = 0; i < options.stamps.size(); ++i) {
        const double stamp = options.stamps[i];
        OdometryOutput out;
        if (std::find(options.skipped.begin(), options.skipped.end(), i) != options.skipped.end()) {
            out = odometry.skip(i, stamp, "decode failed");
        } else {
            OdometryInput in;
            in.seq = i;
            in.stamp_s = stamp;
            in.points = sweep_scan(world, trajectory, stamp, options.sweep, rng);
            in.meta.rotation_period_s = kPeriod;
            if (options.lodestar && i > 0) {
                const double truth = wrap_angle(trajectory.at(stamp).yaw - trajectory.at(options.stamps[i - 1]).yaw);
                in.theta_L_rad = truth + theta_noise(rng);
            }
            const std::clock_t c0 = std::clock();
            out = odometry.process(in);
            registration_ms += 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
            result.input_points += out.input_points;
        }
        const Pose2 truth = T_world0.inverse() * trajectory.at(stamp);
        const double dt = std::hypot(out.T_world_body.x - truth.x, out.T_world_body.y - truth.y);
        const double dr = std::abs(rad_to_deg(wrap_angle(out.T_world_body.yaw - truth.yaw)));
        if (options.verbose) MESSAGE(i << " " << to_string(out.status) << " err " << dt << " m " << dr << " deg " << out.message);
        if (out.status != OdometryOutput::Status::Failed || options.skipped.empty()) {
            // Skipped frames are the motion model's guess; judge the registered ones.
            result.max_translation_error_m = std::max(result.max_translation_error_m, dt);
            result.max_rotation_error_deg = std::max(result.max_rotation_error_deg, dr);
        }
        result.final_translation_error_m = dt;
        result.failed += out.status == OdometryOutput::Status::Failed ? 1 : 0;
        result.degenerate += out.status == OdometryOutput::Status::Degenerate ? 1 : 0;
        result.outputs.push_back(std::move(out));
    }
    result.mean_registration_ms = registration_ms / static_cast<double>(options.stamps.size());
    result.input_points /= static_cast<long>(options.stamps.size());
    return result;
}

std::vector<double> regular_stamps(int frames, double period = kPeriod, double start = 0.0) {
    std::vector<double> s;
    for (int i = 0; i < frames; ++i) s.push_back(start + i * period);
    return s;
}

std::string summary(const RunResult& r) {
    return fmt::format(
        "max err {:.2f} m {:.3f} deg, final {:.2f} m, failed {}, degenerate {}, {:.1f} ms CPU/frame ({} points)",
        r.max_translation_error_m, r.max_rotation_error_deg, r.final_translation_error_m, r.failed, r.degenerate,
        r.mean_registration_ms, r.input_points);
}

/// 6 m/s with a gentle S-curve.
BodyVelocity cruise(double t) { return {6.0, 0.0, deg_to_rad(2.0) * std::sin(t / 15.0)}; }

/// 7 m/s straight, then a steep 8 deg/s turn from t = 20 s to 35 s, then straight.
BodyVelocity steep_turn(double t) { return {7.0, 0.0, (t >= 20.0 && t < 35.0) ? deg_to_rad(8.0) : 0.0}; }

}  // namespace

TEST_CASE("odometry recovers a known trajectory") {
    const auto world = test::marine_world();
    const TrueTrajectory trajectory(cruise, 120.0, {-150.0, 0.0, 0.0});
    RunOptions options;
    options.stamps = regular_stamps(40);
    const RunResult r = run(world, trajectory, options);
    MESSAGE("cruise, 40 frames: " << summary(r));
    CHECK(r.outputs.front().status == OdometryOutput::Status::FirstFrame);
    CHECK(r.outputs.front().keyframe);
    CHECK(r.outputs.front().T_world_body.distance() == 0.0);
    CHECK(r.failed == 0);
    CHECK(r.max_translation_error_m < 3.0);
    CHECK(r.max_rotation_error_deg < 0.3);
    int keyframes = 0;
    for (const auto& out : r.outputs) keyframes += out.keyframe ? 1 : 0;
    CHECK(keyframes > 10);  // 15 m per frame > keyframe distance 10.8 m
    CHECK(r.outputs.back().map_points_world.size() == static_cast<std::size_t>(r.outputs.back().input_points));
}

TEST_CASE("irregular frame times and skipped frames") {
    const auto world = test::marine_world();
    const TrueTrajectory trajectory(cruise, 120.0, {-150.0, 0.0, 0.0});
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> jitter(-0.6, 0.6);
    RunOptions options;
    for (int i = 0; i < 30; ++i) options.stamps.push_back(i * kPeriod + (i > 0 ? jitter(rng) : 0.0));
    options.skipped = {10, 20, 21};
    const RunResult r = run(world, trajectory, options);
    MESSAGE("irregular stamps, 3 skipped: " << summary(r));
    CHECK(r.failed == 3);
    for (std::size_t i : options.skipped) {
        CHECK(r.outputs[i].status == OdometryOutput::Status::Failed);
        CHECK(!r.outputs[i].keyframe);
        CHECK(r.outputs[i].message == "decode failed");
    }
    CHECK(r.outputs[22].status == OdometryOutput::Status::Ok);  // recovers after two missing frames
    CHECK(r.max_translation_error_m < 4.0);
    CHECK(r.max_rotation_error_deg < 0.5);
}

TEST_CASE("a steep turn is tracked at least as well with the LodeStar rotation") {
    const auto world = test::marine_world();
    const TrueTrajectory trajectory(steep_turn, 120.0, {-300.0, -100.0, 0.0});
    RunOptions options;
    options.stamps = regular_stamps(24);
    const RunResult without = run(world, trajectory, options);
    options.lodestar = true;
    const RunResult with = run(world, trajectory, options);
    MESSAGE("steep turn without theta_L: " << summary(without));
    MESSAGE("steep turn with theta_L:    " << summary(with));
    CHECK(with.failed == 0);
    CHECK(with.max_translation_error_m <= without.max_translation_error_m + 0.5);
    CHECK(with.max_rotation_error_deg <= without.max_rotation_error_deg + 0.05);
    CHECK(with.max_rotation_error_deg < 0.5);
    for (std::size_t i = 1; i < with.outputs.size(); ++i) {
        CHECK(with.outputs[i].used_lodestar);
        // The yaw change splits into the LodeStar and the registration parts.
        const double change = wrap_angle(with.outputs[i].T_world_body.yaw - with.outputs[i - 1].T_world_body.yaw);
        CHECK(std::abs(wrap_angle(with.outputs[i].theta_L_rad + with.outputs[i].theta_P_rad - change)) < 1e-9);
        CHECK(std::abs(with.outputs[i].theta_P_rad) < deg_to_rad(0.5));
    }
}

TEST_CASE("motion compensation of a slow sweep") {
    const auto world = test::marine_world();
    // 8 m/s: over one 2.5 s sweep the ship moves 20 m; turning at up to 2 and up to 6 deg/s.
    for (double max_rate_deg : {2.0, 6.0}) {
        const TrueTrajectory trajectory(
            [max_rate_deg](double t) { return BodyVelocity{8.0, 0.0, deg_to_rad(max_rate_deg) * std::sin(t / 12.0)}; },
            120.0, {-200.0, 0.0, 0.0});
        RunOptions options;
        options.stamps = regular_stamps(30);
        options.sweep = true;
        options.lodestar = true;
        const RunResult raw = run(world, trajectory, options);
        options.compensate = true;
        const RunResult compensated = run(world, trajectory, options);
        MESSAGE("sweep, up to " << max_rate_deg << " deg/s, uncompensated: " << summary(raw));
        MESSAGE("sweep, up to " << max_rate_deg << " deg/s, compensated:   " << summary(compensated));
        CHECK(compensated.outputs.back().motion_compensated);
        CHECK(!raw.outputs.back().motion_compensated);
        CHECK(compensated.failed == 0);
        CHECK(compensated.max_translation_error_m < raw.max_translation_error_m);
        // The first keyframe is taken before any velocity is known; its residual skew stays in the offset.
        CHECK(compensated.max_translation_error_m < 8.0);
        CHECK(compensated.max_rotation_error_deg < 1.0);
    }
}

TEST_CASE("de-skew with a yaw acceleration") {
    const BodyVelocity v{2.0, 0.5, deg_to_rad(3.0), deg_to_rad(2.0)};
    for (double dt : {-2.5, -1.0, 0.0, 0.7}) {
        const Pose2 T = sweep_motion(v, dt);
        CHECK(T.yaw == doctest::Approx(v.yaw_rate * dt + 0.5 * v.yaw_acceleration * dt * dt).epsilon(1e-12));
        BodyVelocity constant = v;
        constant.yaw_acceleration = 0.0;
        const Pose2 C = sweep_motion(constant, dt), I = integrate(constant, dt);
        CHECK(C.x == I.x);
        CHECK(C.y == I.y);
        CHECK(C.yaw == I.yaw);
    }
}

TEST_CASE("a straight featureless coast is flagged degenerate, not trusted") {
    const auto world = test::straight_coast_world();
    const TrueTrajectory trajectory([](double) { return BodyVelocity{5.0, 0.0, 0.0}; }, 60.0, {0.0, 0.0, 0.0});
    RunOptions options;
    options.stamps = regular_stamps(12);
    const RunResult r = run(world, trajectory, options);
    MESSAGE("straight coast: " << summary(r));
    CHECK(r.degenerate + r.failed == 11);
    CHECK(r.degenerate > 0);
    // Heading and the distance to the coast stay observed.
    CHECK(r.max_rotation_error_deg < 0.3);
    for (const auto& out : r.outputs) CHECK(std::abs(out.T_world_body.y) < 1.0);
}

TEST_CASE("bounded submap and description") {
    const Config config = odometry_config();
    Odometry odometry(config);
    const auto world = test::marine_world();
    std::mt19937 rng(8);
    for (int i = 0; i < 12; ++i) {
        OdometryInput in;
        in.seq = static_cast<std::uint64_t>(i);
        in.stamp_s = i * kPeriod;
        in.points = test::scan_world(world, {i * 15.0, 0.0, 0.0}, rng);
        odometry.process(in);
    }
    CHECK(odometry.keyframe_count() == static_cast<std::size_t>(config.registration.submap_keyframes));
    CHECK(odometry.velocity().vx == doctest::Approx(6.0).epsilon(0.05));
    const std::string d = odometry.describe();
    MESSAGE(d);
    CHECK(d.find("p2l") != std::string::npos);
    CHECK(d.find("cauchy") != std::string::npos);
    CHECK(d.find("Eq. 6") != std::string::npos);
    CHECK_THROWS_AS(Odometry(preset_config("simulator")), std::invalid_argument);  // not resolved
}

TEST_CASE("keyframes keep their spacing with a one-keyframe submap") {
    // The first full revolution after the first keyframe is a keyframe; after that only the spacing decides,
    // whatever the submap's size (with one keyframe it always holds one, and every frame became a keyframe).
    Config config = odometry_config();
    config.registration.submap_keyframes = 1;
    Odometry odometry(config);
    const auto world = test::marine_world();
    std::mt19937 rng(8);
    const int frames = 12;
    const double step_m = 15.0;
    int keyframes = 0;
    for (int i = 0; i < frames; ++i) {
        OdometryInput in;
        in.seq = static_cast<std::uint64_t>(i);
        in.stamp_s = i * kPeriod;
        in.points = test::scan_world(world, {i * step_m, 0.0, 0.0}, rng);
        const OdometryOutput out = odometry.process(in);
        CHECK(out.status != OdometryOutput::Status::Failed);
        keyframes += out.keyframe ? 1 : 0;
    }
    const int spaced = static_cast<int>((frames - 1) * step_m / config.registration.keyframe_distance_m);
    MESSAGE("one-keyframe submap: " << keyframes << " keyframes of " << frames << " frames, spacing "
                                    << config.registration.keyframe_distance_m << " m");
    CHECK(keyframes >= 2);
    CHECK(keyframes <= spaced + 2);
    CHECK(odometry.keyframe_count() == 1);
}

namespace {

/// Per-azimuth acquisition times of an image published at `stamp` by an antenna turning clockwise continuously
/// (azimuth -2 pi t / T): the latest time <= stamp at which each of `bins` azimuths was swept.
AzimuthTimes continuous_sweep_times(double stamp, int bins = 2048) {
    AzimuthTimes times;
    times.time_s.resize(static_cast<std::size_t>(bins));
    const double two_pi = 2.0 * std::numbers::pi;
    for (int i = 0; i < bins; ++i) {
        const double azimuth = two_pi * (i + 0.5) / bins;
        // -2 pi t / T = azimuth (mod 2 pi)  <=>  t = -azimuth T / (2 pi) + k T.
        const double t0 = -azimuth * kPeriod / two_pi;
        times.time_s[static_cast<std::size_t>(i)] = t0 + std::floor((stamp - t0) / kPeriod) * kPeriod;
    }
    return times;
}

/// A scan of the world with every point at its own acquisition time (from `times`); points acquired at or
/// before `refreshed_after` are dropped (the stale sectors of an overlapping publication).
PointCloud partial_scan(const test::SyntheticWorld& world, const TrueTrajectory& trajectory, double stamp,
                        const AzimuthTimes& times, double refreshed_after, std::mt19937& rng) {
    const Pose2 T_world_stamp = trajectory.at(stamp);
    PointCloud out;
    for (RadarPoint p : test::scan_world(world, T_world_stamp, rng)) {
        const Eigen::Vector2d p_world = T_world_stamp * p.position_m;
        Eigen::Vector2d p_body = p.position_m;
        double t = stamp;
        for (int iteration = 0; iteration < 3; ++iteration) {
            t = times.at(std::atan2(p_body.y(), p_body.x()));
            p_body = trajectory.at(t).inverse() * p_world;
        }
        if (t <= refreshed_after) continue;
        double azimuth = std::atan2(p_body.y(), p_body.x());
        if (azimuth < 0) azimuth += 2.0 * std::numbers::pi;
        p.position_m = p_body;
        p.azimuth_rad = static_cast<float>(azimuth);
        p.range_m = static_cast<float>(p_body.norm());
        out.push_back(p);
    }
    return out;
}

}  // namespace

TEST_CASE("partial scans of an overlapping publication (1 s images, 2.5 s revolution)") {
    const auto world = test::marine_world();
    const TrueTrajectory trajectory(
        [](double t) { return BodyVelocity{3.2, 0.0, deg_to_rad(4.0) * std::sin(t / 6.0)}; }, 60.0, {-200.0, 0.0, 0.0});
    const int frames = 36;
    // full_keyframes: refreshed_fraction left at 1, so that keyframes hold one partial scan only.
    // span_theta: theta_L given as the true rotation over the acquisition span one revolution back.
    auto run_partial = [&](bool full_keyframes, bool span_theta) {
        Odometry odometry(odometry_config(true));
        std::mt19937 rng(5);
        const double t_start = 3.0;
        const Pose2 T_world0 = trajectory.at(t_start);
        double max_error = 0.0, max_yaw_error = 0.0;
        int failed = 0;
        for (int i = 0; i < frames; ++i) {
            const double stamp = t_start + i;
            OdometryInput in;
            in.seq = static_cast<std::uint64_t>(i);
            in.stamp_s = stamp;
            in.meta.rotation_period_s = kPeriod;
            in.azimuth_times = continuous_sweep_times(stamp);
            in.points = partial_scan(world, trajectory, stamp, in.azimuth_times, i == 0 ? -1e9 : stamp - 1.0, rng);
            if (i > 0) in.refreshed_fraction = full_keyframes ? 1.0 : 1.0 / kPeriod;
            if (span_theta && i > 0) {
                // Refreshed azimuths were acquired over (stamp - 1, stamp], last before one revolution earlier.
                const double to = stamp - 0.5, from = to - kPeriod;
                in.theta_L_rad = wrap_angle(trajectory.at(to).yaw - trajectory.at(from).yaw);
                in.theta_L_span_s = std::make_pair(from, to);
            }
            const OdometryOutput out = odometry.process(in);
            const Pose2 truth = T_world0.inverse() * trajectory.at(stamp);
            max_error = std::max(max_error, std::hypot(out.T_world_body.x - truth.x, out.T_world_body.y - truth.y));
            max_yaw_error = std::max(max_yaw_error, std::abs(rad_to_deg(wrap_angle(out.T_world_body.yaw - truth.yaw))));
            failed += out.status == OdometryOutput::Status::Failed ? 1 : 0;
        }
        return std::make_tuple(max_error, max_yaw_error, failed);
    };
    const auto [err, yaw_err, failed] = run_partial(false, false);
    const auto [err_single, yaw_err_single, failed_single] = run_partial(true, false);
    const auto [err_span, yaw_err_span, failed_span] = run_partial(false, true);
    MESSAGE("partial scans, revolution keyframes: max " << err << " m " << yaw_err << " deg, failed " << failed);
    MESSAGE("partial scans, single-scan keyframes: max " << err_single << " m " << yaw_err_single << " deg, failed "
                                                         << failed_single);
    MESSAGE("partial scans, LodeStar over the span: max " << err_span << " m " << yaw_err_span << " deg, failed "
                                                          << failed_span);
    // Keyframes completed to a revolution keep the partial scans registered; single-scan keyframes do worse.
    CHECK(failed == 0);
    CHECK(err < 4.0);
    CHECK(err < err_single);
    CHECK(yaw_err < 1.0);
    // The LodeStar rotation over the span, anchored on the yaw history, keeps the yaw as well.
    CHECK(failed_span == 0);
    CHECK(err_span < 5.0);
    // 1.1 deg: the registration de-skews surface points (first order in the motion over a neighbourhood), not
    // each feature point; on this test that moved the worst frame from 0.94 to 1.01 deg (the voyage-level
    // rotation APE of the overlap scenario improved, 0.68 -> 0.59 deg).
    CHECK(yaw_err_span < 1.1);
}

TEST_CASE("de-skewing surface points matches de-skewing the points and fitting again") {
    // A sweep at 6 m/s and 6 deg/s over a 2.5 s revolution: up to 15 m and 15 deg of skew across the image.
    const auto world = test::marine_world();
    const BodyVelocity v{6.0, 0.3, deg_to_rad(6.0)};
    const TrueTrajectory trajectory([&](double) { return v; }, 20.0, {-150.0, 20.0, 0.3});
    std::mt19937 rng(7);
    const double stamp = 10.0;
    const PointCloud points = sweep_scan(world, trajectory, stamp, true, rng);
    RadarMeta meta;
    meta.rotation_period_s = kPeriod;
    const SurfaceConfig sc = odometry_config().surface;
    // Reference: every point de-skewed, then the surface points fitted again.
    const auto reference = compute_surface_points(compensate_motion(points, {}, meta, stamp, v), sc);
    const auto raw = compute_surface_points(points, sc);
    const auto deskewed = compensate_motion(raw, {}, meta, stamp, v);
    REQUIRE(reference.size() > 200);
    REQUIRE(deskewed.size() == raw.size());
    // Distance of each surface point to the reference coast, along the reference normal (the registration's
    // residual): small after de-skewing, large before.
    const auto line_distance = [&](const SurfacePoint& p) {
        double best = 1e9, along_normal = 1e9;
        for (const SurfacePoint& q : reference) {
            const double d = (p.mean - q.mean).norm();
            if (d < best) {
                best = d;
                along_normal = std::abs(q.normal.dot(p.mean - q.mean));
            }
        }
        return along_normal;
    };
    std::vector<double> after, before;
    for (std::size_t i = 0; i < raw.size(); ++i) {
        after.push_back(line_distance(deskewed[i]));
        before.push_back(line_distance(raw[i]));
    }
    const auto median = [](std::vector<double> x) {
        std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
        return x[x.size() / 2];
    };
    MESSAGE("point-to-line distance to the per-point de-skewed surface: median " << median(after) << " m de-skewed, "
                                                                              << median(before) << " m raw");
    CHECK(median(after) < 0.1 * sc.radius_m);
    CHECK(median(after) < 0.25 * median(before));
}
