#pragma once
// Rotation-invariant place descriptors of a keyframe for loop-closure retrieval (docs/loop-closure.md).
//
// A revisit sees the same coast from about the same place, but usually with another heading: in the head-up
// image a heading change is a rotation about the radar, i.e. a circular shift of every azimuth-indexed quantity.
// Two descriptors are implemented; both are rotation invariant by construction and both are computed from
// the image (and the LodeStar descriptor of Eq. 1, which the pipeline computes for every frame anyway):
//
// - SpectrumRange: the magnitudes |F_k|, k = 1..harmonics, of the discrete Fourier transform of the LodeStar
//   ray-sum descriptor L(theta_t) (paper Eq. 1). A circular shift of L multiplies F_k by a phase only, so |F_k|
//   does not depend on the heading (the same property that lets Eq. 2 find the rotation by correlation). The
//   magnitudes are normalised to unit length, so the descriptor does not depend on the overall return
//   strength. Concatenated with a range profile: per range ring, the summed intensity of the returns per unit
//   area, also normalised to unit length, times `range_weight`. The key is the whole vector; the distance is
//   Euclidean.
// - ScanContext (Kim and Kim, IROS 2018, adapted to a head-up radar image): a polar grid of rings x sectors
//   holding the maximum intensity of the returns in each cell (0..1). The ring key (per ring, the mean over
//   sectors) is rotation invariant and is the kd-tree key; the distance is that of Scan Context: the minimum
//   over circular column shifts of the mean cosine distance of the non-empty columns.
//
// Only returns at or above `return_threshold` and beyond `min_range_m` count (sea clutter is strongest near the
// vessel and would make every place look alike). The LodeStar descriptor is also kept, reduced to
// `rotation_bins` bins (`reduce_descriptor`), for the verification's rotation estimate (loop_verification.hpp).
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "model/config.hpp"
#include "model/frame.hpp"
#include "stages/descriptor.hpp"

namespace lodestar {

// PlaceDescriptorKind and PlaceDescriptorConfig are in model/config.hpp (the configuration aggregate).

struct PlaceDescriptor {
    PlaceDescriptorKind kind = PlaceDescriptorKind::SpectrumRange;
    std::vector<float> key;  ///< rotation-invariant vector for the kd-tree
    int rings = 0;
    int sectors = 0;
    /// ScanContext: rings x sectors, row-major (ring r, sector s at r * sectors + s), max intensity 0..255;
    /// sector s covers azimuths [2 pi s / sectors, 2 pi (s + 1) / sectors) counter-clockwise from the bow.
    /// Empty for SpectrumRange.
    std::vector<std::uint8_t> context;
    double return_fraction = 0.0;  ///< fraction of the annulus' pixels that are returns (an empty sea: ~0)

    std::size_t memory_bytes() const { return sizeof(*this) + key.capacity() * sizeof(float) + context.capacity(); }
};

/// Computes place descriptors of images of one geometry. Immutable after construction, thread-safe.
class PlaceDescriptorExtractor {
public:
    /// Throws std::invalid_argument for an invalid geometry or configuration (naming the field).
    PlaceDescriptorExtractor(const RadarMeta& meta, const PlaceDescriptorConfig& config);

    /// Descriptor of a CV_8UC1 image of this geometry and its LodeStar descriptor (used by SpectrumRange; it
    /// must have at least 2 * harmonics + 1 bins). Throws std::invalid_argument on a mismatched image.
    PlaceDescriptor compute(const cv::Mat& image, const Descriptor& lodestar) const;

    const PlaceDescriptorConfig& config() const { return config_; }
    /// Length of the key.
    int key_size() const;

private:
    RadarMeta meta_;
    PlaceDescriptorConfig config_;
    double max_range_m_ = 0.0;
    std::vector<double> ring_pixels_;  ///< pixels of the image in each ring (the geometry's, computed once)
    long annulus_pixels_ = 0;
};

/// Rotation-invariant distance between two descriptors of the same kind and size (see the top of this
/// header); for ScanContext also the best column shift (sectors, b shifted by it matches a), else 0.
struct PlaceDistance {
    double distance = 0.0;
    int shift = 0;
};
/// Throws std::invalid_argument when the kinds or sizes differ.
PlaceDistance place_distance(const PlaceDescriptor& a, const PlaceDescriptor& b);

/// The LodeStar descriptor summed into `bins` bins (bin b of the result covers bins [b k, (b + 1) k) of the
/// input, k = input bins / bins); throws std::invalid_argument unless `bins` divides the input length.
std::vector<float> reduce_descriptor(const Descriptor& descriptor, int bins);

}  // namespace lodestar
