#pragma once
// Overlapping data elimination (paper Eq. 7 and Sec. "Overlapping Data Elimination").
//
// A marine radar publishes images faster than it turns, so an image is the sum of scan vectors acquired over
// several publication intervals (Eq. 7: I_i = V(t0:t1) + V(t1:t2) + V(t2:t3) ~ I_i^part), and consecutive
// images share the sectors that were not swept in between. Those sectors carry the previous image's data
// again; their features must not be matched a second time. The circle is cut into `sectors` equal azimuth
// sectors (sector i covers [2*pi*i/n, 2*pi*(i+1)/n) counter-clockwise from the bow, `azimuth_sector()`).
//
// From pixels (`detect_stale_sectors`): a sector is stale when every pixel in it is identical in the previous
// and the current image, i.e. nothing in it was re-acquired. Real acquisitions never repeat bit-for-bit (speckle,
// sea clutter, receiver noise), so on full-revolution data every sector differs and nothing is removed. The
// `min_returns` guard: a sector with fewer than `min_returns` return pixels (non-zero), and any empty sector, is
// never stale. An empty identical sector yields no features either way, so removing it gains nothing, while
// calling it stale would report spurious overlap on empty sea in full-revolution data; with too few returns,
// "identical" is also weak evidence of staleness. Only pixels that are non-zero in either image are visited (an identical zero pair
// needs no look), so the cost is proportional to the returns.
//
// From acquisition times (`stale_from_times`), where the source knows when each azimuth was acquired: a time bin
// is stale when it was not re-acquired after the previous image (current time not later than the previous one,
// or never acquired now although it was before); a sector is stale when all time bins whose centres lie in it
// are stale (the bin holding the sector centre when none does), matching the pixel rule, under which a sector
// refreshed in part differs and so is kept.
#include <cstdint>
#include <vector>

#include "model/config.hpp"
#include "model/frame.hpp"
#include "stages/polar_lookup.hpp"

namespace lodestar {

/// Per azimuth sector: 1 when the sector holds data already seen in the previous image.
struct StaleSectors {
    /// Sector i covers azimuths [2*pi*i/n, 2*pi*(i+1)/n), counter-clockwise from the bow.
    std::vector<std::uint8_t> stale;
    /// Sector i: 1 when its pixels differ from the previous image (evidence that it was swept since); filled by
    /// detect_stale_sectors (empty from stale_from_times). A sector neither stale nor changed had too few returns
    /// to judge.
    std::vector<std::uint8_t> changed;

    int sectors() const { return static_cast<int>(stale.size()); }
    /// Number of stale sectors.
    int count() const;
    /// False when there are no sectors.
    bool is_stale(double azimuth_rad) const {
        return !stale.empty() && stale[static_cast<std::size_t>(azimuth_sector(azimuth_rad, sectors()))] != 0;
    }
};

/// Stale sectors of `curr` relative to `prev` (both CV_8UC1 images of the geometry in `meta`). Computes each
/// return pixel's azimuth on the fly. Returns `config.sectors` fresh sectors when `config.enabled` is false.
/// Throws std::invalid_argument on mismatched images or a non-positive sector count.
StaleSectors detect_stale_sectors(const cv::Mat& prev, const cv::Mat& curr, const RadarMeta& meta,
                                  const OverlapConfig& config);
/// Same, with the pixel sectors from a map built once for this geometry and `config.sectors` (identical result,
/// faster). Throws std::invalid_argument when the map's sector count differs from the configuration's.
StaleSectors detect_stale_sectors(const cv::Mat& prev, const cv::Mat& curr, const PixelSectorMap& map,
                                  const OverlapConfig& config);

/// Stale sectors from per-azimuth acquisition times of the two images (see the top of this header).
/// Throws std::invalid_argument when the two time vectors differ in length or `sectors` <= 0.
StaleSectors stale_from_times(const AzimuthTimes& prev, const AzimuthTimes& curr, int sectors);

}  // namespace lodestar
