#pragma once
// The keyframes of a voyage kept for loop closure, and candidate retrieval by a kd-tree (nanoflann) over their
// place descriptors (place_descriptor.hpp). docs/loop-closure.md.
//
// A keyframe becomes searchable only once it is far enough back from the newest keyframe, both in time
// (min_time_gap_s) and along the path (min_path_gap_m): the recent past always looks like the present and is
// the odometry's business, not a loop. Time and path only grow, so a keyframe that is eligible for one query is
// eligible for every later one; the kd-tree (nanoflann's dynamic index: a logarithmic set of static trees, so
// an insertion costs O(log n) amortised rebuilds) therefore holds exactly the eligible keyframes and a query
// never has to filter the recent ones out (a query from a keyframe not in the database, later than the newest,
// also compares the few keyframes not yet in the tree directly). ScanContext candidates are re-ranked by the
// full Scan Context distance (`place_distance`) among the `kd_neighbours` nearest ring keys.
//
// Memory is bounded per keyframe: the place descriptor, the LodeStar descriptor reduced to `rotation_bins`
// bins (float), at most `max_surface_points` surface points in a compact form (float position, normal,
// covariance and planarity: 32 bytes instead of 88), and the bookkeeping. `memory_bytes()` counts it.
#include <cstdint>
#include <memory>
#include <vector>

#include "model/pose.hpp"
#include "stages/place_descriptor.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {


/// A surface point stored compactly (32 bytes), body frame of its keyframe.
struct CompactSurfacePoint {
    float x, y, normal_x, normal_y, cov_xx, cov_xy, cov_yy, planarity;
};
CompactSurfacePoint compact(const SurfacePoint& p);
SurfacePoint expand(const CompactSurfacePoint& p);

/// What loop closure keeps of a keyframe.
struct PlaceKeyframe {
    std::uint64_t seq = 0;   ///< frame sequence number of the keyframe
    double stamp_s = 0.0;
    double path_m = 0.0;     ///< distance travelled along the odometry up to this keyframe
    Pose2 T_world_body;      ///< odometry pose (the causal estimate)
    PlaceDescriptor place;
    std::vector<float> rotation_descriptor;      ///< LodeStar descriptor reduced to rotation_bins bins
    std::vector<CompactSurfacePoint> surface;    ///< body frame

    std::vector<SurfacePoint> surface_points() const;
    std::size_t memory_bytes() const;
};

/// Builds the stored form: the descriptor reduced, the surface points subsampled to at most the bound (every
/// k-th point, k = ceil(n / bound), deterministic) and compacted.
PlaceKeyframe make_place_keyframe(std::uint64_t seq, double stamp_s, double path_m, const Pose2& T_world_body,
                                  PlaceDescriptor place, const Descriptor& lodestar,
                                  const std::vector<SurfacePoint>& surface_body, const PlaceDatabaseConfig& config);

struct PlaceCandidate {
    std::size_t index = 0;      ///< keyframe index in the database
    double place_distance = 0.0;
    int shift = 0;              ///< ScanContext column shift, else 0
};

class PlaceDatabase {
public:
    /// Throws std::invalid_argument for a bad configuration.
    explicit PlaceDatabase(const PlaceDatabaseConfig& config);
    ~PlaceDatabase();
    PlaceDatabase(const PlaceDatabase&) = delete;
    PlaceDatabase& operator=(const PlaceDatabase&) = delete;

    /// Appends a keyframe (stamps and path non-decreasing, the key of the database's size and kind; throws
    /// std::invalid_argument otherwise) and makes searchable every older keyframe now far enough back from it.
    /// Returns its index.
    std::size_t add(PlaceKeyframe keyframe);

    /// Candidates for keyframe `query_index` among the searchable keyframes that are far enough back from it,
    /// best (smallest place distance) first, at most config.candidates.
    std::vector<PlaceCandidate> query(std::size_t query_index) const;
    /// Candidates for a descriptor of a keyframe at (stamp_s, path_m) not (yet) in the database.
    std::vector<PlaceCandidate> query(const PlaceDescriptor& place, double stamp_s, double path_m) const;

    std::size_t size() const { return keyframes_.size(); }
    std::size_t searchable() const { return searchable_; }
    const PlaceKeyframe& keyframe(std::size_t index) const { return keyframes_.at(index); }
    const PlaceDatabaseConfig& config() const { return config_; }
    /// Bytes held: keyframes plus the kd-tree's index.
    std::size_t memory_bytes() const;

private:
    struct Index;
    bool eligible(const PlaceKeyframe& candidate, double stamp_s, double path_m) const;
    PlaceDatabaseConfig config_;
    std::vector<PlaceKeyframe> keyframes_;
    std::vector<float> keys_;  ///< searchable keys, key_size floats each, in keyframe order
    int key_size_ = 0;
    std::size_t searchable_ = 0;  ///< keyframes [0, searchable_) are in the kd-tree
    std::unique_ptr<Index> index_;
};

}  // namespace lodestar
