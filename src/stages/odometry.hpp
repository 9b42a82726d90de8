#pragma once
// Radar odometry core: per frame, motion prior (constant velocity, LodeStar rotation), optional de-skewing,
// oriented surface points, scan-to-submap registration, failure handling and the keyframe submap.
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <utility>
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
    /// Fraction of the azimuths acquired since the previous image (Eq. 7): 1 for a full-revolution image, less
    /// when the stale sectors were removed from `points`. A keyframe of a partial scan is completed with the
    /// preceding scans up to one revolution of azimuth (see `Odometry`).
    double refreshed_fraction = 1.0;
    /// When set (a partial image), `theta_L_rad` is not the yaw change prev -> curr but the yaw change between
    /// the mean acquisition times of the compared azimuths, from `theta_L_span_s->first` (previous image) to
    /// `->second` (this image), one revolution apart. The odometry anchors it on its own yaw history at the
    /// first time and extrapolates from the second time to the stamp with the current yaw rate.
    std::optional<std::pair<double, double>> theta_L_span_s;
    /// A full-revolution image: the mean acquisition times of the azimuths that theta_L compared (previous image,
    /// this image; LodestarRotation::mean_times_s). theta_L_rad is the yaw change prev -> curr as if the yaw rate
    /// were constant; while it changes (a turn starting, ending or reversing) the peak measures the change between
    /// these two times, which lags the stamps by about half a revolution (a lag of yaw acceleration x T^2 / 2 in
    /// the yaw change, 6 deg in a +-20 deg zigzag of period 20 s). The odometry then predicts the yaw at the stamp
    /// from this change anchored on its mid-sweep yaw history, with the yaw acceleration (see predict_yaw).
    std::optional<std::pair<double, double>> theta_L_times_s;
    /// The oriented surface points of `points` as acquired (not de-skewed), when the caller computed them
    /// (the pipeline does, in parallel): `compute_surface_points(points, config.surface)`. Empty: the odometry
    /// computes them. De-skewing is applied to the surface points (see compensate_motion).
    std::optional<std::vector<SurfacePoint>> surface_body;
    /// Whether process() fills OdometryOutput::map_points_world; a caller that makes them itself, later and in
    /// parallel, with world_points(), clears it.
    bool want_map_points = true;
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
    int registration_rounds = 0;   ///< association rounds of the registration that gave the pose
    int solver_iterations = 0;     ///< solver iterations of that registration, summed over its rounds
    int registrations = 0;         ///< registrations run for this frame (de-skew refinements re-register)
    bool keyframe = false;
    bool motion_compensated = false;
    double registration_ms = 0.0;  ///< surface points + registration, wall clock
    /// The velocity the frame's sweep was de-skewed with (empty: not de-skewed), for world_points().
    std::optional<BodyVelocity> deskew_velocity;
    /// The frame's feature points (motion compensated when enabled) in the world frame, for the map.
    std::vector<Eigen::Vector2d> map_points_world;
};

const char* to_string(OdometryOutput::Status status);

/// A frame's feature points in the world frame at its estimated pose, de-skewed with the velocity the odometry
/// used (`out.deskew_velocity`): the points of the map. Thread-safe (pure function).
std::vector<Eigen::Vector2d> world_points(const OdometryInput& in, const OdometryOutput& out);

/// Sequential odometry. Not thread-safe: one frame at a time, in stream order (stamps non-decreasing).
///
/// Partial scans (overlapping publication, `OdometryInput::refreshed_fraction` < 1): a partial scan registers
/// against the submap like a full one, but a keyframe made of it alone would cover only the refreshed sector,
/// and the next scans, refreshed elsewhere, would find little to match. So a keyframe of a partial scan holds
/// the points of the last registered scans (each in the world frame at its own registered pose, motion
/// compensated) back until their refreshed fractions add up to a full revolution; its surface points are
/// computed on that union. Full-revolution keyframes are the scan alone, as before.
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

    /// Runs the registration's association and residual evaluation in chunks on `parallel` (serial by
    /// default); the estimates do not depend on it.
    void set_parallel_for(ParallelFor parallel) { parallel_ = std::move(parallel); }

    /// Current body velocity estimate.
    const BodyVelocity& velocity() const { return velocity_; }
    std::size_t keyframe_count() const { return submap_.size(); }

