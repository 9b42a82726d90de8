#pragma once
// LodeStar descriptor (paper Eq. 1) and its circular cross-correlation (paper Eq. 2).
//
// Eq. 1: the descriptor is the ray integral of the Cartesian image along each azimuth,
//   L(theta_t) = sum_j I(p(r_j, theta_t)) * dr,   r_j = r_min + j * dr <= r_max,   theta_t = 2*pi*t/n,
// where p(r, theta) is the image point at range r and azimuth theta (counter-clockwise from the bow, around the
// radar centre of the metadata) and I is sampled with bilinear interpolation (points outside the image count 0).
// The ray sums are a linear map of the image, so `DescriptorExtractor` precomputes, once per image geometry, for
// every pixel the list of (bin, weight) it contributes to (the sum of its bilinear weights times dr over all
// samples of that bin) and then adds, per frame, only the non-zero pixels times their lists: the same L as the
// dense polar resampling (`compute_descriptor_dense`, kept as the reference) up to floating-point rounding,
// touching only the returns.
//
// Eq. 2: theta_L = argmax_theta  sum_mu L_prev(theta + mu) * L_curr(mu), the circular cross-correlation of the
// previous and the current descriptor. If the vessel turns counter-clockwise by d, a landmark's azimuth in the
// body frame decreases by d, L_curr(mu) = L_prev(mu + d), and the maximum lies at theta = d: theta_L is the yaw
// change of the BODY from prev to curr, counter-clockwise positive. `DescriptorCorrelator` evaluates the
// correlation by real FFTs (FFTW, plans made once), the descriptors' means removed (which shifts the correlation
// by a constant, so the argmax is that of the raw Eq. 2), refines the peak by a parabola through the three
// samples around it and wraps to (-pi, pi]. `correlate_direct` is the O(n^2) loop of the authors' code, used as
// the reference.
//
// Confidence: peak-to-side-lobe ratio (P - F) / (S - F), where P is the correlation maximum, F its minimum (the
// floor) and S the highest value outside the main lobe. The main lobe is the region around the peak where the
// correlation keeps falling: walking outward from the peak it ends at the running minimum once the correlation
// has risen again by more than 1 % of (P - F). A flat correlation (empty image) gives 0, an ambiguous one (two
// similar peaks, uncorrelated noise) a value near 1; a clean single peak gives large values (capped at 1000).
//
// Partial images (overlapping publication, Eq. 7): when only some azimuths were re-acquired since the previous
// image, the stale bins of the current descriptor repeat the previous descriptor exactly and pull the
// correlation to 0. `masked_spectrum` keeps only the refreshed bins of the current descriptor (their mean
// removed over those bins, every stale bin set to that mean so it contributes nothing); correlated with the
// previous frame's full spectrum, the peak is the rotation between the two acquisitions of those azimuths,
// which are one antenna revolution apart, not one frame. `yaw_change_over_interval` turns that rotation into
// the yaw change over the frame interval, with the scan-skew correction: the antenna sweeps clockwise at
// Omega = 2 pi / T relative to the hull, so while the hull turns counter-clockwise by theta a landmark's body
// azimuth falls by theta and the antenna reaches it theta / Omega later; the landmark is re-seen after
// span + theta / Omega, and the yaw rate is theta / (span + theta / Omega) (a full-revolution image pair is
// rotated by the yaw change / (1 - omega / Omega), see src/sim/README.md).
#include <complex>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "model/config.hpp"
#include "model/frame.hpp"
#include "stages/overlap.hpp"
#include "stages/parallel_for.hpp"

namespace lodestar {

/// Eq. 1 descriptor: ray_sum[t] is L at azimuth 2*pi*t/n (counter-clockwise from the bow), in intensity x metres.
struct Descriptor {
    std::vector<double> ray_sum;

    int bins() const { return static_cast<int>(ray_sum.size()); }
    double bin_width_rad() const;
};

/// Sparse, exact bilinear ray-sum operator of one image geometry (Eq. 1). Immutable after construction:
/// share one instance between threads; `compute` is const and allocation-free apart from the result.
class DescriptorExtractor {
public:
    /// `resolved` must have min_range_m, max_range_m and range_step_m filled (see `resolve()`).
    /// Throws std::invalid_argument for an invalid geometry or configuration. The tables are built in chunks on
    /// `parallel` (the same tables, bit for bit, whatever runs the chunks).
    DescriptorExtractor(const RadarMeta& meta, const DescriptorConfig& resolved,
                        const ParallelFor& parallel = ParallelFor{});

    /// Descriptor of a CV_8UC1 image of this geometry; throws std::invalid_argument otherwise.
    Descriptor compute(const cv::Mat& image) const;
    /// Same into an existing descriptor (resized if needed).
    void compute(const cv::Mat& image, Descriptor& out) const;

