#include "stages/surface_points.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace lodestar {
namespace {

using CellKey = std::int64_t;

CellKey cell_key(std::int32_t ix, std::int32_t iy) {
    return (static_cast<CellKey>(ix) << 32) | static_cast<std::uint32_t>(iy);
}

double point_weight(const RadarPoint& p, const SurfaceConfig& config) {
    if (!config.weight_intensity) return 1.0;
    return std::max(static_cast<double>(p.intensity) - config.intensity_offset, 0.0);
}

/// Points sorted by grid cell, with their weights; each occupied cell is a contiguous range.
struct CellGrid {
    double cell_size = 1.0;
    std::vector<Eigen::Vector2d> position;  ///< sorted by cell key
    std::vector<double> weight;             ///< intensity weight of each sorted point
    std::vector<CellKey> keys;              ///< occupied cells, ascending
    std::vector<std::size_t> begin;         ///< keys[i] covers [begin[i], begin[i + 1])

    CellGrid(const PointCloud& points, const SurfaceConfig& config) : cell_size(config.radius_m) {
        std::vector<std::pair<CellKey, std::size_t>> sorted(points.size());
        for (std::size_t i = 0; i < points.size(); ++i) sorted[i] = {key_of(points[i].position_m), i};
        std::sort(sorted.begin(), sorted.end());  // ties broken by index: deterministic
        position.reserve(points.size());
        weight.reserve(points.size());
        for (std::size_t i = 0; i < sorted.size(); ++i) {
            const RadarPoint& p = points[sorted[i].second];
            position.push_back(p.position_m);
            weight.push_back(point_weight(p, config));
            if (keys.empty() || keys.back() != sorted[i].first) {
                keys.push_back(sorted[i].first);
                begin.push_back(i);
            }
        }
        begin.push_back(sorted.size());
    }

    CellKey key_of(const Eigen::Vector2d& p) const {
        return cell_key(static_cast<std::int32_t>(std::floor(p.x() / cell_size)),
                        static_cast<std::int32_t>(std::floor(p.y() / cell_size)));
    }
};

/// Unweighted centroid of one occupied cell (the voxel-grid step of CFEAR).
Eigen::Vector2d cell_centroid(const CellGrid& grid, std::size_t cell) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (std::size_t i = grid.begin[cell]; i < grid.begin[cell + 1]; ++i) sum += grid.position[i];
    return sum / static_cast<double>(grid.begin[cell + 1] - grid.begin[cell]);
}

/// Weighted first and second moments of the points within r of a centre.
struct Moments {
    double weight = 0.0;
    int count = 0;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    Eigen::Matrix2d sum_outer = Eigen::Matrix2d::Zero();

    void add(const Eigen::Vector2d& p, double w) {
        weight += w;
        ++count;
        sum += w * p;
        sum_outer += w * p * p.transpose();
    }
    Eigen::Vector2d mean() const { return sum / weight; }
    Eigen::Matrix2d covariance() const {
        const Eigen::Vector2d m = mean();
        return sum_outer / weight - m * m.transpose();
    }
};

Moments neighbourhood_moments(const CellGrid& grid, const Eigen::Vector2d& centre, const SurfaceConfig& config) {
    const double r2 = config.radius_m * config.radius_m;
    const auto cx = static_cast<std::int32_t>(std::floor(centre.x() / grid.cell_size));
    const auto cy = static_cast<std::int32_t>(std::floor(centre.y() / grid.cell_size));
    Moments m;
    // The points are expressed relative to the centre so that the second moments stay well conditioned at
    // kilometre ranges. The three cells of one grid column are contiguous in key order.
    for (std::int32_t dx = -1; dx <= 1; ++dx) {
        const auto first = std::lower_bound(grid.keys.begin(), grid.keys.end(), cell_key(cx + dx, cy - 1));
        const CellKey last = cell_key(cx + dx, cy + 1);
        for (auto it = first; it != grid.keys.end() && *it <= last; ++it) {
            const auto cell = static_cast<std::size_t>(it - grid.keys.begin());
            for (std::size_t i = grid.begin[cell]; i < grid.begin[cell + 1]; ++i) {
                const Eigen::Vector2d d = grid.position[i] - centre;
                if (grid.weight[i] > 0.0 && d.squaredNorm() <= r2) m.add(d, grid.weight[i]);
            }
        }
    }
    return m;
}

/// Mean, covariance, normal and planarity from the moments, or false when the cell is ill-conditioned.
bool make_surface_point(const Moments& m, const Eigen::Vector2d& centre, const SurfaceConfig& config,
                        SurfacePoint& out) {
    if (m.count < config.min_points || m.weight <= 0.0) return false;
    const Eigen::Matrix2d cov = m.covariance();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(cov);
    const double lambda_min = eig.eigenvalues()(0);
    const double lambda_max = eig.eigenvalues()(1);
    if (!(lambda_min > 0.0)) return false;
    const double condition = lambda_max / lambda_min;
    if (condition > config.max_condition) return false;
    if (std::sqrt(std::sqrt(lambda_min * lambda_max)) < config.min_spread_m) return false;

    out.mean = centre + m.mean();
    out.covariance = cov;
    out.normal = eig.eigenvectors().col(0).normalized();
    if (out.normal.dot(out.mean) > 0.0) out.normal = -out.normal;  // toward the sensor at the origin
    out.planarity = std::log1p(condition / 2.0);
    out.point_count = m.count;
    return true;
}

}  // namespace

std::vector<SurfacePoint> compute_surface_points(const PointCloud& points, const SurfaceConfig& resolved) {
    std::vector<SurfacePoint> surface;
    if (points.empty() || !(resolved.radius_m > 0.0)) return surface;
    const CellGrid grid(points, resolved);
    surface.reserve(grid.keys.size());
    for (std::size_t cell = 0; cell < grid.keys.size(); ++cell) {
        const Eigen::Vector2d centre = cell_centroid(grid, cell);
        const Moments m = neighbourhood_moments(grid, centre, resolved);
        SurfacePoint sp;
        if (make_surface_point(m, centre, resolved, sp)) surface.push_back(sp);
    }
    return surface;
}

SurfacePoint transform(const SurfacePoint& point_b, const Pose2& T_a_b) {
    const Eigen::Matrix2d R = T_a_b.rotation();
    SurfacePoint out = point_b;
    out.mean = T_a_b * point_b.mean;
    out.normal = R * point_b.normal;
    out.covariance = R * point_b.covariance * R.transpose();
    return out;
}

std::vector<SurfacePoint> transform(const std::vector<SurfacePoint>& points_b, const Pose2& T_a_b) {
    std::vector<SurfacePoint> out;
    out.reserve(points_b.size());
    for (const SurfacePoint& p : points_b) out.push_back(transform(p, T_a_b));
    return out;
}

}  // namespace lodestar
