// Scan-to-submap registration: known transforms recovered on a synthetic marine scene, symmetry, degeneracy.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "stages/parallel_for.hpp"
#include "stages/registration.hpp"
#include "stages/registration/association.hpp"
#include "stages/registration/ceres_solver.hpp"
#include "stages/registration/gauss_newton_solver.hpp"
#include "stages/registration/point_to_distribution.hpp"
#include "stages/registration/point_to_line.hpp"
#include "stages/registration/point_to_point.hpp"
#include "stages/registration/robust_kernel.hpp"
#include "stages/registration/round_problem.hpp"
#include "stages/surface_points.hpp"
#include "stages_synthetic_world.hpp"
#include "test_support.hpp"

using namespace lodestar;

namespace {

constexpr double kPixel = 2.7;  // metres per pixel of the simulated radar

SurfaceConfig surface_config() {
    SurfaceConfig c;
    c.radius_m = 3.0 * kPixel;
    c.min_spread_m = c.radius_m / 100.0;
    return c;
}

RegistrationConfig registration_config(CostType cost, LossType loss) {
    RegistrationConfig c;
    c.cost = cost;
    c.loss = loss;
    c.loss_scale_m = kPixel;
    c.association_radius_m = 2.0 * surface_config().radius_m;
    return c;
}

struct Scene {
    std::vector<SurfacePoint> target_world;  ///< keyframe at T_world_target
    std::vector<SurfacePoint> source_body;   ///< scan at T_world_source
};

Scene make_scene(const test::SyntheticWorld& world, const Pose2& T_world_target, const Pose2& T_world_source,
                 unsigned seed, const test::ScanOptions& options = {}) {
    std::mt19937 rng(seed);
    const SurfaceConfig sc = surface_config();
    Scene s;
    s.target_world = transform(compute_surface_points(test::scan_world(world, T_world_target, rng, options), sc),
                               T_world_target);
    s.source_body = compute_surface_points(test::scan_world(world, T_world_source, rng, options), sc);
    return s;
}

Submap one_keyframe(std::vector<SurfacePoint> world_points, const Pose2& T_world_keyframe) {
    Submap m(3, surface_config().radius_m);
    m.add(std::move(world_points), T_world_keyframe);
    return m;
}

double translation_error(const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }
double rotation_error_deg(const Pose2& a, const Pose2& b) { return std::abs(rad_to_deg(wrap_angle(a.yaw - b.yaw))); }

}  // namespace

TEST_CASE("registration recovers known transforms on a marine scene") {
    const auto world = test::marine_world();
    const Pose2 T_world_target{0.0, 0.0, 0.0};
    // Motions up to 30 m and 20 degrees. The rotation guess is off by up to 1 degree (a LodeStar-like estimate);
    // the translation guess is zero, so the first round gates wide (an uncertain prior).
    const std::vector<Pose2> motions = {{30.0, 0.0, deg_to_rad(0.0)},   {-12.0, 21.0, deg_to_rad(20.0)},
                                        {5.0, -25.0, deg_to_rad(-12.0)}, {18.0, 18.0, deg_to_rad(-20.0)},
                                        {2.0, 1.0, deg_to_rad(3.0)},     {-28.0, -6.0, deg_to_rad(8.0)}};
    const std::vector<std::pair<CostType, LossType>> variants = {{CostType::PointToLine, LossType::Cauchy},
                                                                 {CostType::PointToLine, LossType::Huber},
                                                                 {CostType::PointToPoint, LossType::Cauchy},
                                                                 {CostType::PointToPoint, LossType::Huber},
                                                                 {CostType::PointToDistribution, LossType::Cauchy}};
    unsigned seed = 10;
    for (const auto& [cost, loss] : variants) {
        const RegistrationConfig config = registration_config(cost, loss);
        for (const Pose2& motion : motions) {
            const Pose2 T_world_source = T_world_target * motion;
            const Scene scene = make_scene(world, T_world_target, T_world_source, ++seed);
            const Submap submap = one_keyframe(scene.target_world, T_world_target);
            const double yaw_error = deg_to_rad(seed % 2 ? 1.0 : -0.7);
            const Pose2 guess{0.0, 0.0, motion.yaw + yaw_error};
            const auto t0 = std::chrono::steady_clock::now();
            const RegistrationResult r = register_scan(scene.source_body, submap, guess, config, 30.0);
            const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            INFO(std::string(to_string(cost)) << "/" << to_string(loss) << " motion (" << motion.x << ", " << motion.y << ", "
                                    << rad_to_deg(motion.yaw) << " deg): err " << translation_error(r.T_world_body, T_world_source)
                                    << " m " << rotation_error_deg(r.T_world_body, T_world_source) << " deg, "
                                    << r.correspondences << " corr, " << r.rounds << " rounds, info "
                                    << r.information_ratio << ", " << ms << " ms " << r.failure);
            // Point-to-point snaps cell means of two differently placed grids: biased by up to ~0.2 r.
            const double tolerance_m = cost == CostType::PointToPoint ? 1.5 : 0.25;
            CHECK(r.success);
            CHECK(translation_error(r.T_world_body, T_world_source) < tolerance_m);
            CHECK(rotation_error_deg(r.T_world_body, T_world_source) < 0.05);
        }
    }
}

