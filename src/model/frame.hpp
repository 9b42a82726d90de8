#pragma once
// The radar frame: what every source produces and every stage consumes.
//
// Body frame: x to the bow, y to port, z up, yaw counter-clockwise.
// Head-up Cartesian image: up is the bow, left is port, so pixel (c, r) (column, row) is the body point
//   x = (center_y - r) * resolution,  y = (center_x - c) * resolution.
// Azimuth phi = atan2(y, x) is measured counter-clockwise from the bow, in [0, 2*pi).
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace lodestar {

/// Which end of the RCS scale marks a coastline on this radar (paper, Sec. "Contour Extraction").
enum class ContourRcs { High, Low };

/// What is known of the radar that made an image.
struct RadarMeta {
    double resolution_m_per_px = 0.0;  ///< metres per Cartesian pixel
    double center_x_px = 0.0;          ///< radar position, column
    double center_y_px = 0.0;          ///< radar position, row
    int image_size_px = 0;             ///< N of the N x N image
    ContourRcs contour_rcs = ContourRcs::High;
    int spokes_per_revolution = 0;  ///< 0 when unknown
    double rotation_period_s = 0.0;  ///< 0 when unknown

    /// Radius of the largest circle around the radar that lies inside the image, metres.
    double inscribed_range_m() const {
        const double n = image_size_px;
        const double r = std::min({center_x_px, center_y_px, n - 1.0 - center_x_px, n - 1.0 - center_y_px});
        return std::max(0.0, r) * resolution_m_per_px;
    }

    Eigen::Vector2d pixel_to_body(double col, double row) const {
        return {(center_y_px - row) * resolution_m_per_px, (center_x_px - col) * resolution_m_per_px};
    }
    /// Returns (col, row) of a body point.
    Eigen::Vector2d body_to_pixel(const Eigen::Vector2d& p_body) const {
        return {center_x_px - p_body.y() / resolution_m_per_px, center_y_px - p_body.x() / resolution_m_per_px};
    }
};

/// Acquisition time of each azimuth sector, where the source knows it.
/// Bin i covers azimuths [2*pi*i/n, 2*pi*(i+1)/n), counter-clockwise from the bow.
/// NaN marks a sector with no acquisition (missing spoke).
struct AzimuthTimes {
    std::vector<double> time_s;
    /// True when the times were not measured but derived from the publication time and the rotation period
    /// (stages/sweep_timing.hpp); overlap elimination then keeps to pixel identity.
    bool derived = false;

    bool empty() const { return time_s.empty(); }
    std::size_t size() const { return time_s.size(); }
    std::size_t bin_of(double azimuth_rad) const {
        const double two_pi = 2.0 * std::numbers::pi;
        double a = std::fmod(azimuth_rad, two_pi);
        if (a < 0) a += two_pi;
        auto i = static_cast<std::size_t>(a / two_pi * static_cast<double>(time_s.size()));
        return i >= time_s.size() ? time_s.size() - 1 : i;
    }
    double at(double azimuth_rad) const {
        return empty() ? std::numeric_limits<double>::quiet_NaN() : time_s[bin_of(azimuth_rad)];
    }
};

/// One decoded radar image with everything known about it.
struct RadarFrame {
    std::uint64_t seq = 0;           ///< dense position in the stream, from 0
    std::uint64_t source_index = 0;  ///< the source's own number (e.g. timestamp.txt sequence number)
    double stamp_s = 0.0;            ///< publication time of the image
    cv::Mat image;                   ///< CV_8UC1, N x N, head-up
    RadarMeta meta;
    AzimuthTimes azimuth_times;  ///< empty when the source does not know them
    std::string origin;          ///< file or packet it came from, for messages
    /// True heading of the bow (clockwise from north, radians) at the frame's newest spoke, where the radar sends
    /// one (Navico spokes); the odometry does not use it.
    std::optional<double> heading_rad;
};

}  // namespace lodestar
