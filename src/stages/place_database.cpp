#include "stages/place_database.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <nanoflann.hpp>

namespace lodestar {

CompactSurfacePoint compact(const SurfacePoint& p) {
    return {static_cast<float>(p.mean.x()),         static_cast<float>(p.mean.y()),
            static_cast<float>(p.normal.x()),       static_cast<float>(p.normal.y()),
            static_cast<float>(p.covariance(0, 0)), static_cast<float>(p.covariance(0, 1)),
            static_cast<float>(p.covariance(1, 1)), static_cast<float>(p.planarity)};
}

SurfacePoint expand(const CompactSurfacePoint& c) {
    SurfacePoint p;
    p.mean = {c.x, c.y};
    p.normal = Eigen::Vector2d(c.normal_x, c.normal_y).normalized();
    p.covariance << c.cov_xx, c.cov_xy, c.cov_xy, c.cov_yy;
    p.planarity = c.planarity;
    p.point_count = 1;
    return p;
}

std::vector<SurfacePoint> PlaceKeyframe::surface_points() const {
    std::vector<SurfacePoint> out;
    out.reserve(surface.size());
    for (const CompactSurfacePoint& c : surface) out.push_back(expand(c));
    return out;
}

std::size_t PlaceKeyframe::memory_bytes() const {
    return sizeof(*this) - sizeof(place) + place.memory_bytes() + rotation_descriptor.capacity() * sizeof(float) +
           surface.capacity() * sizeof(CompactSurfacePoint);
}

PlaceKeyframe make_place_keyframe(std::uint64_t seq, double stamp_s, double path_m, const Pose2& T_world_body,
                                  PlaceDescriptor place, const Descriptor& lodestar,
                                  const std::vector<SurfacePoint>& surface_body, const PlaceDatabaseConfig& config) {
    PlaceKeyframe k;
    k.seq = seq;
    k.stamp_s = stamp_s;
    k.path_m = path_m;
    k.T_world_body = T_world_body;
    k.place = std::move(place);
    k.rotation_descriptor = reduce_descriptor(lodestar, config.rotation_bins);
    const std::size_t n = surface_body.size(), bound = static_cast<std::size_t>(config.max_surface_points);
    const std::size_t stride = n > bound ? (n + bound - 1) / bound : 1;
    k.surface.reserve((n + stride - 1) / stride);
    for (std::size_t i = 0; i < n; i += stride) k.surface.push_back(compact(surface_body[i]));
    k.surface.shrink_to_fit();
    return k;
}

/// nanoflann's view of the searchable keys.
struct KeyDataset {
    const std::vector<float>* keys = nullptr;
    int dim = 0;
    std::size_t count = 0;
    std::size_t kdtree_get_point_count() const { return count; }
    float kdtree_get_pt(std::size_t idx, std::size_t d) const {
        return (*keys)[idx * static_cast<std::size_t>(dim) + d];
    }
    template <class BBox>
    bool kdtree_get_bbox(BBox&) const {
        return false;
    }
};

struct PlaceDatabase::Index {
    using Tree = nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann::L2_Simple_Adaptor<float, KeyDataset>,
                                                            KeyDataset, -1, std::uint32_t>;
    KeyDataset dataset;
    Tree tree;
    Index(const std::vector<float>* keys, int dim)
        : dataset{keys, dim, 0}, tree(dim, dataset, nanoflann::KDTreeSingleIndexAdaptorParams(10), 1u << 24) {}
};

PlaceDatabase::PlaceDatabase(const PlaceDatabaseConfig& config) : config_(config) {
    if (!(config.min_time_gap_s >= 0.0) || !(config.min_path_gap_m >= 0.0))
        throw std::invalid_argument("place database: min_time_gap_s and min_path_gap_m must be >= 0");
    if (config.candidates < 1 || config.kd_neighbours < config.candidates)
        throw std::invalid_argument("place database: need 1 <= candidates <= kd_neighbours");
    if (config.max_surface_points < 10) throw std::invalid_argument("place database: max_surface_points must be >= 10");
    if (config.rotation_bins < 8) throw std::invalid_argument("place database: rotation_bins must be >= 8");
    if (!(config.max_place_distance >= 0.0))
        throw std::invalid_argument("place database: max_place_distance must be >= 0");
}

PlaceDatabase::~PlaceDatabase() = default;

bool PlaceDatabase::eligible(const PlaceKeyframe& candidate, double stamp_s, double path_m) const {
    return candidate.stamp_s <= stamp_s - config_.min_time_gap_s && candidate.path_m <= path_m - config_.min_path_gap_m;
}

std::size_t PlaceDatabase::add(PlaceKeyframe keyframe) {
    if (keyframe.place.key.empty()) throw std::invalid_argument("place database: keyframe without a place key");
    if (!keyframes_.empty()) {
        const PlaceKeyframe& last = keyframes_.back();
        if (keyframe.place.kind != last.place.kind || static_cast<int>(keyframe.place.key.size()) != key_size_)
            throw std::invalid_argument("place database: keyframe " + std::to_string(keyframe.seq) +
                                        " has a place descriptor of another kind or size");
        if (keyframe.stamp_s < last.stamp_s || keyframe.path_m < last.path_m)
            throw std::invalid_argument("place database: keyframe " + std::to_string(keyframe.seq) +
                                        " is older than the previous one (stamp or path decreases)");
    } else {
        key_size_ = static_cast<int>(keyframe.place.key.size());
        index_ = std::make_unique<Index>(&keys_, key_size_);
    }
    keyframes_.push_back(std::move(keyframe));
    const PlaceKeyframe& newest = keyframes_.back();
    const std::size_t first_new = searchable_;
    while (searchable_ + 1 < keyframes_.size() && eligible(keyframes_[searchable_], newest.stamp_s, newest.path_m)) {
        const std::vector<float>& key = keyframes_[searchable_].place.key;
        keys_.insert(keys_.end(), key.begin(), key.end());
        ++searchable_;
    }
    if (searchable_ > first_new) {
        index_->dataset.count = searchable_;
        index_->tree.addPoints(static_cast<std::uint32_t>(first_new), static_cast<std::uint32_t>(searchable_ - 1));
    }
    return keyframes_.size() - 1;
}

std::vector<PlaceCandidate> PlaceDatabase::query(std::size_t query_index) const {
    const PlaceKeyframe& q = keyframes_.at(query_index);
    return query(q.place, q.stamp_s, q.path_m);
}

std::vector<PlaceCandidate> PlaceDatabase::query(const PlaceDescriptor& place, double stamp_s, double path_m) const {
    std::vector<PlaceCandidate> out;
    if (keyframes_.empty()) return out;
    if (static_cast<int>(place.key.size()) != key_size_ || place.kind != keyframes_.front().place.kind)
        throw std::invalid_argument("place database: query descriptor of another kind or size");
    // Every searchable keyframe is eligible for the newest; an older query may see some that are not: fetch
    // more and filter (exact: nanoflann returns the true nearest neighbours).
    std::size_t want = static_cast<std::size_t>(config_.kd_neighbours);
    while (searchable_ > 0) {
        const std::size_t k = std::min(want, searchable_);
        std::vector<std::uint32_t> indices(k);
        std::vector<float> dist2(k);
        nanoflann::KNNResultSet<float, std::uint32_t> result(k);
        result.init(indices.data(), dist2.data());
        index_->tree.findNeighbors(result, place.key.data(), nanoflann::SearchParams());
        const std::size_t found = result.size();
        out.clear();
        for (std::size_t i = 0; i < found; ++i) {
            const PlaceKeyframe& c = keyframes_[indices[i]];
            if (!eligible(c, stamp_s, path_m)) continue;
            PlaceCandidate cand;
            cand.index = indices[i];
            if (place.kind == PlaceDescriptorKind::ScanContext) {
                const PlaceDistance d = place_distance(place, c.place);
                cand.place_distance = d.distance;
                cand.shift = d.shift;
            } else {
                cand.place_distance = std::sqrt(std::max(0.0f, dist2[i]));
            }
            out.push_back(cand);
        }
        if (out.size() >= static_cast<std::size_t>(config_.kd_neighbours) || k == searchable_) break;
        want *= 2;
    }
    // Keyframes not yet in the tree (within the gaps of the newest one) may be far enough back from a query of
    // a later keyframe not in the database: compared directly (few: the gaps bound them).
    for (std::size_t i = searchable_; i < keyframes_.size(); ++i) {
        const PlaceKeyframe& c = keyframes_[i];
        if (!eligible(c, stamp_s, path_m)) continue;
        const PlaceDistance d = place_distance(place, c.place);
        out.push_back({i, d.distance, d.shift});
    }
    // Deterministic order: distance, then index.
    std::sort(out.begin(), out.end(), [](const PlaceCandidate& a, const PlaceCandidate& b) {
        return a.place_distance != b.place_distance ? a.place_distance < b.place_distance : a.index < b.index;
    });
    if (config_.max_place_distance > 0.0)
        out.erase(std::remove_if(out.begin(), out.end(),
                                 [&](const PlaceCandidate& c) { return c.place_distance > config_.max_place_distance; }),
                  out.end());
    if (out.size() > static_cast<std::size_t>(config_.candidates)) out.resize(static_cast<std::size_t>(config_.candidates));
    return out;
}

std::size_t PlaceDatabase::memory_bytes() const {
    std::size_t bytes = sizeof(*this) + keys_.capacity() * sizeof(float);
    for (const PlaceKeyframe& k : keyframes_) bytes += k.memory_bytes();
    // nanoflann: one index entry (uint32) and about one tree node (~48 bytes) per leaf of <= 10 points, plus the
    // tree-assignment vector: bounded by ~16 bytes per searchable keyframe.
    bytes += searchable_ * 16;
    return bytes;
}

}  // namespace lodestar
