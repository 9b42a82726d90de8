#pragma once
// Feature points extracted from a radar image, in the body frame of that image.
#include <Eigen/Core>
#include <vector>

namespace lodestar {

struct RadarPoint {
    Eigen::Vector2d position_m;  ///< body frame
    float intensity = 0.0f;      ///< 0..255 image value
    float azimuth_rad = 0.0f;    ///< counter-clockwise from the bow, [0, 2*pi)
    float range_m = 0.0f;
};

using PointCloud = std::vector<RadarPoint>;

}  // namespace lodestar
