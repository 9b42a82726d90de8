#include "stages/overlap.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace lodestar {

int StaleSectors::count() const {
    return static_cast<int>(std::count_if(stale.begin(), stale.end(), [](std::uint8_t s) { return s != 0; }));
}

namespace {

/// Visits every pixel that is non-zero in `prev` or `curr` and applies the rule of the header.
template <class SectorOf>
StaleSectors detect(const cv::Mat& prev, const cv::Mat& curr, const RadarMeta& meta, const OverlapConfig& config,
                    SectorOf&& sector_of) {
    if (config.sectors <= 0)
        throw std::invalid_argument(fmt::format("detect_stale_sectors: {} sectors", config.sectors));
    StaleSectors out;
    out.stale.assign(static_cast<std::size_t>(config.sectors), 0);
    if (!config.enabled) return out;
    out.changed.assign(static_cast<std::size_t>(config.sectors), 0);
    check_radar_image(prev, meta, "detect_stale_sectors (previous image)");
    check_radar_image(curr, meta, "detect_stale_sectors (current image)");
    const int n = meta.image_size_px;
    const int sectors = config.sectors;
    std::vector<std::uint8_t> changed(static_cast<std::size_t>(sectors), 0);
    std::vector<int> returns(static_cast<std::size_t>(sectors), 0);
    for (int r = 0; r < n; ++r) {
        const std::uint8_t* a = prev.ptr<std::uint8_t>(r);
        const std::uint8_t* b = curr.ptr<std::uint8_t>(r);
        int c = 0;
        while (c < n) {
            if (c + 8 <= n) {
                std::uint64_t wa, wb;
                std::memcpy(&wa, a + c, sizeof(wa));
                std::memcpy(&wb, b + c, sizeof(wb));
                if ((wa | wb) == 0) {
                    c += 8;
                    continue;
                }
            }
            if ((a[c] | b[c]) != 0) {
                const auto s = static_cast<std::size_t>(sector_of(r, c));
                if (a[c] != b[c]) changed[s] = 1;
                if (b[c] != 0) ++returns[s];
            }
            ++c;
        }
    }
    for (int s = 0; s < sectors; ++s) {
        // Identical sectors have the same returns in both images, so counting the current image suffices.
        const auto i = static_cast<std::size_t>(s);
        out.stale[i] = (!changed[i] && returns[i] >= config.min_returns && returns[i] > 0) ? 1 : 0;
        out.changed[i] = changed[i];
    }
    return out;
}

}  // namespace

StaleSectors detect_stale_sectors(const cv::Mat& prev, const cv::Mat& curr, const RadarMeta& meta,
                                  const OverlapConfig& config) {
    const int sectors = config.sectors;
    return detect(prev, curr, meta, config,
                  [&](int r, int c) { return azimuth_sector(pixel_azimuth_rad(meta, c, r), sectors); });
}

StaleSectors detect_stale_sectors(const cv::Mat& prev, const cv::Mat& curr, const PixelSectorMap& map,
                                  const OverlapConfig& config) {
    if (map.sectors() != config.sectors)
        throw std::invalid_argument(fmt::format("detect_stale_sectors: sector map of {} sectors, configuration {}",
                                                map.sectors(), config.sectors));
    const std::uint16_t* sector = map.data();
    const std::size_t n = static_cast<std::size_t>(map.size_px());
    return detect(prev, curr, map.meta(), config, [&](int r, int c) {
        return static_cast<int>(sector[static_cast<std::size_t>(r) * n + static_cast<std::size_t>(c)]);
    });
}

StaleSectors stale_from_times(const AzimuthTimes& prev, const AzimuthTimes& curr, int sectors) {
    if (sectors <= 0) throw std::invalid_argument(fmt::format("stale_from_times: {} sectors", sectors));
    if (prev.size() != curr.size())
        throw std::invalid_argument(fmt::format("stale_from_times: {} time bins in the previous image, {} in the current",
                                                prev.size(), curr.size()));
    StaleSectors out;
    out.stale.assign(static_cast<std::size_t>(sectors), 0);
    const std::size_t bins = curr.size();
    if (bins == 0) return out;
    auto bin_stale = [&](std::size_t b) {
        const double tp = prev.time_s[b];
        const double tc = curr.time_s[b];
        if (std::isnan(tc)) return !std::isnan(tp);  // not acquired now; the old data (if any) is still shown
        if (std::isnan(tp)) return false;            // first acquisition
        return !(tc > tp);                           // not re-acquired after the previous image
    };
    // all_stale[s] stays 1 while every bin seen for sector s is stale; seen[s] counts the bins of sector s.
    std::vector<std::uint8_t> all_stale(static_cast<std::size_t>(sectors), 1);
    std::vector<int> seen(static_cast<std::size_t>(sectors), 0);
    const double two_pi = 2.0 * std::numbers::pi;
    for (std::size_t b = 0; b < bins; ++b) {
        const double centre = two_pi * (static_cast<double>(b) + 0.5) / static_cast<double>(bins);
        const auto s = static_cast<std::size_t>(azimuth_sector(centre, sectors));
        ++seen[s];
        if (!bin_stale(b)) all_stale[s] = 0;
    }
    for (int s = 0; s < sectors; ++s) {
        const auto i = static_cast<std::size_t>(s);
        if (seen[i] > 0) {
            out.stale[i] = all_stale[i];
        } else {
            const double centre = two_pi * (s + 0.5) / sectors;
            out.stale[i] = bin_stale(curr.bin_of(centre)) ? 1 : 0;
        }
    }
    return out;
}

}  // namespace lodestar
