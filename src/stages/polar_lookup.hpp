#pragma once
// Per-pixel polar geometry of a head-up Cartesian radar image, shared by the feature and overlap stages.
//
// Every pixel (col, row) of an N x N image has a body-frame position (see model/frame.hpp), an azimuth
// phi = atan2(y, x) counter-clockwise from the bow in [0, 2*pi), and a range. The marine-feature selection
// (paper Sec. "k-nearest Feature Candidates") and the overlap elimination (Eq. 7) only need these for the
// pixels that carry returns, so the stages either compute them on the fly for each return pixel
// (`pixel_azimuth_rad`, `pixel_range_m`) or read them from a `PixelPolarTable` built once per image geometry
// and shared read-only between threads. Both paths use the same single-precision values, so their results
// are identical; the table only saves an atan2 and a sqrt per return pixel.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <vector>

#include "model/frame.hpp"
#include "stages/parallel_for.hpp"

namespace lodestar {

/// Azimuth of pixel (col, row), counter-clockwise from the bow, in [0, 2*pi), rounded to float.
/// The radar centre itself gets 0.
inline float pixel_azimuth_rad(const RadarMeta& meta, int col, int row) {
    const double x = meta.center_y_px - row;
    const double y = meta.center_x_px - col;
    double a = std::atan2(y, x);
    if (a < 0.0) a += 2.0 * std::numbers::pi;
    float f = static_cast<float>(a);
    // Rounding to float may reach 2*pi exactly; keep the half-open interval.
    if (!(f < static_cast<float>(2.0 * std::numbers::pi))) f = 0.0f;
    return f;
}

/// Range of pixel (col, row) from the radar, metres, rounded to float.
inline float pixel_range_m(const RadarMeta& meta, int col, int row) {
    const double x = meta.center_y_px - row;
    const double y = meta.center_x_px - col;
    return static_cast<float>(std::sqrt(x * x + y * y) * meta.resolution_m_per_px);
}

/// Sector of an azimuth when the circle is cut into `sectors` equal sectors, sector i covering
/// [2*pi*i/n, 2*pi*(i+1)/n) counter-clockwise from the bow. Any azimuth is wrapped first.
inline int azimuth_sector(double azimuth_rad, int sectors) {
    const double two_pi = 2.0 * std::numbers::pi;
    double a = std::fmod(azimuth_rad, two_pi);
    if (a < 0.0) a += two_pi;
    int i = static_cast<int>(a / two_pi * sectors);
    return i >= sectors ? sectors - 1 : (i < 0 ? 0 : i);
}

/// Azimuth and range of every pixel of one image geometry, precomputed once (8 bytes per pixel, interleaved so
/// that one cache line serves both). Immutable after construction: share one instance between threads.
class PixelPolarTable {
public:
    /// Throws std::invalid_argument when the metadata does not describe an image (size or resolution <= 0).
    /// The table is filled in chunks of rows on `parallel` (the same table whatever runs them).
    explicit PixelPolarTable(const RadarMeta& meta, const ParallelFor& parallel = ParallelFor{});

    const RadarMeta& meta() const { return meta_; }
    int size_px() const { return meta_.image_size_px; }
    /// Same values as pixel_azimuth_rad / pixel_range_m; index = row * size + col.
    float azimuth_rad(std::size_t index) const { return polar_[2 * index]; }
    float range_m(std::size_t index) const { return polar_[2 * index + 1]; }
    /// Interleaved (azimuth, range) pairs, row-major.
    const float* data() const { return polar_.data(); }
    std::size_t memory_bytes() const { return polar_.size() * sizeof(float); }
    /// True when the table was built for this geometry (resolution, centre and size equal).
    bool matches(const RadarMeta& meta) const;

private:
    RadarMeta meta_;
    std::vector<float> polar_;
};

/// Sector of every pixel for one sector count (2 bytes per pixel), the same values as
/// azimuth_sector(pixel_azimuth_rad(...), sectors). Immutable after construction: share between threads.
class PixelSectorMap {
public:
    /// Throws std::invalid_argument for an invalid geometry or a sector count outside 1..65535.
    /// The map is filled in chunks of rows on `parallel`.
    PixelSectorMap(const RadarMeta& meta, int sectors, const ParallelFor& parallel = ParallelFor{});

    const RadarMeta& meta() const { return meta_; }
    int sectors() const { return sectors_; }
    int size_px() const { return meta_.image_size_px; }
    const std::uint16_t* data() const { return sector_.data(); }
    std::size_t memory_bytes() const { return sector_.size() * sizeof(std::uint16_t); }

private:
    RadarMeta meta_;
    int sectors_;
    std::vector<std::uint16_t> sector_;
};
/// `c` advanced past the runs of eight zero pixels that start there: it stops at the first 8-pixel word holding a
/// return, or where fewer than eight pixels remain. Marine radar images are mostly zero, so the stages skip empty
/// runs a word at a time.
inline int skip_empty_words(const std::uint8_t* row, int c, int cols) {
    while (c + 8 <= cols) {
        std::uint64_t word;
        std::memcpy(&word, row + c, sizeof(word));
        if (word != 0) break;
        c += 8;
    }
    return c;
}

/// Calls fn(row, col, value) for every non-zero pixel of a CV_8UC1 image, in row-major order, skipping empty runs
/// eight pixels at a time, so the stages touch only the returns.
template <typename Fn>
inline void for_each_return(const cv::Mat& image, Fn&& fn) {
    const int rows = image.rows, cols = image.cols;
    for (int r = 0; r < rows; ++r) {
        const std::uint8_t* row = image.ptr<std::uint8_t>(r);
        for (int c = skip_empty_words(row, 0, cols); c < cols; c = skip_empty_words(row, c + 1, cols))
            if (row[c] != 0) fn(r, c, static_cast<unsigned>(row[c]));
    }
}

/// Lists the non-zero pixels of one image row of `cols` pixels, left to right: their columns and values go to
/// `out_cols` and `out_values` (room for `cols` entries each); returns how many. Empty runs are skipped eight
/// pixels at a time, as in for_each_return; a word with returns is listed without branches.
inline int list_row_returns(const std::uint8_t* row, int cols, std::uint32_t* out_cols, std::uint8_t* out_values) {
    int n = 0;
    for (int c = skip_empty_words(row, 0, cols); c < cols; c = skip_empty_words(row, c, cols)) {
        const int end = c + 8 <= cols ? c + 8 : c + 1;
        for (; c < end; ++c) {
            out_cols[n] = static_cast<std::uint32_t>(c);
            out_values[n] = row[c];
            n += row[c] != 0;
        }
    }
    return n;
}

/// Throws std::invalid_argument unless `image` is a CV_8UC1 image of the size in `meta`; `what` names the
/// caller in the message.
void check_radar_image(const cv::Mat& image, const RadarMeta& meta, const char* what);

}  // namespace lodestar
