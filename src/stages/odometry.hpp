#pragma once
// Radar odometry core: per frame, motion prior (constant velocity, LodeStar rotation), optional de-skewing,
// oriented surface points, scan-to-submap registration, failure handling and the keyframe submap.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/frame.hpp"
#include "model/points.hpp"
#include "model/pose.hpp"
#include "stages/motion_compensation.hpp"
#include "stages/registration.hpp"

namespace lodestar {

/// One frame for the odometry: its feature points (body frame) and what is known of its timing and rotation.
struct OdometryInput {
    std::uint64_t seq = 0;
    double stamp_s = 0.0;
    PointCloud points;
    AzimuthTimes azimuth_times;
    RadarMeta meta;
    /// LodeStar rotation prev -> curr (yaw change of the body, Eq. 2) when the descriptor was trusted.
    std::optional<double> theta_L_rad;
};

/// The pose of one frame and how it was obtained.
struct OdometryOutput {
    enum class Status {
        Ok,          ///< registered
        FirstFrame,  ///< the origin of the world frame
        Degenerate,  ///< registered along the constrained directions only, the prior elsewhere
        Failed,      ///< registration failed or the frame failed upstream: pose from the motion model
    };
    std::uint64_t seq = 0;
    double stamp_s = 0.0;
    Pose2 T_world_body;
    Status status = Status::Failed;
    std::string message;        ///< why Degenerate / Failed; empty otherwise
    double theta_L_rad = 0.0;   ///< LodeStar part of the yaw change (0 when not used)
    double theta_P_rad = 0.0;   ///< registration part: yaw change = theta_L + theta_P
    bool used_lodestar = false;
    int input_points = 0;
    int surface_points = 0;
    int correspondences = 0;
    int registration_rounds = 0;
    bool keyframe = false;
    bool motion_compensated = false;
    double registration_ms = 0.0;  ///< surface points + registration, wall clock
    /// The frame's feature points (motion compensated when enabled) in the world frame, for the map.
    std::vector<Eigen::Vector2d> map_points_world;
};

const char* to_string(OdometryOutput::Status status);

/// Sequential odometry. Not thread-safe: one frame at a time, in stream order (stamps non-decreasing).
class Odometry {
public:
    /// `resolved` must have passed resolve() (metric fields > 0); throws std::invalid_argument otherwise.
    explicit Odometry(const Config& resolved);

    /// Estimates T_world_body of the next frame; the first frame is the origin.
    OdometryOutput process(const OdometryInput& in);

    /// A frame that failed upstream: pose by the motion model, status Failed, no keyframe.
    OdometryOutput skip(std::uint64_t seq, double stamp_s, std::string reason);

    /// Features, residual, loss, weights and keyframe policy in use.
    std::string describe() const;

    /// Current body velocity estimate.
    const BodyVelocity& velocity() const { return velocity_; }
    std::size_t keyframe_count() const { return submap_.size(); }

private:
    struct Prior {
        Pose2 T_world_body;
        double dt_s = 0.0;
        bool used_lodestar = false;
        double theta_L_rad = 0.0;
    };
    /// A frame's (de-skewed) points, surface points and registration from a guess.
    struct FrameFit {
        PointCloud points;
        std::vector<SurfacePoint> surface;
        RegistrationResult registration;
    };
    FrameFit fit(const OdometryInput& in, const std::optional<BodyVelocity>& velocity, const Pose2& guess,
                 double extra_radius_m) const;
    Prior predict(double stamp_s, const std::optional<double>& theta_L_rad) const;
    BodyVelocity compensation_velocity(const Prior& prior) const;
    OdometryOutput first_frame(const OdometryInput& in, const PointCloud& points,
                               const std::vector<SurfacePoint>& surface);
    /// Registration outcome -> status and pose; checks motion plausibility.
    void judge(const RegistrationResult& r, const Prior& prior, OdometryOutput& out) const;
    void accept(const OdometryOutput& out, const Prior& prior);
    bool is_keyframe(const Pose2& T_world_body) const;

    /// Once the first motion is known, re-makes the first keyframe with motion compensation (it was taken
    /// before any velocity estimate, so its sweep is distorted).
    void compensate_first_keyframe(const BodyVelocity& velocity);
    /// Re-does the fit once with the registered velocity when it differs from the one used for de-skewing.
    void refine_compensation(const OdometryInput& in, const Prior& prior, const BodyVelocity& used,
                             FrameFit& f) const;

    Config config_;
    std::optional<OdometryInput> first_input_;  ///< kept until the first keyframe is compensated
    Submap submap_;
    bool initialised_ = false;
    bool velocity_known_ = false;  ///< false until a registered motion (and again after a failure)
    Pose2 last_pose_;
    double last_stamp_s_ = 0.0;
    double last_dt_s_ = 0.0;
    BodyVelocity velocity_;
};

}  // namespace lodestar