TEST_CASE("forward and inverse registration are consistent") {
    const auto world = test::marine_world();
    const Pose2 T_world_a{100.0, -40.0, deg_to_rad(30.0)};
    const Pose2 T_a_b{14.0, -9.0, deg_to_rad(6.0)};
    const Pose2 T_world_b = T_world_a * T_a_b;
    std::mt19937 rng(77);
    const SurfaceConfig sc = surface_config();
    const auto surface_a = compute_surface_points(test::scan_world(world, T_world_a, rng), sc);
    const auto surface_b = compute_surface_points(test::scan_world(world, T_world_b, rng), sc);
    for (CostType cost : {CostType::PointToLine, CostType::PointToPoint}) {
        const RegistrationConfig config = registration_config(cost, LossType::Cauchy);
        // b registered to a (a is the world here), and a registered to b.
        const RegistrationResult forward = register_scan(surface_b, one_keyframe(surface_a, {}),
                                                         {T_a_b.x + 3.0, T_a_b.y - 2.0, T_a_b.yaw + 0.01}, config);
        const Pose2 T_b_a = T_a_b.inverse();
        const RegistrationResult inverse = register_scan(surface_a, one_keyframe(surface_b, {}),
                                                         {T_b_a.x - 2.0, T_b_a.y + 3.0, T_b_a.yaw - 0.01}, config);
        CAPTURE(std::string(to_string(cost)));
        REQUIRE(forward.success);
        REQUIRE(inverse.success);
        const Pose2 loop = forward.T_world_body * inverse.T_world_body;
        const double tolerance_m = cost == CostType::PointToPoint ? 1.5 : 0.25;
        CHECK(loop.distance() < tolerance_m);
        CHECK(std::abs(rad_to_deg(loop.yaw)) < 0.05);
        CHECK(translation_error(forward.T_world_body, T_a_b) < tolerance_m);
    }
}

TEST_CASE("a straight featureless coast is reported as degenerate, not accepted") {
    const auto world = test::straight_coast_world();  // the coast y = 400 m (world)
    const Pose2 T_world_source{25.0, -6.0, deg_to_rad(2.0)};
    const Scene scene = make_scene(world, {}, T_world_source, 5);
    REQUIRE(scene.source_body.size() > 100);
    const Submap submap = one_keyframe(scene.target_world, {});
    const Pose2 guess{15.0, 0.0, deg_to_rad(2.3)};
    for (CostType cost : {CostType::PointToLine, CostType::PointToPoint, CostType::PointToDistribution}) {
        const RegistrationResult r = register_scan(scene.source_body, submap, guess, registration_config(cost, LossType::Cauchy));
        CAPTURE(std::string(to_string(cost)));
        CAPTURE(r.failure);
        CHECK(!r.success);
        CHECK(r.degenerate);
        CHECK(r.information_ratio < 0.02);
        if (!r.degenerate) continue;
        // The constrained directions (across the coast, and heading) are taken from the solution, the
        // unconstrained one (along the coast) from the guess.
        const Pose2 constrained = constrained_solution(guess, r, 0.02);
        CHECK(std::abs(constrained.y - T_world_source.y) < 0.5);
        CHECK(std::abs(constrained.x - guess.x) < 1.0);
        CHECK(rotation_error_deg(constrained, T_world_source) < 0.1);
    }
}

