#include "stages/polar_lookup.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace lodestar {

/// Image rows per chunk of the parallel table construction.
constexpr std::size_t kRowGrain = 32;

PixelPolarTable::PixelPolarTable(const RadarMeta& meta, const ParallelFor& parallel) : meta_(meta) {
    if (meta.image_size_px <= 0 || !(meta.resolution_m_per_px > 0.0))
        throw std::invalid_argument(fmt::format("PixelPolarTable: invalid image geometry (size {} px, {} m/px)",
                                                meta.image_size_px, meta.resolution_m_per_px));
    const int n = meta.image_size_px;
    const std::size_t count = static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
    polar_.resize(2 * count);
    parallel(static_cast<std::size_t>(n), kRowGrain, [&](std::size_t row_begin, std::size_t row_end) {
        for (int r = static_cast<int>(row_begin); r < static_cast<int>(row_end); ++r) {
            for (int c = 0; c < n; ++c) {
                const std::size_t k = static_cast<std::size_t>(r) * n + c;
                polar_[2 * k] = pixel_azimuth_rad(meta, c, r);
                polar_[2 * k + 1] = pixel_range_m(meta, c, r);
            }
        }
    });
}

PixelSectorMap::PixelSectorMap(const RadarMeta& meta, int sectors, const ParallelFor& parallel)
    : meta_(meta), sectors_(sectors) {
    if (meta.image_size_px <= 0 || !(meta.resolution_m_per_px > 0.0))
        throw std::invalid_argument(fmt::format("PixelSectorMap: invalid image geometry (size {} px, {} m/px)",
                                                meta.image_size_px, meta.resolution_m_per_px));
    if (sectors < 1 || sectors > 65535)
        throw std::invalid_argument(fmt::format("PixelSectorMap: {} sectors outside 1..65535", sectors));
    const int n = meta.image_size_px;
    sector_.resize(static_cast<std::size_t>(n) * static_cast<std::size_t>(n));
    parallel(static_cast<std::size_t>(n), kRowGrain, [&](std::size_t row_begin, std::size_t row_end) {
        for (int r = static_cast<int>(row_begin); r < static_cast<int>(row_end); ++r)
            for (int c = 0; c < n; ++c)
                sector_[static_cast<std::size_t>(r) * n + c] =
                    static_cast<std::uint16_t>(azimuth_sector(pixel_azimuth_rad(meta, c, r), sectors));
    });
}

bool PixelPolarTable::matches(const RadarMeta& meta) const {
    return meta.image_size_px == meta_.image_size_px && meta.resolution_m_per_px == meta_.resolution_m_per_px &&
           meta.center_x_px == meta_.center_x_px && meta.center_y_px == meta_.center_y_px;
}

void check_radar_image(const cv::Mat& image, const RadarMeta& meta, const char* what) {
    if (image.empty() || image.type() != CV_8UC1)
        throw std::invalid_argument(fmt::format("{}: expected a non-empty 8-bit single-channel image", what));
    if (image.rows != meta.image_size_px || image.cols != meta.image_size_px)
        throw std::invalid_argument(fmt::format("{}: image is {}x{} px but the radar metadata says {} px", what,
                                                image.cols, image.rows, meta.image_size_px));
    if (!(meta.resolution_m_per_px > 0.0))
        throw std::invalid_argument(fmt::format("{}: resolution {} m/px is not positive", what,
                                                meta.resolution_m_per_px));
}

}  // namespace lodestar
