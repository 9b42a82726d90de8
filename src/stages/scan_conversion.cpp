#include "stages/scan_conversion.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace lodestar {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
double wrap_0_2pi(double a) {
    a = std::fmod(a, kTwoPi);
    return a < 0 ? a + kTwoPi : a;
}
}  // namespace

double PolarGeometry::azimuth_of(int spoke) const {
    return wrap_0_2pi(azimuth_offset_rad + direction * kTwoPi * spoke / spokes);
}

int PolarGeometry::spoke_of(double azimuth_rad) const {
    const double u = wrap_0_2pi((azimuth_rad - azimuth_offset_rad) * direction) / kTwoPi * spokes;
    // Round half up with a margin far above floating-point noise, so that azimuths exactly between two spokes
    // (e.g. the bin centres of AzimuthTimes when bins == spokes) map one to one instead of by rounding noise.
    const int s = static_cast<int>(std::floor(u + 0.5 + 1e-6));
    return s % spokes;
}

ScanConverter::ScanConverter(const PolarGeometry& polar, int size_px, double resolution_m_per_px)
    : ScanConverter(polar, CartesianGrid{size_px, resolution_m_per_px, (size_px - 1) / 2.0, (size_px - 1) / 2.0}) {}

ScanConverter::ScanConverter(const PolarGeometry& polar, const CartesianGrid& grid, PolarInterpolation interpolation)
    : polar_(polar), grid_(grid), interpolation_(interpolation) {
    const int size_px = grid.size_px;
    if (polar.spokes <= 0 || polar.samples <= 1 || polar.range_step_m <= 0 || size_px <= 0 ||
        !(grid.resolution_m_per_px > 0) || !std::isfinite(grid.resolution_m_per_px) ||
        !std::isfinite(grid.center_x_px) || !std::isfinite(grid.center_y_px) ||
        (polar.direction != 1 && polar.direction != -1))
        throw std::invalid_argument("ScanConverter: invalid polar or Cartesian geometry");
    const std::size_t n = static_cast<std::size_t>(size_px) * size_px;
    index_.assign(n, -1);
    weight_.assign(n, 0);
    const RadarMeta m = meta();
    for (int r = 0; r < size_px; ++r) {
        for (int c = 0; c < size_px; ++c) {
            const Eigen::Vector2d p = m.pixel_to_body(c, r);
            const double range = p.norm();
            const double u = (range - polar.first_sample_range_m) / polar.range_step_m;
            if (u < 0.0 || u > polar.samples - 1) continue;
            const int spoke = polar.spoke_of(std::atan2(p.y(), p.x()));
            int bin = static_cast<int>(u);
            double frac = u - bin;
            if (interpolation_ == PolarInterpolation::Nearest) frac = frac < 0.5 ? 0.0 : 1.0;
            if (bin >= polar.samples - 1) {
                bin = polar.samples - 2;
                frac = 1.0;
            }
            const std::size_t k = static_cast<std::size_t>(r) * size_px + c;
            index_[k] = spoke * polar.samples + bin;
            weight_[k] = static_cast<std::uint8_t>(std::lround(frac * 255.0));
        }
    }
}

RadarMeta ScanConverter::meta() const {
    RadarMeta m;
    m.resolution_m_per_px = grid_.resolution_m_per_px;
    m.center_x_px = grid_.center_x_px;
    m.center_y_px = grid_.center_y_px;
    m.image_size_px = grid_.size_px;
    m.spokes_per_revolution = polar_.spokes;
    return m;
}

cv::Mat ScanConverter::convert(const cv::Mat& polar) const {
    cv::Mat out;
    convert(polar, out);
    return out;
}

void ScanConverter::convert(const cv::Mat& polar, cv::Mat& cartesian) const {
    if (polar.type() != CV_8UC1 || polar.rows != polar_.spokes || polar.cols != polar_.samples)
        throw std::invalid_argument("ScanConverter: polar image does not match the geometry");
    cv::Mat contiguous = polar.isContinuous() ? polar : polar.clone();
    const std::uint8_t* src = contiguous.ptr<std::uint8_t>(0);
    cartesian.create(grid_.size_px, grid_.size_px, CV_8UC1);
    std::uint8_t* dst = cartesian.ptr<std::uint8_t>(0);
    const std::size_t n = index_.size();
    for (std::size_t k = 0; k < n; ++k) {
        const std::int32_t i = index_[k];
        if (i < 0) {
            dst[k] = 0;
            continue;
        }
        const unsigned w = weight_[k];
        dst[k] = static_cast<std::uint8_t>((src[i] * (255u - w) + src[i + 1] * w + 127u) / 255u);
    }
}

AzimuthTimes ScanConverter::azimuth_times(const std::vector<double>& spoke_time_s) const {
    if (static_cast<int>(spoke_time_s.size()) != polar_.spokes)
        throw std::invalid_argument("ScanConverter: one time per spoke expected");
    AzimuthTimes t;
    t.time_s.resize(spoke_time_s.size());
    const int n = polar_.spokes;
    for (int i = 0; i < n; ++i) {
        // Centre of bin i, counter-clockwise from the bow.
        const double azimuth = kTwoPi * (i + 0.5) / n;
        t.time_s[i] = spoke_time_s[polar_.spoke_of(azimuth)];
    }
    return t;
}

}  // namespace lodestar
