#include "stages/loop_closure.hpp"

#include <fmt/format.h>

#include <chrono>
#include <stdexcept>

namespace lodestar {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

LoopClosure::LoopClosure(const LoopClosureConfig& config, const RegistrationConfig& registration,
                         double surface_radius_m)
    : config_(config),
      database_(config.database),
      verifier_(config.verification, registration, surface_radius_m, config.database.rotation_bins),
      graph_(config.pose_graph) {
    if (!(config.odometry_sigma_m > 0.0) || !(config.odometry_sigma_deg > 0.0))
        throw std::invalid_argument("loop closure: odometry_sigma_m and odometry_sigma_deg must be > 0");
}

int LoopClosure::add(PlaceKeyframe keyframe) {
    const auto t0 = Clock::now();
    if (database_.size() > 0 && keyframe.seq <= database_.keyframe(database_.size() - 1).seq)
        throw std::invalid_argument("loop closure: keyframes must come in increasing sequence order");
    const Pose2 T_world_odometry = keyframe.T_world_body;
    const std::uint64_t seq = keyframe.seq;
    const std::size_t q = database_.add(std::move(keyframe));
    const std::size_t node = graph_.add_node(seq, T_world_odometry);
    if (node > 0) {
        const Pose2 T_prev = database_.keyframe(q - 1).T_world_body;
        const double st = config_.odometry_sigma_m, sr = deg_to_rad(config_.odometry_sigma_deg);
        graph_.add_odometry(node - 1, node, T_prev.inverse() * T_world_odometry,
                            Eigen::Vector3d(st * st, st * st, sr * sr).asDiagonal());
    }
    const PlaceKeyframe& query = database_.keyframe(q);
    std::vector<PlaceCandidate> candidates;
    for (const PlaceCandidate& c : database_.query(q)) {
        const PlaceKeyframe& k = database_.keyframe(c.index);
        const double distance = (query.T_world_body.translation() - k.T_world_body.translation()).norm();
        const double path = query.path_m - k.path_m;
        if (path >= config_.min_revisit_ratio * distance) {
            candidates.push_back(c);
            continue;
        }
        LoopCandidateRecord record;
        record.query_stamp_s = query.stamp_s;
        record.candidate_stamp_s = k.stamp_s;
        record.decision = "rejected";
        LoopVerification& v = record.verification;
        v.query_index = q;
        v.candidate_index = c.index;
        v.query_seq = query.seq;
        v.candidate_seq = k.seq;
        v.place_distance = c.place_distance;
        v.T_candidate_query = k.T_world_body.inverse() * query.T_world_body;
        v.reason = fmt::format("not a revisit: {:.0f} m of path for {:.0f} m apart (ratio below {:g})", path, distance,
                               config_.min_revisit_ratio);
        records_.push_back(std::move(record));
    }
    int accepted = 0;
    for (LoopVerification& v : verifier_.verify_candidates(database_, query, q, candidates)) {
        LoopCandidateRecord record;
        record.query_stamp_s = query.stamp_s;
        record.candidate_stamp_s = database_.keyframe(v.candidate_index).stamp_s;
        record.decision = v.passed() ? "accepted" : "rejected";
        if (v.passed()) {
            // Node indices are database indices: both grow by one per keyframe.
            graph_.add_loop(v.candidate_index, q, v.T_candidate_query, v.covariance);
            loop_record_.push_back(records_.size());
            ++accepted;
        }
        record.verification = std::move(v);
        records_.push_back(std::move(record));
    }
    seconds_ += since(t0);
    if (accepted > 0) optimise();
    return accepted;
}

void LoopClosure::optimise() {
    const auto t0 = Clock::now();
    graph_.optimise();
    ++optimisations_;
    nodes_at_last_optimisation_ = graph_.nodes();
    for (std::size_t k = 0; k < graph_.loops(); ++k)
        records_[loop_record_[k]].decision = graph_.loop_rejected(k) ? "switched-off" : "accepted";
    seconds_ += since(t0);
}

void LoopClosure::finish() {
    if (graph_.loops() > 0 && graph_.nodes() != nodes_at_last_optimisation_) optimise();
}

LoopClosureCounts LoopClosure::counts() const {
    LoopClosureCounts c;
    c.keyframes = database_.size();
    c.candidates = records_.size();
    for (const LoopCandidateRecord& r : records_) {
        if (r.verification.passed()) ++c.verified;
        else ++c.rejected_by_verification;
        if (r.decision == "switched-off") ++c.rejected_by_pose_graph;
    }
    c.loops = c.verified - c.rejected_by_pose_graph;
    c.optimisations = optimisations_;
    return c;
}

std::vector<LoopCandidateRecord> LoopClosure::candidates() const { return records_; }

std::vector<LoopClosureKeyframe> LoopClosure::keyframes() const {
    std::vector<LoopClosureKeyframe> out;
    out.reserve(database_.size());
    for (std::size_t i = 0; i < database_.size(); ++i) {
        const PlaceKeyframe& k = database_.keyframe(i);
        out.push_back({k.seq, k.stamp_s, k.T_world_body, graph_.loops() > 0 ? graph_.pose(i) : k.T_world_body});
    }
    return out;
}

std::vector<Eigen::Vector2d> LoopClosure::optimised_map_points() const {
    std::vector<Eigen::Vector2d> out;
    for (std::size_t i = 0; i < database_.size(); ++i) {
        const PlaceKeyframe& k = database_.keyframe(i);
        const Pose2 T_world_body = graph_.loops() > 0 ? graph_.pose(i) : k.T_world_body;
        for (const CompactSurfacePoint& p : k.surface) out.push_back(T_world_body * Eigen::Vector2d(p.x, p.y));
    }
    return out;
}

std::size_t LoopClosure::memory_bytes() const {
    std::size_t bytes = database_.memory_bytes();
    // Pose graph: a node (id, odometry pose, state) and an edge (indices, measurement, 3 x 3 information, switch).
    constexpr std::size_t kNodeBytes = 8 + 3 * 8 + 3 * 8, kEdgeBytes = 2 * 8 + 3 * 8 + 9 * 8 + 8 + 8;
    bytes += graph_.nodes() * kNodeBytes + (graph_.nodes() + graph_.loops()) * kEdgeBytes;
    for (const LoopCandidateRecord& r : records_)
        bytes += sizeof(r) + r.decision.capacity() + r.verification.reason.capacity();
    return bytes;
}

Pose2 correct_pose(const std::vector<LoopClosureKeyframe>& keyframes, std::uint64_t seq,
                   const Pose2& T_world_frame_odometry, std::size_t& hint) {
    if (keyframes.empty() || seq < keyframes.front().seq) return T_world_frame_odometry;
    if (hint >= keyframes.size() || keyframes[hint].seq > seq) hint = 0;
    while (hint + 1 < keyframes.size() && keyframes[hint + 1].seq <= seq) ++hint;
    const LoopClosureKeyframe& k = keyframes[hint];
    const Pose2 from_k = k.T_world_optimised * (k.T_world_odometry.inverse() * T_world_frame_odometry);
    if (hint + 1 == keyframes.size() || seq == k.seq) return from_k;
    // Between two keyframes: the pose carried by each, blended by the fraction of the way (frame numbers), so
    // the correction changes smoothly instead of jumping at the next keyframe.
    const LoopClosureKeyframe& next = keyframes[hint + 1];
    const Pose2 from_next = next.T_world_optimised * (next.T_world_odometry.inverse() * T_world_frame_odometry);
    const double f = static_cast<double>(seq - k.seq) / static_cast<double>(next.seq - k.seq);
    return {from_k.x + f * (from_next.x - from_k.x), from_k.y + f * (from_next.y - from_k.y),
            wrap_angle(from_k.yaw + f * wrap_angle(from_next.yaw - from_k.yaw))};
}

}  // namespace lodestar
