#pragma once
// The marine radar simulator: a procedural harbour/coastal world, a smooth vessel trajectory and a rotating
// antenna whose spokes are rendered by ray marching in polar space and scan-converted to head-up images.
// The physical model and what it leaves out are described in src/sim/README.md.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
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
    /// Resolution, centre ((N-1)/2, (N-1)/2), size, contour_rcs, spokes per revolution, rotation period.
    RadarMeta meta() const;

    struct Frame {
        double stamp_s = 0.0;        ///< publication time = acquisition time of the newest spoke in the image
        cv::Mat image;               ///< CV_8UC1 N x N head-up, values multiples of 17
        AzimuthTimes azimuth_times;  ///< acquisition time per azimuth bin, NaN for missing spokes
        Pose2 T_world_body;          ///< ground truth at stamp_s
    };
    /// Polar form of a frame: what a spoke-streaming radar would send before scan conversion.
    struct PolarFrame {
        double stamp_s = 0.0;
        cv::Mat polar;                    ///< spokes x samples CV_8UC1, row = spoke slot of polar_geometry()
        std::vector<double> spoke_time_s;  ///< acquisition time per spoke slot, NaN for missing spokes
        std::int64_t newest_acquisition = 0;  ///< acquisition number of the newest spoke (0 = first spoke)
    };

    /// Renders frame `index` (0 <= index < frame_count()). Pure and thread-safe: a function of (options, index)
    /// only; a spoke is a pure function of (seed, acquisition number), so spokes not re-acquired between two
    /// publications are pixel-identical in both images.
    Frame render(int index) const;
    PolarFrame render_polar(int index) const;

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
    const PolarGeometry& polar_geometry() const;
    double publication_period_s() const;
    /// Bytes held by the world raster.
    std::size_t world_bytes() const;

private:
    std::shared_ptr<const SimulatorImpl> impl_;
};

}  // namespace lodestar::sim
