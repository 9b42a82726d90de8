#pragma once
// A synthetic marine world for the surface/registration/odometry tests: coastline polylines and islands in the
// world frame, scanned from a body pose as 2-D radar returns (~2.7 m spacing, noise, clutter outliers).
#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "model/points.hpp"
#include "model/pose.hpp"

namespace lodestar::test {

using Polyline = std::vector<Eigen::Vector2d>;

struct SyntheticWorld {
    std::vector<Polyline> shapes;  ///< world frame; closed shapes repeat their first vertex
};

inline Polyline island(const Eigen::Vector2d& centre, double radius_m, int lobes, double lobe_m) {
    Polyline p;
    const int n = 48;
    for (int i = 0; i <= n; ++i) {
        const double a = 2.0 * std::numbers::pi * i / n;
        const double r = radius_m + lobe_m * std::sin(lobes * a + 0.3 * lobes);
        p.push_back(centre + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
    }
    return p;
}

/// A winding coast to port and a rougher one to starboard with several islands in between.
inline SyntheticWorld marine_world() {
    SyntheticWorld w;
    Polyline north, south;
    for (double x = -3000.0; x <= 3000.0; x += 20.0) {
        north.push_back({x, 700.0 + 90.0 * std::sin(x / 170.0) + 35.0 * std::sin(x / 47.0 + 1.0)});
        south.push_back({x, -750.0 + 60.0 * std::sin(x / 230.0 + 2.0) + 40.0 * std::cos(x / 61.0)});
    }
    w.shapes = {north, south};
    w.shapes.push_back(island({250.0, 250.0}, 60.0, 3, 15.0));
    w.shapes.push_back(island({-400.0, -200.0}, 90.0, 4, 20.0));
    w.shapes.push_back(island({900.0, -150.0}, 45.0, 2, 10.0));
    w.shapes.push_back(island({-1100.0, 300.0}, 70.0, 5, 15.0));
    w.shapes.push_back(island({1500.0, 350.0}, 80.0, 3, 25.0));
    w.shapes.push_back(island({-1800.0, -300.0}, 60.0, 4, 12.0));
    return w;
}

/// A single straight coast (the degenerate case: nothing constrains the along-coast translation).
inline SyntheticWorld straight_coast_world() {
    SyntheticWorld w;
    w.shapes.push_back({{-4000.0, 400.0}, {4000.0, 400.0}});
    return w;
}

struct ScanOptions {
    double max_range_m = 1300.0;
    double min_range_m = 20.0;
    double spacing_m = 2.7;
    double noise_m = 0.4;
    double outlier_fraction = 0.2;  ///< clutter points added, as a fraction of the true returns
};

/// Returns seen from `T_world_body`, in the body frame: each shape is sampled at `spacing_m` with a random
/// phase (a new scan never hits the same spots), perturbed by Gaussian noise, plus uniform clutter.
inline PointCloud scan_world(const SyntheticWorld& world, const Pose2& T_world_body, std::mt19937& rng,
                             const ScanOptions& opt = {}) {
    std::normal_distribution<double> noise(0.0, opt.noise_m);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const Pose2 T_body_world = T_world_body.inverse();
    PointCloud cloud;
    auto add = [&](const Eigen::Vector2d& p_body) {
        const double range = p_body.norm();
        if (range < opt.min_range_m || range > opt.max_range_m) return;
        double azimuth = std::atan2(p_body.y(), p_body.x());
        if (azimuth < 0) azimuth += 2.0 * std::numbers::pi;
        RadarPoint rp;
        rp.position_m = p_body;
        rp.intensity = 255.0f;
        rp.azimuth_rad = static_cast<float>(azimuth);
        rp.range_m = static_cast<float>(range);
        cloud.push_back(rp);
    };
    for (const Polyline& shape : world.shapes) {
        for (std::size_t i = 0; i + 1 < shape.size(); ++i) {
            const Eigen::Vector2d a = shape[i], b = shape[i + 1];
            const double length = (b - a).norm();
            for (double s = unit(rng) * opt.spacing_m; s < length; s += opt.spacing_m) {
                const Eigen::Vector2d p_world = a + (b - a) * (s / length);
                add(T_body_world * p_world + Eigen::Vector2d(noise(rng), noise(rng)));
            }
        }
    }
    const auto outliers = static_cast<std::size_t>(opt.outlier_fraction * static_cast<double>(cloud.size()));
    for (std::size_t i = 0; i < outliers; ++i) {
        const double r = opt.min_range_m + (opt.max_range_m - opt.min_range_m) * std::sqrt(unit(rng));
        const double a = 2.0 * std::numbers::pi * unit(rng);
        add(r * Eigen::Vector2d(std::cos(a), std::sin(a)));
    }
    return cloud;
}

}  // namespace lodestar::test
