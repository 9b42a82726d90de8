#pragma once
// Scan conversion: polar spokes -> head-up Cartesian image, by a lookup table built once per geometry.
// Used by every source of polar data (simulator, Oxford polar scans, Navico and TCP spoke streams).
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "model/frame.hpp"

namespace lodestar {

/// Geometry of a polar scan. Spoke s has azimuth (counter-clockwise from the bow)
///   azimuth(s) = azimuth_offset_rad + direction * 2*pi * s / spokes,  direction = +1 (ccw) or -1 (cw);
/// sample b is at range first_sample_range_m + b * range_step_m.
struct PolarGeometry {
    int spokes = 2048;
    int samples = 1024;
    double range_step_m = 1.0;
    double first_sample_range_m = 0.0;
    double azimuth_offset_rad = 0.0;
    int direction = -1;  ///< -1: clockwise seen from above (marine radars, Navtech)

    double azimuth_of(int spoke) const;
    /// Spoke index nearest to an azimuth.
    int spoke_of(double azimuth_rad) const;
    double max_range_m() const { return first_sample_range_m + (samples - 1) * range_step_m; }
    bool operator==(const PolarGeometry&) const = default;
};

/// A head-up Cartesian grid: `size_px` square, radar at pixel (center_x_px, center_y_px), `resolution_m_per_px`.
struct CartesianGrid {
    int size_px = 0;
    double resolution_m_per_px = 0.0;
    double center_x_px = 0.0;
    double center_y_px = 0.0;
    bool operator==(const CartesianGrid&) const = default;
};

/// How a pixel takes its value from the polar samples around it.
enum class PolarInterpolation {
    LinearRange,  ///< nearest spoke, linear between the two samples of that spoke (radar data)
    Nearest,      ///< nearest spoke, nearest sample: the exact inverse of nearest-pixel polar sampling of an image
                  ///< on the same grid (a Cartesian image replayed as spokes)
};

/// Precomputed pixel -> (spoke, sample) map for one polar geometry and one Cartesian grid.
class ScanConverter {
public:
    /// The Cartesian grid is `size_px` square at `resolution_m_per_px`, radar at the image centre
    /// ((size-1)/2, (size-1)/2). Pixels beyond the polar range stay 0. Nearest spoke, linear in range.
    ScanConverter(const PolarGeometry& polar, int size_px, double resolution_m_per_px);
    /// Any grid (radar anywhere in the image, e.g. at an integer pixel) and interpolation.
    ScanConverter(const PolarGeometry& polar, const CartesianGrid& grid,
                  PolarInterpolation interpolation = PolarInterpolation::LinearRange);

    /// `polar` is spokes x samples, CV_8UC1 (row = spoke). Returns a CV_8UC1 size x size image.
    cv::Mat convert(const cv::Mat& polar) const;
    /// Same into an existing image (reallocated if needed).
    void convert(const cv::Mat& polar, cv::Mat& cartesian) const;

    /// Metadata of the Cartesian images this converter makes (contour type left at its default).
    RadarMeta meta() const;
    /// Azimuth times of the Cartesian image from per-spoke times (NaN for spokes never acquired): one bin per
    /// spoke, re-ordered counter-clockwise from the bow.
    AzimuthTimes azimuth_times(const std::vector<double>& spoke_time_s) const;
    const PolarGeometry& polar() const { return polar_; }
    const CartesianGrid& grid() const { return grid_; }
    PolarInterpolation interpolation() const { return interpolation_; }

private:
    PolarGeometry polar_;
    CartesianGrid grid_;
    PolarInterpolation interpolation_;
    // Per pixel: index of the first polar sample (spoke * samples + bin) and the weight of bin + 1 (0..255);
    // pixels outside the polar coverage have index -1.
    std::vector<std::int32_t> index_;
    std::vector<std::uint8_t> weight_;
};

}  // namespace lodestar
