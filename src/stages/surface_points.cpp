#include "stages/surface_points.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace lodestar {
namespace {

double point_weight(const RadarPoint& p, const SurfaceConfig& config) {
    if (!config.weight_intensity) return 1.0;
    return std::max(static_cast<double>(p.intensity) - config.intensity_offset, 0.0);
}

/// Points sorted by grid cell, with their weights: a dense grid over the bounding box of the cloud, cell
/// (ix, iy) at column ix - min_x, row iy - min_y, so the cells of one column are one contiguous range of points.
/// Built by a counting sort (stable: the points of one cell keep their input order), linear in the points.
struct CellGrid {
    double cell_size = 1.0;
    std::int32_t min_x = 0, min_y = 0, columns = 0, rows = 0;
    std::vector<Eigen::Vector2d> position;  ///< sorted by cell
    std::vector<double> weight;             ///< intensity weight of each sorted point
    std::vector<std::uint32_t> cell_begin;  ///< dense cell c covers [cell_begin[c], cell_begin[c + 1])
    std::vector<std::uint32_t> occupied;    ///< dense indices of the occupied cells, ascending

    CellGrid(const PointCloud& points, const SurfaceConfig& config) : cell_size(config.radius_m) {
        double x_lo = points.front().position_m.x(), x_hi = x_lo;
        double y_lo = points.front().position_m.y(), y_hi = y_lo;
        for (const RadarPoint& p : points) {
            x_lo = std::min(x_lo, p.position_m.x());
            x_hi = std::max(x_hi, p.position_m.x());
            y_lo = std::min(y_lo, p.position_m.y());
            y_hi = std::max(y_hi, p.position_m.y());
        }
        // Bounded memory for any spread: coarser cells still cover the radius with 3 x 3 cells, only slower.
        constexpr double kMaxCells = 1 << 22;
        while ((std::floor(x_hi / cell_size) - std::floor(x_lo / cell_size) + 1.0) *
                   (std::floor(y_hi / cell_size) - std::floor(y_lo / cell_size) + 1.0) > kMaxCells)
            cell_size *= 2.0;
        min_x = static_cast<std::int32_t>(std::floor(x_lo / cell_size));
        min_y = static_cast<std::int32_t>(std::floor(y_lo / cell_size));
        columns = static_cast<std::int32_t>(std::floor(x_hi / cell_size)) - min_x + 1;
        rows = static_cast<std::int32_t>(std::floor(y_hi / cell_size)) - min_y + 1;
        const std::size_t cells = static_cast<std::size_t>(columns) * static_cast<std::size_t>(rows);
        cell_begin.assign(cells + 1, 0);
        std::vector<std::uint32_t> cell_of(points.size());
        for (std::size_t i = 0; i < points.size(); ++i) {
            const auto ix = static_cast<std::int32_t>(std::floor(points[i].position_m.x() / cell_size)) - min_x;
            const auto iy = static_cast<std::int32_t>(std::floor(points[i].position_m.y() / cell_size)) - min_y;
            cell_of[i] = static_cast<std::uint32_t>(static_cast<std::size_t>(ix) * static_cast<std::size_t>(rows) +
                                                    static_cast<std::size_t>(iy));
            ++cell_begin[cell_of[i] + 1];
        }
        for (std::size_t c = 0; c < cells; ++c) {
            if (cell_begin[c + 1] > 0) occupied.push_back(static_cast<std::uint32_t>(c));
            cell_begin[c + 1] += cell_begin[c];
        }
        std::vector<std::uint32_t> fill(cell_begin.begin(), cell_begin.end() - 1);
        position.resize(points.size());
        weight.resize(points.size());
        for (std::size_t i = 0; i < points.size(); ++i) {
            const std::uint32_t slot = fill[cell_of[i]]++;
            position[slot] = points[i].position_m;
            weight[slot] = point_weight(points[i], config);
        }
    }
};

/// Unweighted centroid of one occupied cell (the voxel-grid step of CFEAR).
Eigen::Vector2d cell_centroid(const CellGrid& grid, std::size_t cell) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (std::size_t i = grid.cell_begin[cell]; i < grid.cell_begin[cell + 1]; ++i) sum += grid.position[i];
    return sum / static_cast<double>(grid.cell_begin[cell + 1] - grid.cell_begin[cell]);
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
    const auto cx = static_cast<std::int32_t>(std::floor(centre.x() / grid.cell_size)) - grid.min_x;
    const auto cy = static_cast<std::int32_t>(std::floor(centre.y() / grid.cell_size)) - grid.min_y;
    Moments m;
    // The points are expressed relative to the centre so that the second moments stay well conditioned at
    // kilometre ranges. The three cells of one grid column are one contiguous range of points.
    const std::int32_t row_first = std::max(cy - 1, 0), row_last = std::min(cy + 1, grid.rows - 1);
    if (row_first > row_last) return m;
    for (std::int32_t ix = std::max(cx - 1, 0); ix <= std::min(cx + 1, grid.columns - 1); ++ix) {
        const std::size_t column = static_cast<std::size_t>(ix) * static_cast<std::size_t>(grid.rows);
        const std::uint32_t first = grid.cell_begin[column + static_cast<std::size_t>(row_first)];
        const std::uint32_t last = grid.cell_begin[column + static_cast<std::size_t>(row_last) + 1];
        for (std::uint32_t i = first; i < last; ++i) {
            const Eigen::Vector2d d = grid.position[i] - centre;
            if (grid.weight[i] > 0.0 && d.squaredNorm() <= r2) m.add(d, grid.weight[i]);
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
    surface.reserve(grid.occupied.size());
    for (const std::uint32_t cell : grid.occupied) {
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