TEST_CASE("registration failures are reported") {
    const auto world = test::marine_world();
    const Scene scene = make_scene(world, {}, {10.0, 5.0, 0.05}, 9);
    const RegistrationConfig config = registration_config(CostType::PointToLine, LossType::Cauchy);
    SUBCASE("empty submap") {
        const RegistrationResult r = register_scan(scene.source_body, Submap(3, 8.1), {}, config);
        CHECK(!r.success);
        CHECK(!r.failure.empty());
    }
    SUBCASE("too few source points") {
        std::vector<SurfacePoint> few(scene.source_body.begin(), scene.source_body.begin() + 5);
        const RegistrationResult r = register_scan(few, one_keyframe(scene.target_world, {}), {10.0, 5.0, 0.05}, config);
        CHECK(!r.success);
        CHECK(r.T_world_body.x == 10.0);
    }
    SUBCASE("a guess far outside the capture range") {
        const RegistrationResult r =
            register_scan(scene.source_body, one_keyframe(scene.target_world, {}), {10.0, 5.0, deg_to_rad(25.0)}, config);
        CAPTURE(r.failure);
        CAPTURE(r.T_world_body.x);
        CAPTURE(r.T_world_body.y);
        CAPTURE(r.T_world_body.yaw);
        CAPTURE(r.inlier_fraction);
        CAPTURE(r.correspondences);
        CHECK(!r.success);
    }
    SUBCASE("a scene from elsewhere") {
        const Scene other = make_scene(test::straight_coast_world(), {}, {}, 11);
        const RegistrationResult r =
            register_scan(scene.source_body, one_keyframe(other.target_world, {}), {10.0, 5.0, 0.05}, config);
        CAPTURE(r.failure);
        CAPTURE(r.inlier_fraction);
        CAPTURE(r.correspondences);
        CHECK(!r.success);
    }
}

TEST_CASE("a submap of several keyframes, and registration time") {
    const auto world = test::marine_world();
    std::mt19937 rng(21);
    const SurfaceConfig sc = surface_config();
    Submap submap(3, sc.radius_m);
    const std::vector<Pose2> keyframes = {{0.0, 0.0, 0.0}, {12.0, 2.0, 0.05}, {24.0, 5.0, 0.1}};
    for (const Pose2& T : keyframes)
        submap.add(transform(compute_surface_points(test::scan_world(world, T, rng), sc), T), T);
    CHECK(submap.size() == 3);
    const Pose2 truth{36.0, 9.0, 0.16};
    const PointCloud cloud = test::scan_world(world, truth, rng);
    const RegistrationConfig config = registration_config(CostType::PointToLine, LossType::Cauchy);
    const int repeats = 10;
    RegistrationResult r;
    const std::clock_t c0 = std::clock();
    for (int i = 0; i < repeats; ++i) r = register_scan(compute_surface_points(cloud, sc), submap, {34.0, 7.5, 0.15}, config);
    const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / repeats;
    MESSAGE(cloud.size() << " input points, 3 keyframes: surface points + registration " << cpu_ms << " ms CPU, "
                         << r.correspondences << " correspondences, " << r.rounds << " rounds, "
                         << r.solver_iterations << " LM iterations");
    CHECK(r.success);
    CHECK(translation_error(r.T_world_body, truth) < 0.25);
    CHECK(rotation_error_deg(r.T_world_body, truth) < 0.05);
    CHECK(r.correspondences > 1000);  // up to one match per source point per keyframe
    submap.add({}, {});
    CHECK(submap.size() == 3);  // bounded
}

