#include "io/outputs/loop_outputs.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstring>

#include "io/outputs/atomic_file.hpp"

namespace lodestar::io {

std::string loops_csv(const std::vector<LoopCandidateRecord>& candidates) {
    std::string out =
        "query_seq,candidate_seq,query_stamp_s,candidate_stamp_s,place_distance,theta_L_deg,rotation_confidence,"
        "x_m,y_m,yaw_deg,registered,inlier_fraction,matched_fraction,residual_m,information_ratio,correspondences,"
        "correction_m,sigma_x_m,sigma_y_m,sigma_yaw_deg,decision,reason\n";
    for (const LoopCandidateRecord& r : candidates) {
        const LoopVerification& v = r.verification;
        std::string reason = v.reason;
        for (char& ch : reason)
            if (ch == ',' || ch == '\n' || ch == '\r') ch = ';';
        // T_candidate_query: the query keyframe's pose in the candidate keyframe's body frame.
        fmt::format_to(std::back_inserter(out),
                       "{},{},{:.6f},{:.6f},{:.5f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{},{:.3f},{:.3f},{:.3f},{:.4f},{},"
                       "{:.2f},{:.3f},{:.3f},{:.3f},{},{}\n",
                       v.query_seq, v.candidate_seq, r.query_stamp_s, r.candidate_stamp_s, v.place_distance,
                       rad_to_deg(v.theta_L_rad), v.rotation_confidence, v.T_candidate_query.x, v.T_candidate_query.y,
                       rad_to_deg(v.T_candidate_query.yaw), v.registered ? 1 : 0, v.inlier_fraction,
                       v.matched_fraction, v.residual_m, v.information_ratio, v.correspondences, v.correction_m,
                       std::sqrt(v.covariance(0, 0)), std::sqrt(v.covariance(1, 1)),
                       rad_to_deg(std::sqrt(v.covariance(2, 2))), r.decision, reason);
    }
    return out;
}

void write_loops_csv(const std::filesystem::path& path, const std::vector<LoopCandidateRecord>& candidates) {
    write_file_atomic(path, loops_csv(candidates));
}

void write_points_pcd(const std::filesystem::path& path, const std::vector<Eigen::Vector2d>& points_world) {
    std::string out = fmt::format(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\n"
        "TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA binary\n",
        points_world.size(), points_world.size());
    const std::size_t header = out.size();
    out.resize(header + points_world.size() * 16);
    char* p = out.data() + header;
    for (const Eigen::Vector2d& v : points_world) {
        const float fields[4] = {static_cast<float>(v.x()), static_cast<float>(v.y()), 0.0f, 1.0f};
        std::memcpy(p, fields, sizeof fields);  // PCD binary: the host's little-endian float layout
        p += sizeof fields;
    }
    write_file_atomic(path, out);
}

}  // namespace lodestar::io
