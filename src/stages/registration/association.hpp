#pragma once
// Data association of the registration: every source point with its nearest compatible target point in every
// keyframe of the submap (at most one match per source point per keyframe), weighted by CFEAR's similarity
// alpha (Eq. 6).
#include <cstdint>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"
#include "stages/parallel_for.hpp"
#include "stages/registration/submap.hpp"
#include "stages/surface_points.hpp"

namespace lodestar {

struct Match {
    const SurfacePoint* source = nullptr;  ///< body frame
    const SurfacePoint* target = nullptr;  ///< world frame
    double weight = 1.0;                   ///< alpha of Eq. 6
};

/// CFEAR similarity of two positive quantities: 2 min / (a + b), in [0, 1].
double similarity(double a, double b);

/// Eq. 6: the CFEAR combined weight Sim(point counts) + max(n_s . n_t, 0) + Sim(planarity), in [0, 3].
double similarity_weight(const SurfacePoint& source, const Eigen::Vector2d& source_normal_world,
                         const SurfacePoint& target);

/// Buffers of the association, reusable from one registration to the next: a registration's candidate lists
/// take megabytes, and memory freshly obtained for every registration costs its page faults (a fifth of the
/// association's time on a dense coast). Holds no state between registrations that changes a result.
struct AssociationWorkspace {
    /// A candidate target point, packed for the scan (its index in the keyframe's points() is kept apart).
    struct Candidate {
        double x, y, normal_x, normal_y;
    };
    struct Cache {
        double x = 0.0, y = 0.0;  ///< world position of the source point when its candidates were collected
        double radius = -1.0;     ///< the candidates hold every target point within this of (x, y); < 0: none
        std::uint32_t first = 0;  ///< its candidates in its chunk's storage
    };
    std::vector<Cache> cache;                                 ///< per source point
    std::vector<std::uint32_t> ends;                          ///< per source point and keyframe: end of its candidates
    std::vector<std::vector<Candidate>> chunk_candidates;     ///< per chunk of source points
    std::vector<std::vector<std::uint32_t>> chunk_indices;    ///< index in points() of each candidate
    std::vector<std::size_t> chunk_queries;
    std::vector<int> nearest;
    std::vector<double> weight;
};

/// The association of one source cloud with one submap over the rounds of a registration.
///
/// The grids are queried once per source point, for its candidates: the target points of every keyframe within
/// a cache radius of its world position at the time. Later rounds search the candidates instead of the grids
/// while the point has moved by at most (cache radius - gate) since: by the triangle inequality the candidates
/// then hold every target point within the gate, so the matches are exactly those of a grid query (the same
/// nearest, the same tie). A point that moved farther is queried again, and so is one whose cache radius is more
/// than twice the one asked for (its candidates would cost more to scan than a grid query). Once the gate has
/// shrunk, a point's candidates are narrowed, during the scan, to those within 1.25 gates of its position
/// (the same triangle inequality: they hold every target point within that radius), so the later rounds scan
/// a quarter to a third of them. Deterministic and independent of the ParallelFor: the points are processed in
/// fixed chunks, each writing its own slots.
class Association {
public:
    /// The source and the submap must outlive the association (`parallel` is copied).
    Association(const std::vector<SurfacePoint>& source_body, const Submap& submap, const RegistrationConfig& config,
                const ParallelFor& parallel);
    /// The same, with buffers kept by the caller across registrations (`workspace` must outlive the association
    /// and serve one association at a time).
    Association(const std::vector<SurfacePoint>& source_body, const Submap& submap, const RegistrationConfig& config,
                const ParallelFor& parallel, AssociationWorkspace& workspace);
    Association(const Association&) = delete;
    Association& operator=(const Association&) = delete;

    /// The matches at T_world_body within `gate_m` (keyframe-major, then source order). A point whose candidates
    /// do not cover the gate is queried again with `cache_radius_m` (at least the gate).
    std::vector<Match> match(const Pose2& T_world_body, double gate_m, double cache_radius_m);

    /// Grid queries made so far (source points x keyframes), for the benchmarks.
    std::size_t grid_queries() const { return grid_queries_; }

private:
    const std::vector<SurfacePoint>& source_;
    const Submap& submap_;
    double min_normal_cos_;
    bool similarity_weight_;
    ParallelFor parallel_;
    AssociationWorkspace own_;  ///< used when the caller keeps none
    AssociationWorkspace& w_;
    std::size_t grid_queries_ = 0;
};

}  // namespace lodestar