TEST_CASE("the reweighted Ceres, the robust Ceres and the Gauss-Newton reach the same minimum of Eqs. 5-6") {
    // The robust Ceres solver folds the robust loss into each residual (r = sqrt(alpha rho(e^2) / e^2) e); the
    // default Ceres solver and the Gauss-Newton reweight. Same objective: same solution and the same robust cost.
    const auto world = test::marine_world();
    const Pose2 T_world_target{0.0, 0.0, 0.0};
    const Pose2 motion{14.0, -6.0, deg_to_rad(7.0)};
    const Scene scene = make_scene(world, T_world_target, T_world_target * motion, 77);
    const Submap submap = one_keyframe(scene.target_world, T_world_target);
    const Pose2 guess{motion.x - 3.0, motion.y + 2.0, motion.yaw + deg_to_rad(0.8)};
    for (const CostType cost : {CostType::PointToLine, CostType::PointToPoint, CostType::PointToDistribution}) {
        for (const LossType loss : {LossType::Cauchy, LossType::Huber, LossType::None}) {
          for (const SolverType solver : {SolverType::Ceres, SolverType::CeresRobust}) {
            RegistrationConfig config = registration_config(cost, loss);
            // The same number of rounds for both (every round re-associates): the solvers are compared on the same
            // sequence of problems, not on where each one's convergence test happened to stop.
            config.min_rounds = config.max_rounds;
            config.solver = solver;
            const RegistrationResult with_ceres = register_scan(scene.source_body, submap, guess, config);
            config.solver = SolverType::GaussNewton;
            const RegistrationResult with_gn = register_scan(scene.source_body, submap, guess, config);
            CAPTURE(std::string(to_string(solver)));
            INFO(std::string(to_string(cost)) << "/" << std::string(to_string(loss)) << ": ceres (" << with_ceres.T_world_body.x << ", "
                                 << with_ceres.T_world_body.y << ", " << rad_to_deg(with_ceres.T_world_body.yaw)
                                 << " deg) cost " << with_ceres.final_cost << ", gauss-newton ("
                                 << with_gn.T_world_body.x << ", " << with_gn.T_world_body.y << ", "
                                 << rad_to_deg(with_gn.T_world_body.yaw) << " deg) cost " << with_gn.final_cost << ", rounds " << with_ceres.rounds << " / " << with_gn.rounds);
            REQUIRE(with_ceres.success);
            REQUIRE(with_gn.success);
            CHECK(translation_error(with_ceres.T_world_body, with_gn.T_world_body) < 0.02);
            CHECK(rotation_error_deg(with_ceres.T_world_body, with_gn.T_world_body) < 0.005);
            CHECK(std::abs(with_ceres.final_cost - with_gn.final_cost) <= 1e-3 * with_gn.final_cost + 1e-9);
          }
        }
    }
}

TEST_CASE("ParallelFor covers [0, count) once in fixed chunks, whatever runs them") {
    std::vector<std::pair<std::size_t, std::size_t>> seen;
    const ParallelFor reversed = test::reversed_chunks();
    reversed(10, 3, [&](std::size_t begin, std::size_t end) { seen.emplace_back(begin, end); });
    CHECK(seen == std::vector<std::pair<std::size_t, std::size_t>>{{9, 10}, {6, 9}, {3, 6}, {0, 3}});
    seen.clear();
    ParallelFor{}(10, 4, [&](std::size_t begin, std::size_t end) { seen.emplace_back(begin, end); });
    CHECK(seen == std::vector<std::pair<std::size_t, std::size_t>>{{0, 4}, {4, 8}, {8, 10}});
    seen.clear();
    reversed(0, 4, [&](std::size_t begin, std::size_t end) { seen.emplace_back(begin, end); });
    CHECK(seen.empty());
}

