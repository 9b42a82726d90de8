#pragma once
// CFEAR oriented surface points: per grid cell, the weighted mean, covariance and normal of the feature points
// around the cell's centroid (Adolfsson et al., CFEAR; paper Sec. "Point Normal Matching").
#include <Eigen/Core>
#include <vector>

#include "model/config.hpp"
#include "model/points.hpp"
#include "model/pose.hpp"

namespace lodestar {

/// One oriented surface point (a planar patch of the coastline).
struct SurfacePoint {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();        ///< weighted mean of the cell's neighbourhood
    Eigen::Vector2d normal = Eigen::Vector2d::UnitX();      ///< unit normal, toward the sensor of its scan
    Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  ///< weighted covariance, m^2
    double planarity = 0.0;                                 ///< log(1 + cond / 2) as in CFEAR
    int point_count = 0;                                    ///< points within r of the cell centroid
};

/// Oriented surface points of a cloud. `resolved` must have radius_m > 0 (see resolve()).
/// Cells of size r; for each occupied cell (in row-major cell order, so the output is deterministic), the
/// points within r of the cell centroid give the weighted mean and covariance (weights max(I - offset, 0) when
/// weight_intensity, else 1). The normal is the eigenvector of the smallest eigenvalue, flipped toward the
/// sensor at the origin. Cells with fewer than min_points points, a non-positive eigenvalue, a condition
/// number above max_condition or det(C)^(1/4) below min_spread_m are dropped. Thread-safe (pure function).
std::vector<SurfacePoint> compute_surface_points(const PointCloud& points, const SurfaceConfig& resolved);

/// The surface point expressed in another frame: p_a = T_a_b * p_b, normal and covariance rotated.
SurfacePoint transform(const SurfacePoint& point_b, const Pose2& T_a_b);
std::vector<SurfacePoint> transform(const std::vector<SurfacePoint>& points_b, const Pose2& T_a_b);

}  // namespace lodestar
