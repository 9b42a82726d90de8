// Scan-to-submap registration: known transforms recovered on a synthetic marine scene, symmetry, degeneracy.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <random>
#include <thread>
#include <vector>

#include "stages/parallel_for.hpp"
#include "stages/registration.hpp"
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

TEST_CASE("Ceres and the hand-written Gauss-Newton reach the same minimum of Eqs. 5-6") {
    // The Ceres solver folds the robust loss into each residual (r = sqrt(alpha rho(e^2) / e^2) e); the
    // Gauss-Newton reweights. Same objective: same solution and the same robust cost there.
    const auto world = test::marine_world();
    const Pose2 T_world_target{0.0, 0.0, 0.0};
    const Pose2 motion{14.0, -6.0, deg_to_rad(7.0)};
    const Scene scene = make_scene(world, T_world_target, T_world_target * motion, 77);
    const Submap submap = one_keyframe(scene.target_world, T_world_target);
    const Pose2 guess{motion.x - 3.0, motion.y + 2.0, motion.yaw + deg_to_rad(0.8)};
    for (const CostType cost : {CostType::PointToLine, CostType::PointToPoint, CostType::PointToDistribution}) {
        for (const LossType loss : {LossType::Cauchy, LossType::Huber, LossType::None}) {
            RegistrationConfig config = registration_config(cost, loss);
            config.solver = SolverType::Ceres;
            const RegistrationResult with_ceres = register_scan(scene.source_body, submap, guess, config);
            config.solver = SolverType::GaussNewton;
            const RegistrationResult with_gn = register_scan(scene.source_body, submap, guess, config);
            INFO(to_string(cost) << "/" << to_string(loss) << ": ceres (" << with_ceres.T_world_body.x << ", "
                                 << with_ceres.T_world_body.y << ", " << rad_to_deg(with_ceres.T_world_body.yaw)
                                 << " deg) cost " << with_ceres.final_cost << ", gauss-newton ("
                                 << with_gn.T_world_body.x << ", " << with_gn.T_world_body.y << ", "
                                 << rad_to_deg(with_gn.T_world_body.yaw) << " deg) cost " << with_gn.final_cost);
            REQUIRE(with_ceres.success);
            REQUIRE(with_gn.success);
            CHECK(translation_error(with_ceres.T_world_body, with_gn.T_world_body) < 0.02);
            CHECK(rotation_error_deg(with_ceres.T_world_body, with_gn.T_world_body) < 0.005);
            CHECK(std::abs(with_ceres.final_cost - with_gn.final_cost) <= 1e-3 * with_gn.final_cost + 1e-9);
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
    for (const SolverType solver : {SolverType::Ceres, SolverType::GaussNewton}) {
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