TEST_CASE("the registration is the same, bit for bit, serially, with chunks reversed and on concurrent threads") {
    const auto world = test::marine_world();
    std::mt19937 rng(5);
    const SurfaceConfig sc = surface_config();
    Submap submap(3, sc.radius_m);
    for (const Pose2& T : {Pose2{0.0, 0.0, 0.0}, Pose2{12.0, 2.0, 0.05}, Pose2{24.0, 5.0, 0.1}})
        submap.add(transform(compute_surface_points(test::scan_world(world, T, rng), sc), T), T);
    const Pose2 truth{36.0, 9.0, 0.16};
    const std::vector<SurfacePoint> source = compute_surface_points(test::scan_world(world, truth, rng), sc);
    REQUIRE(source.size() > 512);  // two chunks of association or more, and (3 keyframes) of evaluation

    int parallel_calls = 0;
    const ParallelFor reversed = test::reversed_chunks(&parallel_calls);
    const ParallelFor threads = test::thread_per_chunk(&parallel_calls);
    for (const SolverType solver : {SolverType::Ceres, SolverType::CeresRobust, SolverType::GaussNewton}) {
        RegistrationConfig config = registration_config(CostType::PointToLine, LossType::Cauchy);
        config.solver = solver;
        const Pose2 guess{34.0, 7.5, 0.15};
        const RegistrationResult serial = register_scan(source, submap, guess, config, 5.0);
        REQUIRE(serial.success);
        for (const ParallelFor* parallel : {&reversed, &threads}) {
            parallel_calls = 0;
            const RegistrationResult r = register_scan(source, submap, guess, config, 5.0, false, *parallel);
            CHECK(parallel_calls > 0);
            CHECK(r.success);
            CHECK(r.T_world_body.x == serial.T_world_body.x);
            CHECK(r.T_world_body.y == serial.T_world_body.y);
            CHECK(r.T_world_body.yaw == serial.T_world_body.yaw);
            CHECK(r.final_cost == serial.final_cost);
            CHECK(r.correspondences == serial.correspondences);
            CHECK(r.rounds == serial.rounds);
            CHECK(r.solver_iterations == serial.solver_iterations);
            CHECK(r.information == serial.information);
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
// The parts (src/stages/registration/): residuals, kernels, solvers, association

namespace {

SurfacePoint surface_point(double x, double y, double normal_angle, int count = 12) {
    SurfacePoint p;
    p.mean = {x, y};
    p.normal = {std::cos(normal_angle), std::sin(normal_angle)};
    const Eigen::Vector2d along(-p.normal.y(), p.normal.x());
    p.covariance = 4.0 * along * along.transpose() + 0.04 * p.normal * p.normal.transpose();
    p.planarity = std::log1p(100.0 / 2.0);
    p.point_count = count;
    return p;
}

/// Target surface points on a few coast segments in the world frame, and the same points seen from the body at
/// T_world_body (so every pair is an exact correspondence), with some outliers moved off their line.
struct Correspondences {
    std::vector<SurfacePoint> target_world, source_body;
    std::vector<Match> matches;
};

Correspondences exact_correspondences(const Pose2& T_world_body, unsigned seed, double outlier_fraction = 0.1) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Correspondences c;
    const Pose2 T_body_world = T_world_body.inverse();
    for (int i = 0; i < 400; ++i) {
        // Four straight coasts in different directions, 300-900 m away.
        const int segment = i % 4;
        const double angle = 0.4 + segment * 1.3, along = 250.0 * u(rng);
        const Eigen::Vector2d base = (350.0 + 150.0 * segment) * Eigen::Vector2d(std::cos(angle), std::sin(angle));
        const Eigen::Vector2d direction(-std::sin(angle + 0.3), std::cos(angle + 0.3));
        const Eigen::Vector2d q = base + along * direction;
        c.target_world.push_back(surface_point(q.x(), q.y(), std::atan2(-direction.x(), direction.y())));
        SurfacePoint s = transform(c.target_world.back(), T_body_world);
        if (u(rng) < 2.0 * outlier_fraction - 1.0) s.mean += 6.0 * s.normal;  // off its line by 6 m
        c.source_body.push_back(s);
    }
    for (std::size_t i = 0; i < c.target_world.size(); ++i)
        c.matches.push_back({&c.source_body[i], &c.target_world[i], 1.0 + 0.5 * ((i * 7) % 3)});
    return c;
}

template <class Residual>
void check_linearisation(const typename Residual::Term& term, const double* pose) {
    constexpr int rows = Residual::kRows;
    double e[rows], J[rows * 3];
    Residual::linearize(term, PoseTrig(pose), e, J);
    double e_only[rows];
    Residual::residual(term, PoseTrig(pose), e_only);
    for (int r = 0; r < rows; ++r) CHECK(e_only[r] == doctest::Approx(e[r]).epsilon(1e-12));
    // Central differences of e over (x, y, theta).
    for (int k = 0; k < 3; ++k) {
        const double h = k < 2 ? 1e-4 : 1e-7;
        double plus[3] = {pose[0], pose[1], pose[2]}, minus[3] = {pose[0], pose[1], pose[2]};
        plus[k] += h;
        minus[k] -= h;
        double e_plus[rows], e_minus[rows];
        Residual::residual(term, PoseTrig(plus), e_plus);
        Residual::residual(term, PoseTrig(minus), e_minus);
        for (int r = 0; r < rows; ++r) {
            CAPTURE(k);
            CAPTURE(r);
            CHECK(J[r * 3 + k] == doctest::Approx((e_plus[r] - e_minus[r]) / (2.0 * h)).epsilon(1e-6).scale(1.0));
        }
    }
    // The linear form: e = v . (cos theta, sin theta, x - origin_x, y - origin_y, 1).
    const double origin_x = pose[0] - 3.0, origin_y = pose[1] + 5.0;
    double v[rows * 5];
    Residual::linear_form(term, origin_x, origin_y, v);
    const double z[5] = {std::cos(pose[2]), std::sin(pose[2]), pose[0] - origin_x, pose[1] - origin_y, 1.0};
    for (int r = 0; r < rows; ++r) {
        double dot = 0.0;
        for (int a = 0; a < 5; ++a) dot += v[r * 5 + a] * z[a];
        CHECK(dot == doctest::Approx(e[r]).epsilon(1e-9).scale(1.0));
    }
}

/// Checks the linearisation of every 37th term of a set of exact correspondences at two poses; returns how many
/// (term, pose) pairs it checked.
template <class Residual>
std::size_t check_residual_linearisations() {
    const Correspondences c = exact_correspondences({120.0, -40.0, 0.3}, 3);
    const ResidualSettings settings{0.25 * kPixel * kPixel};
    const double poses[2][3] = {{118.0, -37.5, 0.31}, {-500.0, 900.0, -2.9}};
    std::size_t checked = 0;
    for (std::size_t i = 0; i < c.matches.size(); i += 37)
        for (const auto& pose : poses) {
            check_linearisation<Residual>(Residual::make(*c.matches[i].source, *c.matches[i].target, 1.0, settings), pose);
            ++checked;
        }
    return checked;
}

/// One round of one residual and solver, from a start 2.5 m and 0.4 deg off a known pose, on exact
/// correspondences: the round's result and how far its pose is from the truth.
struct RoundRecovery {
    RoundResult result;
    double position_error_m = 0.0;
    double yaw_error_rad = 0.0;
};

template <class Residual>
RoundRecovery recover_pose_in_one_round(SolverType solver, LossType loss) {
    const Pose2 truth{120.0, -40.0, deg_to_rad(17.0)};
    const Correspondences c = exact_correspondences(truth, 11, 0.0);
    RegistrationConfig config = registration_config(CostType::PointToLine, loss);
    const RoundProblem<Residual> problem = make_round_problem<Residual>(c.matches, config);
    const SolverSettings settings = SolverSettings::of(config);
    double pose[3] = {truth.x - 2.0, truth.y + 1.5, truth.yaw - deg_to_rad(0.4)};
    RoundResult r;
    switch (solver) {
        case SolverType::Ceres: r = solve_ceres_reweighted(problem, settings, pose, ParallelFor{}); break;
        case SolverType::CeresRobust: r = solve_ceres(problem, settings, pose, ParallelFor{}); break;
        case SolverType::GaussNewton: r = solve_gauss_newton(problem, settings, pose); break;
    }
    return {r, std::hypot(pose[0] - truth.x, pose[1] - truth.y), std::abs(wrap_angle(pose[2] - truth.yaw))};
}

}  // namespace

TEST_CASE("each residual's Jacobian and linear form agree with its residual (finite differences)") {
    // 400 correspondences, every 37th at two poses: 11 x 2 linearisations per residual.
    CHECK(check_residual_linearisations<PointToLine>() == 22);
    CHECK(check_residual_linearisations<PointToPoint>() == 22);
    CHECK(check_residual_linearisations<PointToDistribution>() == 22);
}

TEST_CASE("the robust kernels: rho' and q' are the derivatives of rho and q = rho / s") {
    for (const LossType type : {LossType::Cauchy, LossType::Huber, LossType::None}) {
        const RobustKernel kernel = RobustKernel::of(type, 2.5);
        CAPTURE(std::string(to_string(type)));
        for (const double s : {1e-9, 0.01, 1.0, 5.9, 6.5, 30.0, 400.0}) {
            CAPTURE(s);
            double derivative = 0.0;
            const double rho = kernel.rho(s, derivative);
            CHECK(kernel.weight(s) == doctest::Approx(derivative).epsilon(1e-12));
            const double h = 1e-6 * std::max(s, 1e-3);
            double unused = 0.0;
            const double numeric = (kernel.rho(s + h, unused) - kernel.rho(s - std::min(h, s), unused)) / (h + std::min(h, s));
            CHECK(derivative == doctest::Approx(numeric).epsilon(1e-5));
            double q = 0.0, dq = 0.0;
            kernel.ratio(s, q, dq);
            // (rho / s loses digits to the rounding of log(1 + s / b) for tiny s; q is then its series.)
            if (s >= 1e-3) CHECK(q == doctest::Approx(rho / s).epsilon(1e-9));
            else CHECK(q == doctest::Approx(1.0).epsilon(1e-6));
            double q_plus = 0.0, q_minus = 0.0, d = 0.0;
            kernel.ratio(s + h, q_plus, d);
            kernel.ratio(s - std::min(h, s), q_minus, d);
            CHECK(dq == doctest::Approx((q_plus - q_minus) / (h + std::min(h, s))).epsilon(1e-4).scale(1e-9));
        }
        // rho(s) ~ s near 0, and the Cauchy and Huber kernels flatten far away.
        double derivative = 0.0;
        CHECK(kernel.rho(1e-8, derivative) == doctest::Approx(1e-8).epsilon(1e-6));
        if (type != LossType::None) CHECK(kernel.weight(1e4) < 0.1);
    }
}

TEST_CASE("each residual with each solver recovers a known rotation and translation") {
    for (const SolverType solver : {SolverType::Ceres, SolverType::CeresRobust, SolverType::GaussNewton}) {
        for (const LossType loss : {LossType::Cauchy, LossType::Huber, LossType::None}) {
            const std::pair<const char*, RoundRecovery> recoveries[] = {
                {"point-to-line", recover_pose_in_one_round<PointToLine>(solver, loss)},
                {"point-to-point", recover_pose_in_one_round<PointToPoint>(solver, loss)},
                {"point-to-distribution", recover_pose_in_one_round<PointToDistribution>(solver, loss)}};
            for (const auto& [residual, r] : recoveries) {
                CAPTURE(std::string(to_string(solver)));
                CAPTURE(std::string(to_string(loss)));
                CAPTURE(residual);
                REQUIRE(r.result.usable);
                CHECK(r.result.iterations >= 1);
                CHECK(r.position_error_m < 1e-3);
                CHECK(r.yaw_error_rad < 1e-5);
                CHECK(r.result.cost < 1e-6);
            }
        }
    }
}

TEST_CASE("the association's reused candidates give the matches of fresh grid queries") {
    const auto world = test::marine_world();
    std::mt19937 rng(8);
    const SurfaceConfig sc = surface_config();
    Submap submap(3, sc.radius_m);
    for (const Pose2& T : {Pose2{0.0, 0.0, 0.0}, Pose2{12.0, 2.0, 0.05}, Pose2{24.0, 5.0, 0.1}})
        submap.add(transform(compute_surface_points(test::scan_world(world, T, rng), sc), T), T);
    const std::vector<SurfacePoint> source = compute_surface_points(test::scan_world(world, {36.0, 9.0, 0.16}, rng), sc);
    const RegistrationConfig config = registration_config(CostType::PointToLine, LossType::Cauchy);
    const double r = config.association_radius_m;
    Association reused(source, submap, config, ParallelFor{});
    // Poses and gates as over the rounds: a wide first gate, then smaller steps, one beyond the cache (a re-query).
    const std::vector<std::pair<Pose2, double>> rounds = {{{31.0, 6.0, 0.14}, 2.0 * r}, {{34.0, 8.0, 0.155}, r},
                                                          {{35.5, 8.8, 0.159}, 0.5 * r}, {{36.0, 9.0, 0.16}, 0.5 * r},
                                                          {{60.0, 30.0, 0.2}, 0.5 * r}};
    std::size_t previous_queries = 0;
    for (std::size_t k = 0; k < rounds.size(); ++k) {
        const auto& [pose, gate] = rounds[k];
        const std::vector<Match> got = reused.match(pose, gate, std::max(gate, r));
        Association fresh(source, submap, config, ParallelFor{});
        const std::vector<Match> expected = fresh.match(pose, gate, gate);
        CAPTURE(k);
        REQUIRE(got.size() == expected.size());
        if (k < 4) CHECK(got.size() > 500);
        for (std::size_t i = 0; i < got.size(); ++i) {
            CHECK(got[i].source == expected[i].source);
            CHECK(got[i].target == expected[i].target);
            CHECK(got[i].weight == expected[i].weight);
        }
        // Every point queried its grids in the first round; later only the points that moved beyond their cache
        // (a few over the converging rounds, many for the far jump).
        const std::size_t queries = reused.grid_queries();
        if (k == 0) CHECK(queries == source.size() * submap.size());
        if (k > 0) CHECK(queries >= previous_queries);
        if (k == 3) CHECK(queries < 2 * source.size() * submap.size());
        if (k == 4) CHECK(queries > previous_queries + source.size());
        previous_queries = queries;
    }
}
