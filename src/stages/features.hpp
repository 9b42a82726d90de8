#pragma once
// Marine radar features (paper Sec. "Maritime Radar Feature Extraction") and the CFEAR k-strongest baseline.
//
// Contour extraction ("Contour Extraction"): depending on the radar, coastlines show the highest or the lowest
// RCS of a land mass (`RadarMeta::contour_rcs`). The RCS filter keeps intensity >= contour_high_threshold (high
// pass) or 0 < intensity <= contour_low_threshold (low pass). A filtered pixel is a contour pixel only when it
// also lies on the boundary of the return region: at least one of its 4-neighbours is not a return (intensity
// below return_threshold, or outside the image). For a high-RCS radar this drops the interior of land masses
// whose strong returns fill the whole island and keeps its rim (the face toward the radar included); for a
// low-RCS radar, whose coasts are a band of weak returns around a saturated interior, the low pass already
// removes the interior and the boundary test thins the band to the outer coastline, dropping the inner edge
// of the band (which touches the interior, not the sea). With `contour_boundary` false the filter alone is
// used, as the authors' code does (high pass only there).
//
// k-nearest candidates ("k-nearest Feature Candidates"): per azimuth sector (`azimuth_bins` sectors, sector i
// covering [2*pi*i/n, 2*pi*(i+1)/n) counter-clockwise from the bow) the k candidates nearest the radar, the
// minimum range applied before counting and the maximum range as an outer limit. Mode contour+knearest takes
// the k nearest contour pixels: "the non-overlapping, nearest contour points".
//
// k-strongest (CFEAR, Adolfsson et al.): per azimuth sector the k strongest returns with intensity >= z_min
// (ties: the nearer first).
//
// Every mode works on the pixels of the Cartesian image directly, visiting only returns (non-zero pixels, found
// eight at a time), so the cost is proportional to the returns. Points are pixel centres in the body frame,
// ordered by sector, then range, then pixel index; points in stale sectors (overlap elimination, overlap.hpp)
// are skipped.
#include "model/config.hpp"
#include "model/frame.hpp"
#include "model/points.hpp"
#include "stages/overlap.hpp"
#include "stages/polar_lookup.hpp"

namespace lodestar {

/// True when the pixel passes the RCS filter of `meta.contour_rcs` (no boundary test).
bool passes_contour_filter(std::uint8_t intensity, ContourRcs rcs, const FeatureConfig& config);

/// Features of one image (CV_8UC1 of the geometry in `meta`) following `resolved.mode`; `resolved` must have the
/// auto fields filled (`resolve()`). Computes each return pixel's azimuth and range on the fly. `stale` may be
/// null. Throws std::invalid_argument on a mismatched image or an unresolved configuration.
PointCloud extract_features(const cv::Mat& image, const RadarMeta& meta, const FeatureConfig& resolved,
                            const StaleSectors* stale);

/// Same result, with the azimuths and ranges from a table built once for this geometry.
PointCloud extract_features(const cv::Mat& image, const PixelPolarTable& table, const FeatureConfig& resolved,
                            const StaleSectors* stale);

/// Feature extraction with its lookup table, built once per geometry and configuration; `extract` is const
/// and may be called concurrently.
class FeatureExtractor {
public:
    /// The pixel table is built on `parallel` (see PixelPolarTable).
    FeatureExtractor(const RadarMeta& meta, const FeatureConfig& resolved, const ParallelFor& parallel = ParallelFor{});
    PointCloud extract(const cv::Mat& image, const StaleSectors* stale) const;
    const FeatureConfig& config() const { return config_; }
    const PixelPolarTable& table() const { return table_; }

private:
    FeatureConfig config_;
    PixelPolarTable table_;
};

}  // namespace lodestar
