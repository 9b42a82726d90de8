#include "stages/registration/association.hpp"

#include <algorithm>
#include <cmath>

namespace lodestar {

double similarity(double a, double b) { return (a + b) > 0.0 ? 2.0 * std::min(a, b) / (a + b) : 0.0; }

namespace {

/// Source points per chunk of the parallel association: a few chunks per frame (thousands of surface points),
/// each long enough to outweigh its scheduling.
constexpr std::size_t kAssociationGrain = 512;

}  // namespace

double similarity_weight(const SurfacePoint& source, const Eigen::Vector2d& source_normal_world,
                         const SurfacePoint& target) {
    return similarity(source.point_count, target.point_count) +
           std::max(source_normal_world.dot(target.normal), 0.0) + similarity(source.planarity, target.planarity);
}

Association::Association(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                         const RegistrationConfig& config, const ParallelFor& parallel)
    : Association(source_body, submap, config, parallel, own_) {}

Association::Association(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                         const RegistrationConfig& config, const ParallelFor& parallel, AssociationWorkspace& workspace)
    : source_(source_body),
      submap_(submap),
      min_normal_cos_(std::cos(deg_to_rad(config.max_normal_angle_deg))),
      similarity_weight_(config.similarity_weight),
      parallel_(parallel),
      w_(workspace) {
    const std::size_t chunks = (source_body.size() + kAssociationGrain - 1) / kAssociationGrain;
    w_.cache.assign(source_body.size(), AssociationWorkspace::Cache{});
    w_.ends.assign(source_body.size() * submap.size(), 0);
    if (w_.chunk_candidates.size() < chunks) w_.chunk_candidates.resize(chunks);
    if (w_.chunk_indices.size() < chunks) w_.chunk_indices.resize(chunks);
    for (std::size_t c = 0; c < chunks; ++c) {
        w_.chunk_candidates[c].clear();
        w_.chunk_indices[c].clear();
    }
    w_.chunk_queries.assign(chunks, 0);
}

std::vector<Match> Association::match(const Pose2& T_world_body, double gate_m, double cache_radius_m) {
    using Candidate = AssociationWorkspace::Candidate;
    const double cos_yaw = std::cos(T_world_body.yaw), sin_yaw = std::sin(T_world_body.yaw);
    const std::size_t n = source_.size(), keyframes = submap_.size();
    const double query_radius = std::max(cache_radius_m, gate_m);
    // Candidates are narrowed to this radius once it is well inside the cache (see the class comment).
    const double narrow_radius = 1.25 * gate_m;
    // Every source point's nearest compatible point in every keyframe, each written in its own slot (so the
    // chunks may run in any order or at once), then the matches in keyframe-major, source order.
    std::vector<int>& nearest = w_.nearest;
    std::vector<double>& weight = w_.weight;
    nearest.assign(n * keyframes, -1);
    weight.assign(n * keyframes, 1.0);
    parallel_(n, kAssociationGrain, [&](std::size_t begin, std::size_t end) {
        const std::size_t chunk = begin / kAssociationGrain;
        std::vector<Candidate>& storage = w_.chunk_candidates[chunk];
        std::vector<std::uint32_t>& indices = w_.chunk_indices[chunk];
        for (std::size_t i = begin; i < end; ++i) {
            const Eigen::Vector2d& mean = source_[i].mean;
            const Eigen::Vector2d p(cos_yaw * mean.x() - sin_yaw * mean.y() + T_world_body.x,
                                    sin_yaw * mean.x() + cos_yaw * mean.y() + T_world_body.y);
            const Eigen::Vector2d& n_body = source_[i].normal;
            const Eigen::Vector2d normal(cos_yaw * n_body.x() - sin_yaw * n_body.y(),
                                         sin_yaw * n_body.x() + cos_yaw * n_body.y());
            AssociationWorkspace::Cache& cache = w_.cache[i];
            std::uint32_t* ends = w_.ends.data() + i * keyframes;
            // The margin covers the rounding of the distances (the gate is metres, the margin nanometres).
            const double moved = std::sqrt((p.x() - cache.x) * (p.x() - cache.x) + (p.y() - cache.y) * (p.y() - cache.y));
            // A cache made for a much wider gate (the first round of an uncertain guess) is queried again at the
            // current radius: its scan would cost more than the grid query.
            const bool covered = cache.radius >= 0.0 && cache.radius <= 2.0 * query_radius &&
                                 moved + gate_m <= cache.radius - 1e-9 * query_radius;
            // The nearest compatible target per keyframe (candidates in keyframe, then index order; of equal
            // distances the first, as in the grid query).
            const double px = p.x(), py = p.y(), nx = normal.x(), ny = normal.y();
            const double gate2 = gate_m * gate_m;
            if (!covered) {
                // Grid queries: the candidates within the query radius, searched as they are collected.
                // A point that had candidates and moved out of them is queried again for a radius of its
                // recent motion beyond the gate (any radius at least the gate gives the same matches).
                const double radius = cache.radius >= 0.0
                                          ? std::min(query_radius, gate_m + std::max(0.25 * gate_m, 2.0 * moved))
                                          : query_radius;
                cache.x = px;
                cache.y = py;
                cache.radius = radius;
                cache.first = static_cast<std::uint32_t>(storage.size());
                const std::size_t expected = (end - begin) * keyframes * 16;
                if (storage.capacity() < expected) {
                    storage.reserve(expected);
                    indices.reserve(expected);
                }
                for (std::size_t k = 0; k < keyframes; ++k) {
                    const SurfaceIndex& keyframe = submap_.keyframe(k);
                    const std::vector<SurfaceIndex::Packed>& packed = keyframe.packed();
                    double best_d2 = gate2;
                    int& best = nearest[k * n + i];
                    keyframe.for_each_within(px, py, radius, [&](std::uint32_t j) {
                        const SurfaceIndex::Packed& q = packed[j];
                        storage.push_back({q.x, q.y, q.normal_x, q.normal_y});
                        indices.push_back(j);
                        const double dx = q.x - px, dy = q.y - py;
                        const double d2 = dx * dx + dy * dy;
                        if (d2 < best_d2 && q.normal_x * nx + q.normal_y * ny >= min_normal_cos_) {
                            best_d2 = d2;
                            best = static_cast<int>(j);
                        }
                    });
                    ends[k] = static_cast<std::uint32_t>(storage.size());
                }
                w_.chunk_queries[chunk] += keyframes;
            } else {
                const bool narrow = cache.radius > 1.5 * narrow_radius &&
                                    moved + narrow_radius <= cache.radius - 1e-9 * cache.radius;
                const double narrow2 = narrow_radius * narrow_radius;
                std::uint32_t kept = cache.first, m = cache.first;
                for (std::size_t k = 0; k < keyframes; ++k) {
                    double best_d2 = gate2;
                    int& best = nearest[k * n + i];
                    for (; m < ends[k]; ++m) {
                        const Candidate q = storage[m];
                        const std::uint32_t j = indices[m];
                        const double dx = q.x - px, dy = q.y - py;
                        const double d2 = dx * dx + dy * dy;
                        if (d2 < best_d2 && q.normal_x * nx + q.normal_y * ny >= min_normal_cos_) {
                            best_d2 = d2;
                            best = static_cast<int>(j);
                        }
                        if (narrow && d2 < narrow2) {
                            storage[kept] = q;
                            indices[kept] = j;
                            ++kept;
                        }
                    }
                    if (narrow) ends[k] = kept;
                }
                if (narrow) {
                    cache.x = px;
                    cache.y = py;
                    cache.radius = narrow_radius;
                }
            }
            if (similarity_weight_) {
                // similarity_weight() from the packed target (the same terms in the same order).
                const double count = source_[i].point_count, planarity = source_[i].planarity;
                for (std::size_t k = 0; k < keyframes; ++k) {
                    const int j = nearest[k * n + i];
                    if (j < 0) continue;
                    const SurfaceIndex& keyframe = submap_.keyframe(k);
                    const SurfaceIndex::Packed& q = keyframe.packed()[static_cast<std::size_t>(j)];
                    const SurfaceIndex::Shape& shape = keyframe.shapes()[static_cast<std::size_t>(j)];
                    weight[k * n + i] = similarity(count, shape.point_count) +
                                        std::max(nx * q.normal_x + ny * q.normal_y, 0.0) +
                                        similarity(planarity, shape.planarity);
                }
            }
        }
    });
    grid_queries_ = 0;
    for (const std::size_t q : w_.chunk_queries) grid_queries_ += q;
    std::vector<Match> matches;
    matches.reserve(n * keyframes);
    for (std::size_t k = 0; k < keyframes; ++k) {
        const std::vector<SurfacePoint>& targets = submap_.keyframe(k).points();
        for (std::size_t i = 0; i < n; ++i) {
            const int j = nearest[k * n + i];
            if (j >= 0) matches.push_back({&source_[i], &targets[static_cast<std::size_t>(j)], weight[k * n + i]});
        }
    }
    return matches;
}

}  // namespace lodestar