private:
    struct Prior {
        Pose2 T_world_body;
        double dt_s = 0.0;
        bool used_lodestar = false;
        double theta_L_rad = 0.0;
        /// The yaw rate at the stamp and the yaw acceleration over the sweep, when predict_yaw made theta_L.
        std::optional<std::pair<double, double>> sweep_yaw_rate;
    };
    /// The yaw change prev -> curr, the yaw rate at the stamp and the yaw acceleration of a full revolution from
    /// its LodeStar rotation between mean acquisition times (OdometryInput::theta_L_times_s): the mid-sweep yaw
    /// of this frame is the previous frame's yaw at the first time (its de-skew model) plus the rotation, and a
    /// parabola through the previous mid-sweep yaws and this one carries it to the stamp. Empty without a
    /// de-skewed previous frame or mid-sweep history.
    struct YawPrediction {
        double theta_rad = 0.0;
        double yaw_rate = 0.0;
        double yaw_acceleration = 0.0;
    };
    std::optional<YawPrediction> predict_yaw(const OdometryInput& in) const;
    /// A full revolution's LodeStar yaw rate between its mean acquisition times, as (the middle of those times,
    /// rate); empty without theta_L_times_s.
    std::optional<std::pair<double, double>> lodestar_rate(const OdometryInput& in) const;
    /// A frame's (de-skewed) surface points and their registration from a guess.
    struct FrameFit {
        std::optional<BodyVelocity> velocity;  ///< the de-skewing velocity, empty: not de-skewed
        std::vector<SurfacePoint> surface;
        RegistrationResult registration;
    };
    /// `surface_raw`: the frame's surface points as acquired, de-skewed with `velocity` when given.
    /// `refine`: the guess is already a registered solution (see register_scan).
    FrameFit fit(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw,
                 const std::optional<BodyVelocity>& velocity, const Pose2& guess, double extra_radius_m,
                 bool refine) const;
    Prior predict(double stamp_s, const std::optional<double>& theta_L_rad,
                  const std::optional<YawPrediction>& yaw = std::nullopt) const;
    BodyVelocity compensation_velocity(const Prior& prior) const;
    OdometryOutput first_frame(const OdometryInput& in, const std::vector<SurfacePoint>& surface);
    /// Registration outcome -> status and pose; checks motion plausibility.
    void judge(const RegistrationResult& r, const Prior& prior, OdometryOutput& out) const;
    /// `refreshed_fraction`: the frame's (OdometryInput::refreshed_fraction); a partial scan's velocity is
    /// taken over the last revolution (see revolution_velocity).
    void accept(const OdometryOutput& out, const Prior& prior, double refreshed_fraction = 1.0);
    /// `full_revolution`: the frame is a complete revolution (not a partial scan of an overlapping publication).
    bool is_keyframe(const Pose2& T_world_body, bool full_revolution) const;

    /// Once the first motion is known, re-makes the first keyframe with motion compensation (it was taken
    /// before any velocity estimate, so its sweep is distorted).
    void compensate_first_keyframe(const BodyVelocity& velocity);
    /// The first keyframe in the submap de-skewed with `velocity` (deskew_first_keyframe) or as acquired again
    /// (restore_first_keyframe), while the first motion is being found.
    void deskew_first_keyframe(const BodyVelocity& velocity);
    void restore_first_keyframe();
    /// The first motion: the first keyframe is not de-skewed yet, so the registration measured the motion
    /// between the two acquisitions of the matched azimuths, which for a partial scan are one revolution apart,
    /// not one frame. Takes the velocity as that motion over the mean acquisition span, de-skews the first
    /// keyframe and the scan with it and registers again.
    void first_motion(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw, const Prior& prior,
                      FrameFit& f);
    /// Re-does the fit once, from the solution, with the registered velocity when it differs from the one used.
    void refine_compensation(const OdometryInput& in, const std::vector<SurfacePoint>& surface_raw,
                             const Prior& prior, const BodyVelocity& used, FrameFit& f) const;

    /// The yaw at the mean acquisition time of a frame's surface points, from its registered pose and the yaw
    /// rate it was de-skewed with. A de-skew rate error e moves the registered yaw at the stamp by about
    /// -e * (stamp - mean acquisition time) and leaves this one in place (to first order), so it measures the
    /// yaw history independently of the de-skewing.
    struct MidSweepYaw {
        double t_s = 0.0;
        double yaw = 0.0;  ///< unwrapped, on the scale of yaw_history_
        bool valid = false;
    };
    MidSweepYaw mid_sweep_yaw(const OdometryInput& in, const std::vector<SurfacePoint>& surface,
                              const BodyVelocity& used, const Pose2& T_world_body) const;
    /// The yaw rate at this frame's mid-sweep time from the mid-sweep yaws of the previous frames and this one
    /// (secant with one, parabola with two), as (rate at the stamp, yaw acceleration): the parabola's rate at
    /// the mid-sweep time carried to the stamp with its curvature; empty without a history.
    std::optional<std::pair<double, double>> sweep_yaw_rate(const OdometryInput& in, const std::vector<SurfacePoint>& surface,
                                         const BodyVelocity& used, const Pose2& T_world_body) const;

    /// A registered scan's points in the world frame and the fraction of the circle it covers.
    struct RecentScan {
        PointCloud points_world;
        double fraction = 1.0;
    };
    /// Keeps `scan` and the older recent scans still needed to cover one revolution together with it.
    void remember(RecentScan scan);
    /// Surface points (world frame) of a keyframe from the recent scans (the newest is the keyframe's own).
    std::vector<SurfacePoint> keyframe_surface_world() const;

    /// Partial scans: the velocity over the last revolution, from the registered pose of the scan about one
    /// revolution back (the refreshed fractions since then add up to a full circle) to `T_world_body` at
    /// `stamp_s`. One partial scan's registration rests on the refreshed sector alone, and its error depends on
    /// which sector that is (its geometry, its acquisition times). The velocity between two consecutive partial
    /// scans doubles that error and feeds it back: de-skewing the scan with its own registered motion shifts its
    /// registration by about half the velocity error times the frame interval, so the error flips sign from
    /// frame to frame without decaying, and the constant-velocity prior carries it on. On the low-RCS outport
    /// coast (1 s images, 2.5 s revolution) the estimate oscillated by metres and slid off by tens of metres.
    /// Over a revolution of n frames every sector counts once and the feedback gain falls to 1 / (2n - 1). Used for
    /// the de-skew refinement (translation and yaw) and the prior's translation (its yaw rate stays the last
    /// frame's). Empty for a full-revolution frame or without such a scan in the history.
    std::optional<BodyVelocity> revolution_velocity(const Pose2& T_world_body, double stamp_s,
                                                    double refreshed_fraction) const;
    /// A registered partial scan (stamp, pose, refreshed fraction) for partial_scan_velocity.
    struct PartialPose {
        double stamp_s = 0.0;
        Pose2 T_world_body;
        double fraction = 1.0;
    };
    std::deque<PartialPose> partial_poses_;  ///< registered partial scans, newest last; only while partial

    /// The yaw change prev -> curr from a LodeStar rotation over an acquisition span (see OdometryInput);
    /// empty when the history does not reach back to the span's start.
    std::optional<double> yaw_change_from_span(const OdometryInput& in) const;
    /// Unwrapped yaw at time t by linear interpolation of the history; empty outside it.
    std::optional<double> yaw_at(double t_s) const;

    Config config_;
    std::deque<std::pair<double, double>> yaw_history_;  ///< (stamp, unwrapped yaw) of the last frames
    std::deque<std::pair<double, double>> mid_history_;  ///< (mid-sweep time, unwrapped yaw), last 3 frames
    std::deque<RecentScan> recent_;  ///< newest last; only while scans are partial
    std::optional<OdometryInput> first_input_;  ///< kept until the first keyframe is compensated
    std::vector<SurfacePoint> first_surface_raw_;  ///< its surface points as acquired
    Submap submap_;
    bool initialised_ = false;
    bool velocity_known_ = false;  ///< false until a registered motion (and again after a failure)
    Pose2 last_pose_;
    double last_stamp_s_ = 0.0;
    double last_dt_s_ = 0.0;
    BodyVelocity velocity_;
    std::optional<std::pair<double, double>> last_lodestar_rate_;  ///< the previous frame's lodestar_rate
    std::optional<BodyVelocity> last_deskew_;  ///< the previous frame's de-skew velocity (empty: not de-skewed)
    mutable int registrations_ = 0;  ///< registrations run for the frame in process()
    ParallelFor parallel_;
    /// The association's buffers, kept from one registration to the next (no result depends on them).
    mutable AssociationWorkspace association_workspace_;
};

}  // namespace lodestar
