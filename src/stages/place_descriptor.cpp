#include "stages/place_descriptor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace lodestar {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

void normalise(float* v, int n) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += static_cast<double>(v[i]) * v[i];
    if (s <= 0.0) return;
    const double inv = 1.0 / std::sqrt(s);
    for (int i = 0; i < n; ++i) v[i] = static_cast<float>(v[i] * inv);
}

}  // namespace

PlaceDescriptorExtractor::PlaceDescriptorExtractor(const RadarMeta& meta, const PlaceDescriptorConfig& config)
    : meta_(meta), config_(config) {
    if (!(meta.resolution_m_per_px > 0.0) || meta.image_size_px <= 0)
        throw std::invalid_argument("place descriptor: the radar geometry has no resolution or image size");
    if (config.rings < 1 || config.rings > 1000) throw std::invalid_argument("place descriptor: rings must be in [1, 1000]");
    if (config.sectors < 4 || config.sectors > 3600)
        throw std::invalid_argument("place descriptor: sectors must be in [4, 3600]");
    if (config.harmonics < 1) throw std::invalid_argument("place descriptor: harmonics must be >= 1");
    if (!(config.range_weight >= 0.0)) throw std::invalid_argument("place descriptor: range_weight must be >= 0");
    max_range_m_ = config.max_range_m > 0.0 ? config.max_range_m : meta.inscribed_range_m();
    if (!(config.min_range_m >= 0.0) || !(max_range_m_ > config.min_range_m))
        throw std::invalid_argument("place descriptor: need 0 <= min_range_m < max_range_m (max " +
                                    std::to_string(max_range_m_) + " m)");
    ring_pixels_.assign(config.rings, 0.0);
    const double ring_width = (max_range_m_ - config.min_range_m) / config.rings;
    for (int row = 0; row < meta.image_size_px; ++row)
        for (int col = 0; col < meta.image_size_px; ++col) {
            const Eigen::Vector2d b = meta.pixel_to_body(col, row);
            const double range = b.norm();
            if (range < config.min_range_m || range >= max_range_m_) continue;
            ring_pixels_[std::min(config.rings - 1, static_cast<int>((range - config.min_range_m) / ring_width))] += 1.0;
            ++annulus_pixels_;
        }
}

int PlaceDescriptorExtractor::key_size() const {
    return config_.kind == PlaceDescriptorKind::SpectrumRange ? config_.harmonics + config_.rings : config_.rings;
}

PlaceDescriptor PlaceDescriptorExtractor::compute(const cv::Mat& image, const Descriptor& lodestar) const {
    if (image.type() != CV_8UC1 || image.rows != meta_.image_size_px || image.cols != meta_.image_size_px)
        throw std::invalid_argument("place descriptor: image is not CV_8UC1 " + std::to_string(meta_.image_size_px) +
                                    " x " + std::to_string(meta_.image_size_px));
    const bool spectrum = config_.kind == PlaceDescriptorKind::SpectrumRange;
    if (spectrum && lodestar.bins() < 2 * config_.harmonics + 1)
        throw std::invalid_argument("place descriptor: the LodeStar descriptor has " +
                                    std::to_string(lodestar.bins()) + " bins, fewer than 2 * harmonics + 1");
    const int rings = config_.rings, sectors = config_.sectors;
    const double r0 = config_.min_range_m, r1 = max_range_m_, ring_width = (r1 - r0) / rings;
    const double res = meta_.resolution_m_per_px;

    // One pass over the returns of the annulus: per ring the summed intensity, and (Scan Context) the maximum per
    // polar cell.
    std::vector<double> ring_sum(rings, 0.0);
    const std::vector<double>& ring_pixels = ring_pixels_;
    std::vector<std::uint8_t> context(spectrum ? 0 : static_cast<std::size_t>(rings) * sectors, 0);
    long returns = 0;
    const long annulus = annulus_pixels_;
    const auto threshold = static_cast<std::uint8_t>(std::clamp(config_.return_threshold, 1, 255));
    const int row0 = std::max(0, static_cast<int>(std::floor(meta_.center_y_px - r1 / res)));
    const int row1 = std::min(image.rows - 1, static_cast<int>(std::ceil(meta_.center_y_px + r1 / res)));
    for (int row = row0; row <= row1; ++row) {
        const std::uint8_t* p = image.ptr<std::uint8_t>(row);
        const double bx = (meta_.center_y_px - row) * res;  // body x (bow) of this row
        for (int col = 0; col < image.cols; ++col) {
            if (p[col] < threshold) continue;  // most pixels: nothing to do
            const double by = (meta_.center_x_px - col) * res;
            const double range = std::hypot(bx, by);
            if (range < r0 || range >= r1) continue;
            const int ring = std::min(rings - 1, static_cast<int>((range - r0) / ring_width));
            ++returns;
            ring_sum[ring] += p[col];
            if (!spectrum) {
                double azimuth = std::atan2(by, bx);
                if (azimuth < 0.0) azimuth += kTwoPi;
                const int sector = std::min(sectors - 1, static_cast<int>(azimuth / kTwoPi * sectors));
                std::uint8_t& cell = context[static_cast<std::size_t>(ring) * sectors + sector];
                cell = std::max(cell, p[col]);
            }
        }
    }

    PlaceDescriptor out;
    out.kind = config_.kind;
    out.rings = rings;
    out.sectors = spectrum ? 0 : sectors;
    out.return_fraction = annulus > 0 ? static_cast<double>(returns) / annulus : 0.0;
    if (spectrum) {
        // |F_k| of the LodeStar descriptor (Eq. 1), k = 1..K: invariant to its circular shift (the heading).
        const int n = lodestar.bins(), harmonics = config_.harmonics;
        out.key.assign(static_cast<std::size_t>(harmonics + rings), 0.0f);
        for (int k = 1; k <= harmonics; ++k) {
            double re = 0.0, im = 0.0;
            const double w = kTwoPi * k / n;
            for (int t = 0; t < n; ++t) {
                re += lodestar.ray_sum[t] * std::cos(w * t);
                im -= lodestar.ray_sum[t] * std::sin(w * t);
            }
            out.key[k - 1] = static_cast<float>(std::hypot(re, im));
        }
        normalise(out.key.data(), harmonics);
        float* profile = out.key.data() + harmonics;
        for (int r = 0; r < rings; ++r)
            profile[r] = static_cast<float>(ring_pixels[r] > 0.0 ? ring_sum[r] / ring_pixels[r] : 0.0);
        normalise(profile, rings);
        for (int r = 0; r < rings; ++r) profile[r] = static_cast<float>(profile[r] * config_.range_weight);
    } else {
        out.context = std::move(context);
        out.key.assign(static_cast<std::size_t>(rings), 0.0f);
        for (int r = 0; r < rings; ++r) {
            double s = 0.0;
            for (int c = 0; c < sectors; ++c) s += out.context[static_cast<std::size_t>(r) * sectors + c];
            out.key[r] = static_cast<float>(s / (255.0 * sectors));
        }
    }
    return out;
}

