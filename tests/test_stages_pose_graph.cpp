// The 2D pose graph: a known loop error is distributed, a wrong loop is switched off and changes nothing.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <vector>

#include "model/pose.hpp"
#include "stages/pose_graph.hpp"
#include "test_support.hpp"

using namespace lodestar;

namespace {

constexpr double kPi = std::numbers::pi;

/// A 400 m square driven counter-clockwise, a node every 10 m (41 nodes: the last is back at the start).
std::vector<Pose2> square_ground_truth() {
    std::vector<Pose2> poses;
    Pose2 T{0.0, 0.0, 0.0};
    poses.push_back(T);
    for (int side = 0; side < 4; ++side) {
        for (int k = 0; k < 10; ++k) {
            const bool corner = k == 9;
            T = T * Pose2{10.0, 0.0, corner ? kPi / 2 : 0.0};
            poses.push_back(T);
        }
    }
    return poses;
}

/// Odometry with a systematic drift: every motion turned by 0.02 deg more (0.2 deg / 100 m), and on the first
/// two sides scaled by 1.01 (a constant scale error would cancel on a closed loop).
std::vector<Pose2> drifted_relative(const std::vector<Pose2>& truth) {
    std::vector<Pose2> rel;
    for (std::size_t i = 0; i + 1 < truth.size(); ++i) {
        Pose2 d = truth[i].inverse() * truth[i + 1];
        const double scale = i < truth.size() / 2 ? 1.01 : 1.0;
        d.x *= scale;
        d.y *= scale;
        d.yaw = wrap_angle(d.yaw + deg_to_rad(0.02));
        rel.push_back(d);
    }
    return rel;
}

Eigen::Matrix3d registration_like_covariance() {
    return Eigen::Vector3d(0.05 * 0.05, 0.05 * 0.05, std::pow(deg_to_rad(0.02), 2)).asDiagonal();
}

Eigen::Matrix3d loop_covariance() {
    return Eigen::Vector3d(0.1 * 0.1, 0.1 * 0.1, std::pow(deg_to_rad(0.1), 2)).asDiagonal();
}

/// The odometry graph: nodes at the composed drifted motions, odometry edges.
PoseGraph odometry_graph(const std::vector<Pose2>& rel, std::vector<Pose2>& odometry) {
    PoseGraph g;
    odometry.assign(1, Pose2{});
    g.add_node(0, odometry[0]);
    for (std::size_t i = 0; i < rel.size(); ++i) {
        odometry.push_back(odometry.back() * rel[i]);
        g.add_node(i + 1, odometry.back());
        g.add_odometry(i, i + 1, rel[i], registration_like_covariance());
    }
    return g;
}

double max_error(const std::vector<Pose2>& a, const std::vector<Pose2>& b) {
    double e = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) e = std::max(e, std::hypot(a[i].x - b[i].x, a[i].y - b[i].y));
    return e;
}

double rms_error(const std::vector<Pose2>& a, const std::vector<Pose2>& b) {
    double s = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) s += std::pow(a[i].x - b[i].x, 2) + std::pow(a[i].y - b[i].y, 2);
    return std::sqrt(s / a.size());
}

}  // namespace

TEST_CASE("pose graph: the error of a closed square loop is removed and spread over the loop") {
    const std::vector<Pose2> truth = square_ground_truth();
    std::vector<Pose2> odometry;
    PoseGraph g = odometry_graph(drifted_relative(truth), odometry);
    const std::size_t last = truth.size() - 1;
    // The loop: the last node is where the first was (T_last_first = identity).
    const double closure_before = (odometry[last].inverse() * odometry[0]).distance();
    MESSAGE("closure error before: " << closure_before << " m, RMS error to ground truth "
                                     << rms_error(odometry, truth) << " m");
    REQUIRE(closure_before > 1.5);  // drift of 0.4 % of the path  // the drift is real
    g.add_loop(last, 0, Pose2{}, loop_covariance());
    const PoseGraphSolveReport report = g.optimise();
    CHECK(report.converged);
    CHECK(report.loops_rejected == 0);
    CHECK(g.loop_switch(0) > 0.9);
    const std::vector<Pose2> optimised = g.poses();
    const double closure_after = (optimised[last].inverse() * optimised[0]).distance();
    const double yaw_after = std::abs(wrap_angle(optimised[last].yaw - optimised[0].yaw));
    MESSAGE("closure error after: " << closure_after << " m, " << rad_to_deg(yaw_after) << " deg; RMS error "
                                    << rms_error(optimised, truth) << " m");
    CHECK(closure_after < 0.05 * closure_before);
    const double yaw_before = std::abs(wrap_angle(odometry[last].yaw - odometry[0].yaw));
    CHECK(yaw_after < 0.3 * yaw_before);
    // One loop cannot tell where along the loop the drift arose, so the truth is not recovered exactly, but the
    // trajectory is much closer to it.
    CHECK(rms_error(optimised, truth) < 0.6 * rms_error(odometry, truth));
    // Spread, not dumped on one edge: every relative motion changes by a small part of the closure error.
    double max_edge_change = 0.0;
    for (std::size_t i = 0; i < last; ++i) {
        const Pose2 before = odometry[i].inverse() * odometry[i + 1];
        const Pose2 after = optimised[i].inverse() * optimised[i + 1];
        max_edge_change = std::max(max_edge_change, std::hypot(after.x - before.x, after.y - before.y));
    }
    MESSAGE("largest change of one relative motion: " << max_edge_change << " m");
    CHECK(max_edge_change < 0.1 * closure_before);
    // The first node is the fixed world frame.
    CHECK(optimised[0].distance() == doctest::Approx(0.0));
}

