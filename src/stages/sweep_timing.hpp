#pragma once
// When each azimuth of an image was acquired, for images whose source does not say (the original Pohang and
// Ulsan data, images published by a radar's display software, sequences without azimuth_times.bin).
//
// Assumptions (docs/sequence-format.md, "Images without spoke times"):
//  - the antenna turns clockwise seen from above (every marine radar in ../shared/notes/marine-radar-network.md)
//    at a constant rate 2 pi / T relative to the hull;
//  - the newest spoke of an image was acquired at its publication time (the stamp);
//  - T is the metadata's rotation_period; where it is unknown, a full-revolution image is taken as one revolution
//    per publication interval (T = dt), and a partial image (overlapping publication) as T = dt / f with f the
//    fraction of the circle refreshed since the previous image (pixel identity, Eq. 7);
//  - where the antenna stood at the stamp: for a partial image, the clockwise end of the arc refreshed since the
//    previous image (pixel identity: the arc of the refreshed fraction's length that holds the most changed and
//    the fewest stale sectors); for a full revolution the bow (nothing in the image says otherwise).
// Under these, an azimuth c was last swept at t(c) = stamp - T * ((c - a0) mod 2 pi) / (2 pi), a0 the antenna
// azimuth at the stamp (counter-clockwise from the bow).
#include <cstddef>
#include <deque>
#include <optional>

#include "model/frame.hpp"
#include "stages/overlap.hpp"

namespace lodestar {

/// Per-bin acquisition times (bin centres) of a sweep that ends at `stamp_s` with the antenna at
/// `antenna_azimuth_rad`, for a clockwise antenna of period `rotation_period_s` (> 0). The result is marked
/// `derived`. Throws std::invalid_argument when bins <= 0 or the period is not positive.
AzimuthTimes derive_azimuth_times(int bins, double stamp_s, double rotation_period_s, double antenna_azimuth_rad);

/// The antenna azimuth at publication of a partial image: the clockwise end (the lower counter-clockwise edge) of
/// the arc of `refreshed_fraction` of the circle that best matches the sectors' evidence (+1 for a sector whose
/// pixels changed, -1 for a stale one, 0 for a sector without evidence). Empty when the sectors carry no
/// evidence of change (`changed` empty or all zero), nothing is stale, or the fraction is not in (0, 1).
std::optional<double> antenna_azimuth_from_refresh(const StaleSectors& stale, double refreshed_fraction);

/// Fraction of the circle refreshed since the previous image, from the sectors that carry evidence (changed or
/// stale); sectors with too few returns to judge do not count. Empty when no sector carries evidence.
std::optional<double> refreshed_fraction_from_evidence(const StaleSectors& stale);

/// The rotation period of a radar whose metadata does not give it, from one frame interval: T = dt / f (see the
/// top of this header). Empty when dt or f is not positive.
std::optional<double> rotation_period_from_interval(double dt_s, double refreshed_fraction);

/// The rotation period of a radar whose metadata does not give it, over a voyage: the median of the last
/// `window` per-interval estimates (rotation_period_from_interval), since one frame's refreshed fraction is noisy.
class RotationPeriodEstimator {
public:
    explicit RotationPeriodEstimator(std::size_t window = 15) : window_(window) {}
    /// Adds the estimate of one frame interval (ignored when rotation_period_from_interval has none).
    void add(double dt_s, double refreshed_fraction);
    /// The median of the estimates kept; empty before the first.
    std::optional<double> period_s() const;

private:
    std::size_t window_;
    std::deque<double> estimates_;
};

}  // namespace lodestar
