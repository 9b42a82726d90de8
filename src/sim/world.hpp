#pragma once
// Internal parts of the simulator: scenario specifications, the vessel trajectory, the procedural world.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "model/frame.hpp"
#include "model/pose.hpp"

namespace lodestar::sim {

// ---- Deterministic hashing: every random quantity is a pure function of (seed, stream, indices). ----
inline std::uint64_t mix64(std::uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}
inline std::uint64_t hash_of(std::uint64_t seed, std::uint64_t stream, std::uint64_t a, std::uint64_t b = 0) {
    return mix64(mix64(mix64(seed ^ (stream * 0xd1b54a32d192ed03ULL)) + a) + b);
}
/// Uniform in [0, 1).
inline double unit_of(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

/// A small sequential generator for construction-time choices.
class Rng {
public:
    Rng(std::uint64_t seed, std::uint64_t stream) : state_(hash_of(seed, stream, 0x5eed)) {}
    double uniform() { return unit_of(mix64(state_++)); }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    int integer(int lo, int hi) { return lo + static_cast<int>(uniform() * (hi - lo + 1)) % (hi - lo + 1); }
    double sign() { return uniform() < 0.5 ? -1.0 : 1.0; }

private:
    std::uint64_t state_;
};

/// Value noise in [-1, 1] with a lattice of period `scale_m`, smooth (C1) interpolation.
double value_noise(std::uint64_t seed, std::uint64_t stream, double x, double y, double scale_m);

// ---- Scenarios ----
enum class CoastKind { Both, OneSide, OutPort };

/// One leg of a programmed route: straight travel, then a turn (raised-cosine yaw rate, as the random turns).
struct RouteLeg {
    double straight_s = 0.0;
    double turn_deg = 0.0;         ///< > 0: to port (counter-clockwise)
    double turn_rate_deg_s = 4.0;  ///< peak yaw rate of the turn
};

struct ScenarioSpec {
    std::string name;
    std::string description;
    int default_frames = 300;
    double rotation_period_s = 2.5;
    double publication_period_s = 2.5;
    ContourRcs contour_rcs = ContourRcs::High;
    // Motion.
    double speed_min_m_s = 3.0;
    double speed_max_m_s = 4.0;
    bool speed_ramp = false;  ///< accelerate from min to max over the voyage (leaving port)
    int turns = 2;
    double turn_rate_min_deg_s = 1.0;  ///< peak yaw rate of a turn
    double turn_rate_max_deg_s = 2.0;
    double turn_angle_min_deg = 10.0;
    double turn_angle_max_deg = 30.0;
    double wander_rate_deg_s = 0.2;
    double spin_rate_deg_s = 0.0;  ///< non-zero: pure rotation in place
    /// A programmed route instead of the random turns (voyages that come back: a circuit, there and back, a
    /// survey pattern; docs/loop-closure.md): the legs in order, the whole list `program_repeats` times.
    std::vector<RouteLeg> program;
    int program_repeats = 1;
    // World.
    CoastKind coast = CoastKind::Both;
    double channel_min_m = 180.0;  ///< distance from the route to the coast, varies along the route
    double channel_max_m = 320.0;
    double clearance_m = 90.0;  ///< no structure closer than this to the route
    int breakwaters = 3;
    int piers = 5;
    int islands = 1;
    int rocks = 2;
    int moving_ships = 3;
    int anchored_ships = 0;
    double buoy_spacing_m = 220.0;
    double hilliness = 0.5;
    double land_penetration_m = 110.0;  ///< how far inland returns fade out
    double clutter_db = -24.0;          ///< sea clutter mean at the clutter range, dB below saturation
    double clutter_range_m = 150.0;     ///< range up to which clutter is strongest
    /// Perceptual aliasing (a marina of identical piers): > 0 replaces the random piers by identical ones (the
    /// same length and width, perpendicular to the route, no moored ships) every this many metres of route on
    /// both banks.
    double pier_spacing_m = 0.0;
    double coast_roughness = 1.0;  ///< factor on the fractal coastline's amplitude (small: straight, uniform banks)
};

const std::vector<ScenarioSpec>& scenario_specs();
const ScenarioSpec& scenario_spec(const std::string& name);  ///< throws std::invalid_argument

// ---- Trajectory: vessel pose sampled finely in time relative to the voyage start ----
class Motion {
public:
    /// Integrates the smooth yaw-rate and speed profiles of `spec` over [0, duration_s].
    Motion(const ScenarioSpec& spec, std::uint64_t seed, double duration_s);
    /// Pose at tau seconds after the voyage start; linear extrapolation outside.
    Pose2 pose(double tau_s) const;
    double duration_s() const { return dt_ * (samples_.size() - 1); }
    /// Route points every `spacing_s` seconds (for world construction).
    std::vector<Pose2> route(double spacing_s) const;

private:
    struct Sample {
        double x, y, yaw;  // yaw unwrapped
        double vx, vy, yaw_rate;
    };
    double dt_ = 0.02;
    std::vector<Sample> samples_;
};

// ---- World ----
enum class Material : std::uint8_t { Water = 0, Land = 1, Concrete = 2, Metal = 3 };

/// A rectangular target (ship, buoy) with a pose that may depend on time.
struct WorldObject {
    enum class Kind { Buoy, MooredShip, MovingShip } kind = Kind::Buoy;
    double half_length_m = 1.0;
    double half_beam_m = 1.0;
    double height_m = 3.0;
    Pose2 pose;  ///< fixed pose (buoys, moored)
    // Moving ships follow the own route in time warp: pose = route(tau0 + rate * tau) shifted laterally.
    double tau0_s = 0.0;
    double rate = 1.0;  ///< negative: travelling the route backwards
    double lateral_m = 0.0;
};

struct World {
    // Raster: one byte per cell, material in the top 2 bits, height above sea in metres in the low 6 bits.
    double origin_x = 0.0;  ///< world coordinate of the cell (0, 0) corner
    double origin_y = 0.0;
    double cell_m = 1.0;
    int width = 0;
    int height = 0;
    std::vector<std::uint8_t> cells;
    std::vector<WorldObject> objects;

    std::uint8_t cell_at(double x, double y) const {
        const double gx = (x - origin_x) / cell_m, gy = (y - origin_y) / cell_m;
        if (!(gx >= 0.0 && gy >= 0.0 && gx < width && gy < height)) return 0;
        return cells[static_cast<std::size_t>(gy) * width + static_cast<std::size_t>(gx)];
    }
    /// Pose of an object at tau seconds after the voyage start.
    Pose2 object_pose(const WorldObject& object, const Motion& motion, double tau_s) const;
};

static constexpr std::uint8_t encode_cell(Material m, double height_m) {
    const int h = height_m < 1.0 ? 1 : (height_m > 63.0 ? 63 : static_cast<int>(height_m + 0.5));
    return static_cast<std::uint8_t>((static_cast<int>(m) << 6) | h);
}
inline Material cell_material(std::uint8_t c) { return static_cast<Material>(c >> 6); }
inline int cell_height_m(std::uint8_t c) { return c & 63; }

/// Builds the world around the route so that the route stays in navigable water with land in radar range.
/// `max_range_m` is the radar range; the raster has at most `max_cells` cells (coarser cells if needed).
World build_world(const ScenarioSpec& spec, std::uint64_t seed, const Motion& motion, double max_range_m,
                  double preferred_cell_m, std::size_t max_cells);

}  // namespace lodestar::sim
