#pragma once
// The marine radar simulator: a procedural harbour/coastal world, a smooth vessel trajectory and a rotating
// antenna whose spokes are rendered by ray marching in polar space and scan-converted to head-up images.
// The physical model and what it leaves out are described in src/sim/README.md.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "model/frame.hpp"
#include "model/pose.hpp"
#include "stages/scan_conversion.hpp"

namespace lodestar::sim {

/// What to simulate.
struct ScenarioOptions {
    std::string scenario = "linear-inport";  ///< one of scenario_names()
    int frames = 0;                          ///< 0 = the scenario's default
    std::uint64_t seed = 1;                  ///< world, trajectory and noise all derive from it
    int size_px = 1024;                      ///< N of the N x N Cartesian image
    double resolution_m = 2.71;              ///< metres per pixel (and per polar range sample)
    /// Image publication period in seconds; 0 = the scenario's. Below the rotation period (2.5 s) consecutive
    /// images overlap: each holds the newest acquisition of every spoke slot, so part of it is stale.
    double publication_period_s = 0.0;
    /// Radar position in the Cartesian image (x = column, y = row), on integer pixels; unset = the geometric
    /// centre ((N-1)/2, (N-1)/2). The polar range is the same either way (the inscribed circle of a centred
    /// image), so an off-centre radar leaves part of the image beyond its range and part of its range outside.
    std::optional<Eigen::Vector2i> center_px;
    /// A change of the radar range during the voyage: from frame `first_frame` on, `resolution_m` metres per polar
    /// sample (and per Cartesian pixel). The number of samples per spoke stays the same, as on a real radar.
    struct RangeStep {
        int first_frame = 0;
        double resolution_m = 0.0;
    };
    /// Range steps in increasing first_frame order (empty = one range, `resolution_m`, for the whole voyage).
    std::vector<RangeStep> range_steps;
};

/// Names of the built-in scenarios, in a stable order.
std::vector<std::string> scenario_names();
/// One-line description of a scenario. Throws std::invalid_argument if the name is unknown.
std::string scenario_description(const std::string& name);

/// A target of known position (for tests and demos): buoys, moored ships and moving ships.
struct Landmark {
    enum class Kind { Buoy, MooredShip, MovingShip };
    Kind kind = Kind::Buoy;
    Eigen::Vector2d position_world = Eigen::Vector2d::Zero();  ///< centre, world frame, metres
    double yaw = 0.0;                                          ///< heading of the hull, world frame
    double half_length_m = 0.0;
    double half_beam_m = 0.0;
};

struct SimulatorImpl;

/// A simulated marine radar voyage. Cheap to copy (the world is shared, immutable).
class Simulator {
public:
    /// Builds the world and the trajectory. Throws std::invalid_argument on bad options.
    explicit Simulator(const ScenarioOptions& options);

    int frame_count() const;
    /// Resolution (`resolution_m`, the range before any range step), centre, size, contour_rcs, spokes per
    /// revolution, rotation period.
    RadarMeta meta() const;
    /// The metadata of frame `index`: meta() at the frame's own range (range_steps).
    RadarMeta meta_of(int index) const;
    /// Metres per polar sample (and per pixel) of frame `index` under the range steps.
    double range_step_of(int index) const;

    struct Frame {
        double stamp_s = 0.0;        ///< publication time = acquisition time of the newest spoke in the image
        cv::Mat image;               ///< CV_8UC1 N x N head-up, values multiples of 17
        AzimuthTimes azimuth_times;  ///< acquisition time per azimuth bin, NaN for missing spokes
        Pose2 T_world_body;          ///< ground truth at stamp_s
        RadarMeta meta;              ///< geometry of this image (meta_of(index))
    };
    /// Polar form of a frame: what a spoke-streaming radar would send before scan conversion.
    struct PolarFrame {
        double stamp_s = 0.0;
        cv::Mat polar;                    ///< spokes x samples CV_8UC1, row = spoke slot of polar_geometry()
        std::vector<double> spoke_time_s;  ///< acquisition time per spoke slot, NaN for missing spokes
        std::int64_t newest_acquisition = 0;  ///< acquisition number of the newest spoke (0 = first spoke)
        double range_step_m = 0.0;            ///< metres per sample of this frame (sample b at b * range_step_m)
    };

    /// Renders frame `index` (0 <= index < frame_count()). Pure and thread-safe: a function of (options, index)
    /// only; a spoke is a pure function of (seed, acquisition number), so spokes not re-acquired between two
    /// publications are pixel-identical in both images.
    Frame render(int index) const;
    /// The polar frame at the frame's range (range_step_of(index)).
    PolarFrame render_polar(int index) const;
    /// The polar frame at any range: the same spokes (times, poses, noise) sampled every `range_step_m` metres,
    /// e.g. to encode a revolution after a range change. Throws std::invalid_argument for a step outside
    /// (0, 100] m. The world is only guaranteed out to the largest range of the options' range steps.
    PolarFrame render_polar(int index, double range_step_m) const;

    /// T_world_body at each frame stamp. The first frame is not at the origin.
    Trajectory ground_truth() const;
    /// Continuous vessel pose at a UNIX time (extrapolated at constant velocity outside the simulated span).
    Pose2 pose_at(double t_s) const;
    /// Publication time of frame `index`.
    double stamp_of(int index) const;
    /// Acquisition time of spoke number `acquisition` (counted from the first spoke of the voyage).
    double acquisition_time(std::int64_t acquisition) const;

    /// Buoys, moored ships and moving ships with their positions at time t_s.
    std::vector<Landmark> landmarks_at(double t_s) const;
    /// True if the static world (land, breakwaters, piers) has a structure at this world point.
    bool is_land(const Eigen::Vector2d& p_world) const;

    const ScenarioOptions& options() const;
    /// Polar geometry at `resolution_m` (before any range step); polar_geometry_of(index) at frame `index`'s range.
    const PolarGeometry& polar_geometry() const;
    PolarGeometry polar_geometry_of(int index) const;
    double publication_period_s() const;
    /// Bytes held by the world raster.
    std::size_t world_bytes() const;

private:
    std::shared_ptr<const SimulatorImpl> impl_;
};

}  // namespace lodestar::sim
