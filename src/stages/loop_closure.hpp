#pragma once
// Loop closure of a voyage, keyframe by keyframe (docs/loop-closure.md): the place database, the verification of
// each new keyframe's candidates and the pose graph, in one sequential object. Free of TBB and I/O: the pipeline
// runs it in a serial node beside the odometry (src/graph/pipeline.cpp), fed the place keyframes in sequence
// order, so its result is a function of the keyframes alone (the same at any thread count).
//
// Per keyframe (`add`): it joins the database (which makes the keyframes far enough back searchable), its
// candidates are retrieved and verified (`LoopVerifier::verify_candidates`: at most one accepted per keyframe),
// it joins the pose graph as a node with an odometry edge from the previous keyframe (the odometry's relative
// pose; the covariance is `odometry_sigma_m` / `odometry_sigma_deg` plus the pose graph's drift model), and an
// accepted candidate becomes a loop edge. The graph is optimised whenever a loop was added, and once more by
// `finish()` when keyframes came after the last optimisation. A loop the pose graph switches off
// (PoseGraph::loop_rejected after the last optimisation) counts as rejected.
//
// The causal odometry is never changed. `correct()` gives any frame's optimised pose from its odometry pose and
// the keyframe at or before it.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"
#include "stages/loop_verification.hpp"
#include "stages/place_database.hpp"
#include "stages/pose_graph.hpp"

namespace lodestar {

/// One verified candidate and its final decision, as written to loops.csv.
struct LoopCandidateRecord {
    LoopVerification verification;
    double query_stamp_s = 0.0, candidate_stamp_s = 0.0;
    /// "accepted" (a loop edge kept by the pose graph), "rejected" (by the verification; `verification.reason`
    /// says why), "switched-off" (passed the verification, switched off by the pose graph).
    std::string decision;
};

/// A keyframe of the pose graph: its odometry pose and its optimised pose.
struct LoopClosureKeyframe {
    std::uint64_t seq = 0;
    double stamp_s = 0.0;
    Pose2 T_world_odometry;
    Pose2 T_world_optimised;
};

struct LoopClosureCounts {
    std::uint64_t keyframes = 0;             ///< place keyframes in the database and the graph
    std::uint64_t candidates = 0;            ///< candidates verified
    std::uint64_t verified = 0;              ///< passed the verification (at most one per keyframe)
    std::uint64_t rejected_by_verification = 0;
    std::uint64_t rejected_by_pose_graph = 0;  ///< verified, then switched off
    std::uint64_t loops = 0;                 ///< loop edges kept: verified - rejected_by_pose_graph
    std::uint64_t optimisations = 0;
};

class LoopClosure {
public:
    /// `registration` and `surface_radius_m`: the odometry's resolved settings (see LoopVerifier). Throws
    /// std::invalid_argument on a bad configuration.
    LoopClosure(const LoopClosureConfig& config, const RegistrationConfig& registration, double surface_radius_m);

    /// Adds the next place keyframe (sequence numbers increasing; stamps and path non-decreasing) and verifies
    /// its candidates. Returns the number of loops it accepted (0 or 1).
    int add(PlaceKeyframe keyframe);
    /// Optimises once more when keyframes came after the last optimisation (at the end of the voyage).
    void finish();

    LoopClosureCounts counts() const;
    /// Every candidate so far, in the order verified, with its decision as of the last optimisation.
    std::vector<LoopCandidateRecord> candidates() const;
    std::vector<LoopClosureKeyframe> keyframes() const;
    /// The keyframes' stored surface points at their optimised poses (world frame): the map rebuilt from the
    /// optimised trajectory, bounded by the keyframes (PlaceDatabaseConfig::max_surface_points each).
    std::vector<Eigen::Vector2d> optimised_map_points() const;
    /// Bytes held: the database, the graph (estimated) and the candidate records.
    std::size_t memory_bytes() const;
    /// CPU seconds spent in add() and finish().
    double seconds() const { return seconds_; }

    const PlaceDatabase& database() const { return database_; }

private:
    void optimise();
    LoopClosureConfig config_;
    PlaceDatabase database_;
    LoopVerifier verifier_;
    PoseGraph graph_;
    std::vector<LoopCandidateRecord> records_;
    std::vector<std::size_t> loop_record_;  ///< loop edge k -> its record
    std::size_t nodes_at_last_optimisation_ = 0;
    std::uint64_t optimisations_ = 0;
    double seconds_ = 0.0;
};

/// The optimised pose of a frame: T_world_optimised(k) x T_world_odometry(k)^-1 x T_world_frame_odometry with k
/// the last keyframe at or before `seq` (`keyframes` in sequence order), blended linearly (x, y, yaw) with the
/// same carried by the next keyframe by the fraction of the frames between the two; after the last keyframe
/// carried by it alone; the odometry pose itself before the first keyframe. `hint` (in/out) is the index to start
/// looking from, for a pass over frames in order.
Pose2 correct_pose(const std::vector<LoopClosureKeyframe>& keyframes, std::uint64_t seq,
                   const Pose2& T_world_frame_odometry, std::size_t& hint);

}  // namespace lodestar