TEST_CASE("pose graph: a wrong loop is switched off and leaves the odometry unchanged") {
    const std::vector<Pose2> truth = square_ground_truth();
    std::vector<Pose2> odometry;
    PoseGraph g = odometry_graph(drifted_relative(truth), odometry);
    // An alias: nodes 10 and 30 (opposite corners, 141 m apart) claimed to be the same place.
    g.add_loop(30, 10, Pose2{0.0, 0.0, kPi}, loop_covariance());
    const PoseGraphSolveReport report = g.optimise();
    CHECK(report.loops_rejected == 1);
    CHECK(g.loop_rejected(0));
    CHECK(g.loop_switch(0) < 0.5);
    CHECK(max_error(g.poses(), odometry) < 1e-3);

    SUBCASE("together with the true loop: the true one is kept, the result is that of the true loop alone") {
        std::vector<Pose2> odometry2;
        PoseGraph with_true = odometry_graph(drifted_relative(truth), odometry2);
        with_true.add_loop(truth.size() - 1, 0, Pose2{}, loop_covariance());
        with_true.optimise();
        g.add_loop(truth.size() - 1, 0, Pose2{}, loop_covariance());
        const PoseGraphSolveReport both = g.optimise();
        CHECK(both.loops_rejected == 1);
        CHECK(g.loop_rejected(0));
        CHECK_FALSE(g.loop_rejected(1));
        CHECK(max_error(g.poses(), with_true.poses()) < 0.01);
    }
}

TEST_CASE("pose graph: incremental use, node correction and bad input") {
    const std::vector<Pose2> truth = square_ground_truth();
    const std::vector<Pose2> rel = drifted_relative(truth);
    PoseGraph g;
    Pose2 odo;
    g.add_node(100, odo);
    for (std::size_t i = 0; i < rel.size(); ++i) {
        odo = odo * rel[i];
        g.add_node(101 + i, odo);
        g.add_odometry(i, i + 1, rel[i], registration_like_covariance());
        if (i == 20) g.optimise();  // optimising midway without loops changes nothing
    }
    g.add_loop(truth.size() - 1, 0, Pose2{}, loop_covariance());
    g.optimise();
    const Pose2 last = g.pose(truth.size() - 1);
    CHECK(std::hypot(last.x, last.y) < 0.1);
    CHECK(g.id(3) == 103);
    // A frame between keyframes follows its keyframe's correction.
    const Pose2 frame_odo = odo * Pose2{1.0, 0.0, 0.0};
    const Pose2 corrected = g.correct(truth.size() - 1, frame_odo);
    CHECK(std::hypot(corrected.x - (last * Pose2{1.0, 0.0, 0.0}).x, corrected.y - (last * Pose2{1.0, 0.0, 0.0}).y) < 1e-9);
    // A node added after the optimisation starts on the corrected trajectory.
    const std::size_t extra = g.add_node(999, odo * Pose2{10.0, 0.0, 0.0});
    CHECK((g.pose(extra).translation() - (last * Pose2{10.0, 0.0, 0.0}).translation()).norm() < 1e-6);

    CHECK(test::error_of([&] { g.add_odometry(0, 5000, Pose2{}, Eigen::Matrix3d::Identity()); }).find("unknown node") !=
          std::string::npos);
    CHECK(test::error_of([&] { g.add_loop(0, 1, Pose2{}, -Eigen::Matrix3d::Identity()); }).find("positive definite") !=
          std::string::npos);
}

TEST_CASE("pose graph: a long voyage of repeated circuits solves quickly and keeps every true loop") {
    // Five laps of the square (205 nodes, 2 km): a loop at every corner of laps 2-5 to the same corner of lap 1.
    const std::vector<Pose2> lap = square_ground_truth();
    std::vector<Pose2> truth;
    for (int l = 0; l < 5; ++l)
        for (std::size_t i = (l == 0 ? 0 : 1); i < lap.size(); ++i) truth.push_back(lap[i]);
    std::vector<Pose2> odometry;
    PoseGraph g = odometry_graph(drifted_relative(truth), odometry);
    int loops = 0;
    for (int l = 1; l < 5; ++l)
        for (int corner = 0; corner < 4; ++corner) {
            const std::size_t j = static_cast<std::size_t>(40 * l + 10 * corner + 10), i = static_cast<std::size_t>(10 * corner + 10);
            g.add_loop(i, j, truth[i].inverse() * truth[j], loop_covariance());
            ++loops;
        }
    const auto t0 = std::chrono::steady_clock::now();
    const PoseGraphSolveReport report = g.optimise();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE(g.nodes() << " nodes, " << loops << " loops: solved in " << ms << " ms, " << report.iterations
                      << " iterations; RMS error " << rms_error(odometry, truth) << " m -> " << rms_error(g.poses(), truth) << " m");
    CHECK(report.loops_rejected == 0);
    CHECK(rms_error(g.poses(), truth) < rms_error(odometry, truth) / 3.0);
    CHECK(ms < 5000.0);
}
