// Oriented surface points (CFEAR): normals of lines and circles, rejection of ill-conditioned cells, speed.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <numbers>
#include <random>

#include "stages/surface_points.hpp"
#include "stages_synthetic_world.hpp"

using namespace lodestar;

namespace {

SurfaceConfig surface_config(double r = 8.0) {
    SurfaceConfig c;
    c.radius_m = r;
    c.min_spread_m = r / 100.0;
    return c;
}

RadarPoint point_at(const Eigen::Vector2d& p, float intensity = 255.0f) {
    RadarPoint rp;
    rp.position_m = p;
    rp.intensity = intensity;
    rp.range_m = static_cast<float>(p.norm());
    return rp;
}

}  // namespace

TEST_CASE("points along a line give normals perpendicular to it, toward the sensor") {
    std::mt19937 rng(1);
    std::normal_distribution<double> noise(0.0, 0.2);
    const Eigen::Vector2d origin(-300.0, 500.0);
    const Eigen::Vector2d direction = Eigen::Vector2d(0.8, 0.6).normalized();
    PointCloud cloud;
    for (double s = 0.0; s < 600.0; s += 2.7)
        cloud.push_back(point_at(origin + s * direction + Eigen::Vector2d(noise(rng), noise(rng))));
    const auto surface = compute_surface_points(cloud, surface_config());
    REQUIRE(surface.size() > 50);
    for (const SurfacePoint& sp : surface) {
        CHECK(std::abs(sp.normal.dot(direction)) < 0.1);
        CHECK(sp.normal.dot(-sp.mean) > 0.0);  // toward the sensor
        CHECK(sp.point_count >= 6);
        CHECK(sp.planarity > 0.0);
        // The mean lies on the line (noise 0.2 m).
        const Eigen::Vector2d d = sp.mean - origin;
        CHECK(std::abs(d.x() * direction.y() - d.y() * direction.x()) < 0.5);
    }
}

TEST_CASE("points on a circle give radial normals") {
    std::mt19937 rng(2);
    std::normal_distribution<double> noise(0.0, 0.2);
    const Eigen::Vector2d centre(400.0, -200.0);
    const double radius = 120.0;
    PointCloud cloud;
    for (double a = 0.0; a < 2.0 * std::numbers::pi; a += 2.7 / radius)
        cloud.push_back(point_at(centre + (radius + noise(rng)) * Eigen::Vector2d(std::cos(a), std::sin(a))));
    const auto surface = compute_surface_points(cloud, surface_config());
    REQUIRE(surface.size() > 40);
    for (const SurfacePoint& sp : surface) {
        const Eigen::Vector2d radial = (sp.mean - centre).normalized();
        CHECK(std::abs(sp.normal.dot(radial)) > 0.99);
    }
}

TEST_CASE("ill-conditioned cells are rejected") {
    SUBCASE("a single point cluster") {
        PointCloud cloud;
        for (int i = 0; i < 20; ++i) cloud.push_back(point_at({100.0, 50.0}));
        CHECK(compute_surface_points(cloud, surface_config()).empty());
    }
    SUBCASE("a cluster much smaller than the cell") {
        std::mt19937 rng(3);
        std::normal_distribution<double> noise(0.0, 1e-4);
        PointCloud cloud;
        for (int i = 0; i < 20; ++i) cloud.push_back(point_at({100.0 + noise(rng), 50.0 + noise(rng)}));
        CHECK(compute_surface_points(cloud, surface_config()).empty());
    }
    SUBCASE("a perfectly straight line (infinite condition number)") {
        PointCloud cloud;
        for (double s = 0.0; s < 100.0; s += 1.0) cloud.push_back(point_at({s, 200.0}));
        CHECK(compute_surface_points(cloud, surface_config()).empty());
    }
    SUBCASE("too few points") {
        PointCloud cloud;
        for (int i = 0; i < 5; ++i) cloud.push_back(point_at({100.0 + i, 50.0 + (i % 2)}));
        CHECK(compute_surface_points(cloud, surface_config()).empty());
    }
    SUBCASE("zero intensity weight") {
        std::mt19937 rng(4);
        std::normal_distribution<double> noise(0.0, 2.0);
        PointCloud cloud;
        for (int i = 0; i < 30; ++i) cloud.push_back(point_at({100.0 + noise(rng), 50.0 + noise(rng)}, 40.0f));
        SurfaceConfig c = surface_config();
        CHECK(!compute_surface_points(cloud, c).empty());
        c.intensity_offset = 60;
        CHECK(compute_surface_points(cloud, c).empty());
        c.weight_intensity = false;
        CHECK(!compute_surface_points(cloud, c).empty());
    }
}

TEST_CASE("intensity weights pull the mean toward strong returns") {
    PointCloud cloud;
    for (int i = 0; i < 10; ++i) {
        cloud.push_back(point_at({100.0 + 0.3 * i, 50.0}, 100.0f));
        cloud.push_back(point_at({100.0 + 0.3 * i, 52.0}, 250.0f));
    }
    SurfaceConfig c = surface_config();
    const auto weighted = compute_surface_points(cloud, c);
    c.weight_intensity = false;
    const auto plain = compute_surface_points(cloud, c);
    REQUIRE(weighted.size() == 1);
    REQUIRE(plain.size() == 1);
    CHECK(plain[0].mean.y() == doctest::Approx(51.0).epsilon(1e-9));
    CHECK(weighted[0].mean.y() == doctest::Approx(50.0 + 2.0 * 250.0 / 350.0).epsilon(1e-9));
}

TEST_CASE("surface points are deterministic, transform consistently and are fast") {
    std::mt19937 rng(5);
    const auto world = test::marine_world();
    const PointCloud cloud = test::scan_world(world, {30.0, -20.0, 0.3}, rng);
    REQUIRE(cloud.size() > 2000);
    const SurfaceConfig c = surface_config();
    const auto a = compute_surface_points(cloud, c);
    const auto b = compute_surface_points(cloud, c);
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) CHECK(a[i].mean == b[i].mean);

    // Computing in a rotated + translated frame gives the transformed points (up to cell boundaries, so
    // compare the normals of nearby means only through counts and one explicit transform).
    const Pose2 T{12.0, -7.0, 0.4};
    const SurfacePoint moved = transform(a.front(), T);
    CHECK((moved.mean - T * a.front().mean).norm() < 1e-12);
    CHECK(std::abs(moved.normal.dot(T.rotation() * a.front().normal) - 1.0) < 1e-12);
    CHECK((moved.covariance - T.rotation() * a.front().covariance * T.rotation().transpose()).norm() < 1e-9);

    const int repeats = 50;
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    std::size_t total = 0;
    for (int i = 0; i < repeats; ++i) total += compute_surface_points(cloud, c).size();
    const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / repeats;
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / repeats;
    MESSAGE(cloud.size() << " points -> " << a.size() << " surface points in " << cpu_ms << " ms CPU (" << ms
                         << " ms wall)");
    CHECK(total == a.size() * repeats);
    // Budget: well under 1 ms in Release; generous for debug builds. gcc's address+undefined instrumentation at -O1
    // (scripts/sanitize.sh) measured 8 ms, so sanitizer builds get their own bound.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
    const double budget_ms = 40.0;
#else
    const double budget_ms = 5.0;
#endif
    CHECK(cpu_ms < budget_ms);
}