PlaceDistance place_distance(const PlaceDescriptor& a, const PlaceDescriptor& b) {
    if (a.kind != b.kind || a.key.size() != b.key.size() || a.context.size() != b.context.size() ||
        a.sectors != b.sectors || a.rings != b.rings)
        throw std::invalid_argument("place distance: descriptors of different kinds or sizes");
    PlaceDistance out;
    if (a.kind == PlaceDescriptorKind::SpectrumRange) {
        double s = 0.0;
        for (std::size_t i = 0; i < a.key.size(); ++i) {
            const double d = static_cast<double>(a.key[i]) - b.key[i];
            s += d * d;
        }
        out.distance = std::sqrt(s);
        return out;
    }
    // Scan Context distance: min over column shifts of the mean cosine distance over columns non-empty in both.
    const int rings = a.rings, sectors = a.sectors;
    std::vector<double> norm_a(sectors, 0.0), norm_b(sectors, 0.0);
    for (int c = 0; c < sectors; ++c)
        for (int r = 0; r < rings; ++r) {
            const double va = a.context[static_cast<std::size_t>(r) * sectors + c];
            const double vb = b.context[static_cast<std::size_t>(r) * sectors + c];
            norm_a[c] += va * va;
            norm_b[c] += vb * vb;
        }
    out.distance = 1.0;
    for (int shift = 0; shift < sectors; ++shift) {
        double sum = 0.0;
        int columns = 0;
        for (int c = 0; c < sectors; ++c) {
            const int cb = (c + shift) % sectors;
            if (norm_a[c] <= 0.0 || norm_b[cb] <= 0.0) continue;
            double dot = 0.0;
            for (int r = 0; r < rings; ++r)
                dot += static_cast<double>(a.context[static_cast<std::size_t>(r) * sectors + c]) *
                       b.context[static_cast<std::size_t>(r) * sectors + cb];
            sum += 1.0 - dot / std::sqrt(norm_a[c] * norm_b[cb]);
            ++columns;
        }
        const double d = columns > 0 ? sum / columns : 1.0;
        if (d < out.distance) {
            out.distance = d;
            out.shift = shift;
        }
    }
    return out;
}

std::vector<float> reduce_descriptor(const Descriptor& descriptor, int bins) {
    const int n = descriptor.bins();
    if (bins <= 0 || n % bins != 0)
        throw std::invalid_argument("reduce_descriptor: " + std::to_string(bins) + " bins do not divide " +
                                    std::to_string(n));
    const int k = n / bins;
    std::vector<float> out(static_cast<std::size_t>(bins), 0.0f);
    for (int b = 0; b < bins; ++b) {
        double s = 0.0;
        for (int j = 0; j < k; ++j) s += descriptor.ray_sum[static_cast<std::size_t>(b) * k + j];
        out[b] = static_cast<float>(s);
    }
    return out;
}

}  // namespace lodestar