    const RadarMeta& meta() const { return meta_; }
    int bins() const { return bins_; }
    /// Number of stored (pixel, bin, weight) entries and the memory they take.
    std::size_t entries() const { return weight_.size(); }
    std::size_t memory_bytes() const;

private:
    RadarMeta meta_;
    int bins_ = 0;
    // Pixel k contributes weight_[offset_[k] + j] to bin (first_bin_[k] + j) mod bins_, j < offset_[k+1]-offset_[k].
    std::vector<std::uint32_t> offset_;
    std::vector<std::uint16_t> first_bin_;
    std::vector<float> weight_;
};

/// Reference implementation of Eq. 1: dense bilinear polar resampling, bins x samples. Slow (all samples).
Descriptor compute_descriptor_dense(const cv::Mat& image, const RadarMeta& meta, const DescriptorConfig& resolved);

/// Rotation between two frames from their descriptors.
struct RotationEstimate {
    double theta_rad = 0.0;   ///< yaw change of the body from prev to curr, counter-clockwise positive, (-pi, pi]
    double confidence = 0.0;  ///< peak-to-side-lobe ratio (see the top of this header); 0 for a flat correlation
    bool valid = false;       ///< confidence >= min_confidence and |theta| <= max_rotation_deg
};

/// Spectrum of one mean-removed descriptor (n/2 + 1 complex values, FFTW's r2c layout), with the timing of the
/// image it came from (filled by the caller, used to scale the rotation, see `yaw_change_over_interval`).
struct DescriptorSpectrum {
    int bins = 0;
    std::vector<std::complex<double>> values;
    double energy = 0.0;  ///< sum of squares of the mean-removed (used) bins; 0 for a constant descriptor
    /// Bins that entered the spectrum (1) and bins masked out as stale (0); empty: all bins.
    std::vector<std::uint8_t> refreshed;
    /// Acquisition time of each bin (`descriptor_bin_times`); empty when unknown.
    std::vector<double> bin_times_s;
    double stamp_s = std::numeric_limits<double>::quiet_NaN();  ///< publication time of the image; NaN unknown
};

/// FFT circular cross-correlation (Eq. 2). Plans are made once in the constructor (under a process-wide mutex,
/// FFTW's planner is not thread-safe); `spectrum` and `correlate` are const and may run concurrently from any
/// number of threads (new-array execute on per-call fftw_malloc buffers). Copies share the plans.
class DescriptorCorrelator {
public:
    /// `bins` is the descriptor length; `config` gives min_confidence and max_rotation_deg.
    DescriptorCorrelator(int bins, const DescriptorConfig& config);

    /// Per frame (parallel stage). Throws std::invalid_argument if the descriptor length differs.
    DescriptorSpectrum spectrum(const Descriptor& descriptor) const;
    /// Spectrum of the refreshed bins only (`refreshed[t]` != 0): the mean of those bins removed, every other
    /// bin set to that mean, so that only refreshed bins contribute to the correlation. An all-ones mask gives
    /// `spectrum(descriptor)`; an empty result (energy 0) when fewer than 3 bins are refreshed. Throws
    /// std::invalid_argument if the descriptor or mask length differs.
    DescriptorSpectrum masked_spectrum(const Descriptor& descriptor, const std::vector<std::uint8_t>& refreshed) const;
    /// Rotation from prev to curr (serial stage).
    RotationEstimate correlate(const DescriptorSpectrum& prev, const DescriptorSpectrum& curr) const;
    /// The mean-removed circular correlation c[m] = sum_i curr[i] * prev[(i + m) mod n] (for tests and plots).
    std::vector<double> correlation(const DescriptorSpectrum& prev, const DescriptorSpectrum& curr) const;

    int bins() const { return bins_; }

private:
    struct Plans;
    int bins_;
    DescriptorConfig config_;
    std::shared_ptr<const Plans> plans_;
};

/// Reference O(n^2) circular correlation as the authors' code does it, c[m] = sum_i curr[i] * prev[(i+m) mod n],
/// followed by the same mean correction, peak refinement and confidence as DescriptorCorrelator.
RotationEstimate correlate_direct(const Descriptor& prev, const Descriptor& curr,
                                  const DescriptorConfig& config = {});

/// Peak search, parabolic refinement and confidence of a mean-removed circular correlation (c[m] as above).
RotationEstimate analyse_correlation(const std::vector<double>& correlation, const DescriptorConfig& config);

/// Refreshed-bin mask of a descriptor of `bins` bins: bin t (azimuth 2 pi t / bins) is 1 unless its azimuth lies
/// in a stale sector. All ones when `stale` has no sectors. Throws std::invalid_argument when bins <= 0.
std::vector<std::uint8_t> refreshed_bins(int bins, const StaleSectors& stale);

/// Acquisition time of each descriptor bin: the time of azimuth 2 pi t / bins in `times` (NaN where unknown);
/// empty when `times` is empty. Throws std::invalid_argument when bins <= 0.
std::vector<double> descriptor_bin_times(int bins, const AzimuthTimes& times);

/// Mean of curr_times[t] - prev_times[t] over the bins with refreshed[t] != 0 (all bins when `refreshed` is
/// empty) where both are finite: the time between the two acquisitions that a masked correlation compares.
/// NaN when the vectors are empty, differ in length, or no bin qualifies.
double mean_acquisition_span(const std::vector<double>& prev_times, const std::vector<double>& curr_times,
                             const std::vector<std::uint8_t>& refreshed);

/// Yaw change over `dt_s` from a descriptor rotation `theta_rad` measured between acquisitions `span_s` apart:
/// dt * theta / (span + theta * T / (2 pi)) with T = `rotation_period_s` (scan skew, see the top of this
/// header); no skew correction when T <= 0. Returns `theta_rad` unchanged when span or dt is not positive
/// and finite.
double yaw_change_over_interval(double theta_rad, double span_s, double dt_s, double rotation_period_s);

}  // namespace lodestar
