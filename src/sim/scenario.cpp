// Scenario specifications and the smooth vessel trajectory.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "sim/world.hpp"

namespace lodestar::sim {

double value_noise(std::uint64_t seed, std::uint64_t stream, double x, double y, double scale_m) {
    const double u = x / scale_m, v = y / scale_m;
    const double fu = std::floor(u), fv = std::floor(v);
    const auto iu = static_cast<std::int64_t>(fu), iv = static_cast<std::int64_t>(fv);
    double tu = u - fu, tv = v - fv;
    tu = tu * tu * (3.0 - 2.0 * tu);
    tv = tv * tv * (3.0 - 2.0 * tv);
    auto corner = [&](std::int64_t a, std::int64_t b) {
        return 2.0 * unit_of(hash_of(seed, stream, static_cast<std::uint64_t>(a), static_cast<std::uint64_t>(b))) -
               1.0;
    };
    const double c00 = corner(iu, iv), c10 = corner(iu + 1, iv), c01 = corner(iu, iv + 1),
                 c11 = corner(iu + 1, iv + 1);
    return (c00 * (1 - tu) + c10 * tu) * (1 - tv) + (c01 * (1 - tu) + c11 * tu) * tv;
}

const std::vector<ScenarioSpec>& scenario_specs() {
    static const std::vector<ScenarioSpec> specs = [] {
        std::vector<ScenarioSpec> s;
        {
            ScenarioSpec c;
            c.name = "linear-inport";
            c.description =
                "near-straight transit through an inner port between quays, breakwaters and piers, 2.5 s full "
                "revolutions, high-RCS contours (Ulsan02-like, linear and dense)";
            c.default_frames = 300;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 2.8;
            c.speed_max_m_s = 3.8;
            c.turns = 3;
            c.turn_rate_min_deg_s = 0.4;
            c.turn_rate_max_deg_s = 1.0;
            c.turn_angle_min_deg = 6;
            c.turn_angle_max_deg = 18;
            c.wander_rate_deg_s = 0.15;
            c.coast = CoastKind::Both;
            c.channel_min_m = 170;
            c.channel_max_m = 300;
            c.breakwaters = 4;
            c.piers = 7;
            c.islands = 0;
            c.rocks = 1;
            c.moving_ships = 3;
            c.clutter_db = -27;
            c.clutter_range_m = 110;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "curved-outport";
            c.description =
                "from the inner port out to the open sea along a modest curve, accelerating, low-RCS contours "
                "(Ulsan01-like)";
            c.default_frames = 220;
            c.contour_rcs = ContourRcs::Low;
            c.speed_min_m_s = 3.0;
            c.speed_max_m_s = 6.5;
            c.speed_ramp = true;
            c.turns = 3;
            c.turn_rate_min_deg_s = 1.0;
            c.turn_rate_max_deg_s = 2.2;
            c.turn_angle_min_deg = 20;
            c.turn_angle_max_deg = 45;
            c.wander_rate_deg_s = 0.2;
            c.coast = CoastKind::OutPort;
            c.channel_min_m = 200;
            c.channel_max_m = 380;
            c.clearance_m = 100;
            c.breakwaters = 3;
            c.piers = 4;
            c.islands = 2;
            c.rocks = 3;
            c.moving_ships = 3;
            c.anchored_ships = 2;
            c.clutter_db = -23;
            c.clutter_range_m = 150;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "steep-turn-harbour";
            c.description =
                "manoeuvring in a harbour basin with steep turns up to 6 deg/s (scan skew), 2.5 s full revolutions, "
                "high-RCS contours (Ulsan03-like)";
            c.default_frames = 260;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 2.2;
            c.speed_max_m_s = 3.6;
            c.turns = 5;
            c.turn_rate_min_deg_s = 4.0;
            c.turn_rate_max_deg_s = 5.75;
            c.turn_angle_min_deg = 60;
            c.turn_angle_max_deg = 140;
            c.wander_rate_deg_s = 0.2;
            c.coast = CoastKind::Both;
            c.channel_min_m = 200;
            c.channel_max_m = 340;
            c.breakwaters = 3;
            c.piers = 6;
            c.islands = 1;
            c.rocks = 1;
            c.moving_ships = 2;
            c.clutter_db = -26;
            c.clutter_range_m = 120;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "sparse-coastal";
            c.description =
                "fast coastal passage with the shore on one side, few islands and buoys, sparse returns, low-RCS "
                "contours (Pohang-d-like)";
            c.default_frames = 180;
            c.contour_rcs = ContourRcs::Low;
            c.speed_min_m_s = 5.0;
            c.speed_max_m_s = 7.0;
            c.turns = 2;
            c.turn_rate_min_deg_s = 0.8;
            c.turn_rate_max_deg_s = 1.6;
            c.turn_angle_min_deg = 15;
            c.turn_angle_max_deg = 35;
            c.wander_rate_deg_s = 0.25;
            c.coast = CoastKind::OneSide;
            c.channel_min_m = 450;
            c.channel_max_m = 850;
            c.clearance_m = 150;
            c.breakwaters = 1;
            c.piers = 1;
            c.islands = 3;
            c.rocks = 5;
            c.moving_ships = 2;
            c.anchored_ships = 2;
            c.buoy_spacing_m = 600;
            c.hilliness = 0.9;
            c.land_penetration_m = 160;
            c.clutter_db = -20;
            c.clutter_range_m = 200;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "overlap-steep-turn";
            c.description =
                "steep turns in a harbour with images published every 1.0 s from a 2.5 s revolution, so stale "
                "sectors repeat in consecutive images (Ulsan overlap), high-RCS contours";
            c.default_frames = 400;
            c.publication_period_s = 1.0;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 2.5;
            c.speed_max_m_s = 3.6;
            c.turns = 4;
            c.turn_rate_min_deg_s = 4.0;
            c.turn_rate_max_deg_s = 5.75;
            c.turn_angle_min_deg = 60;
            c.turn_angle_max_deg = 120;
            c.wander_rate_deg_s = 0.2;
            c.coast = CoastKind::Both;
            c.channel_min_m = 200;
            c.channel_max_m = 340;
            c.breakwaters = 3;
            c.piers = 6;
            c.islands = 1;
            c.rocks = 1;
            c.moving_ships = 2;
            c.clutter_db = -26;
            c.clutter_range_m = 120;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "spin-in-place";
            c.description =
                "test scenario: the vessel turns on the spot at 4 deg/s in a harbour basin (pure rotation)";
            c.default_frames = 24;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 0.0;
            c.speed_max_m_s = 0.0;
            c.turns = 0;
            c.wander_rate_deg_s = 0.0;
            c.spin_rate_deg_s = 4.0;
            c.coast = CoastKind::Both;
            c.channel_min_m = 250;
            c.channel_max_m = 450;
            c.breakwaters = 3;
            c.piers = 4;
            c.islands = 1;
            c.rocks = 2;
            c.moving_ships = 0;
            c.clutter_db = -27;
            c.clutter_range_m = 110;
            s.push_back(c);
        }
        // ---- Voyages that come back, and one that aliases (loop closure, docs/loop-closure.md) ----
        {
            ScenarioSpec c;
            c.name = "circuit-laps";
            c.description =
                "a rounded-square circuit at 4 m/s (four 160 m straights, 90 deg turns at 4 deg/s) around a harbour "
                "island, driven three times: every place is revisited a lap later; high-RCS contours";
            c.default_frames = 410;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 3.8;
            c.speed_max_m_s = 4.2;
            c.program = {{40.0, 90.0, 4.0}, {40.0, 90.0, 4.0}, {40.0, 90.0, 4.0}, {40.0, 90.0, 4.0}};
            c.program_repeats = 3;
            c.wander_rate_deg_s = 0.05;
            c.coast = CoastKind::Both;
            c.channel_min_m = 180;
            c.channel_max_m = 300;
            c.breakwaters = 3;
            c.piers = 5;
            c.islands = 0;
            c.rocks = 2;
            c.moving_ships = 2;
            c.clutter_db = -26;
            c.clutter_range_m = 120;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "ferry-there-and-back";
            c.description =
                "a ferry route along a channel with two bends, a tight U-turn at the far quay and the same route "
                "back (~160 m to the side, the opposite heading); high-RCS contours";
            c.default_frames = 280;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 3.6;
            c.speed_max_m_s = 4.2;
            c.program = {{120.0, 20.0, 1.0}, {80.0, -20.0, 1.0}, {40.0, 180.0, 5.75},
                         {40.0, 20.0, 1.0},  {80.0, -20.0, 1.0}, {120.0, 0.0, 1.0}};
            c.wander_rate_deg_s = 0.03;
            c.coast = CoastKind::Both;
            c.channel_min_m = 260;
            c.channel_max_m = 380;
            c.breakwaters = 3;
            c.piers = 6;
            c.islands = 0;
            c.rocks = 2;
            c.moving_ships = 2;
            c.clutter_db = -26;
            c.clutter_range_m = 120;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "survey-lawnmower";
            c.description =
                "a survey lawn-mower pattern off a coast: four 385 m legs ~130 m apart joined by 180 deg turns, "
                "each leg beside the previous one; high-RCS contours";
            c.default_frames = 284;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 3.3;
            c.speed_max_m_s = 3.7;
            c.program = {{110.0, 180.0, 4.0}, {110.0, -180.0, 4.0}, {110.0, 180.0, 4.0}, {110.0, 0.0, 4.0}};
            c.wander_rate_deg_s = 0.03;
            c.coast = CoastKind::Both;
            c.channel_min_m = 250;
            c.channel_max_m = 400;
            c.breakwaters = 1;
            c.piers = 2;
            c.islands = 1;
            c.rocks = 4;
            c.moving_ships = 1;
            c.anchored_ships = 2;
            c.hilliness = 0.8;
            c.clutter_db = -24;
            c.clutter_range_m = 150;
            s.push_back(c);
        }
        {
            ScenarioSpec c;
            c.name = "aliasing-marina";
            c.description =
                "perceptual aliasing, never revisiting: a straight, uniform channel lined on both banks by identical "
                "piers every 150 m (no moored ships, buoys or islands); high-RCS contours";
            c.default_frames = 300;
            c.contour_rcs = ContourRcs::High;
            c.speed_min_m_s = 3.6;
            c.speed_max_m_s = 4.0;
            c.turns = 0;
            c.wander_rate_deg_s = 0.02;
            c.coast = CoastKind::Both;
            c.channel_min_m = 280;
            c.channel_max_m = 280;
            c.coast_roughness = 0.08;
            c.pier_spacing_m = 150.0;
            c.breakwaters = 0;
            c.islands = 0;
            c.rocks = 0;
            c.moving_ships = 0;
            c.anchored_ships = 0;
            c.buoy_spacing_m = 0.0;
            c.hilliness = 0.0;
            c.clutter_db = -27;
            c.clutter_range_m = 110;
            s.push_back(c);
        }
        return s;
    }();
    return specs;
}

const ScenarioSpec& scenario_spec(const std::string& name) {
    for (const auto& s : scenario_specs())
        if (s.name == name) return s;
    std::string known;
    for (const auto& s : scenario_specs()) known += (known.empty() ? "" : ", ") + s.name;
    throw std::invalid_argument("unknown scenario '" + name + "' (known: " + known + ")");
}

namespace {

constexpr double kPi = std::numbers::pi;

struct Turn {
    double start_s, duration_s, peak_rad_s;
};

double raised_cosine(double t, double duration) {
    if (t <= 0.0 || t >= duration) return 0.0;
    return 0.5 * (1.0 - std::cos(2.0 * kPi * t / duration));
}

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

}  // namespace

Motion::Motion(const ScenarioSpec& spec, std::uint64_t seed, double duration_s) {
    Rng rng(seed, 101);
    // Turn events: raised-cosine yaw-rate bumps (C1 yaw rate), angle = peak * duration / 2.
    std::vector<Turn> turns;
    if (!spec.program.empty()) {
        double t = 0.0;
        for (int r = 0; r < spec.program_repeats; ++r)
            for (const RouteLeg& leg : spec.program) {
                t += leg.straight_s;
                if (leg.turn_deg == 0.0) continue;
                const double peak = deg_to_rad(leg.turn_rate_deg_s);
                const double duration = 2.0 * deg_to_rad(std::abs(leg.turn_deg)) / peak;
                turns.push_back({t, duration, leg.turn_deg > 0 ? peak : -peak});
                t += duration;
            }
    } else if (spec.turns > 0) {
        std::vector<Turn> raw;
        double total = 0.0;
        for (int k = 0; k < spec.turns; ++k) {
            const double peak = deg_to_rad(rng.uniform(spec.turn_rate_min_deg_s, spec.turn_rate_max_deg_s));
            const double angle = deg_to_rad(rng.uniform(spec.turn_angle_min_deg, spec.turn_angle_max_deg));
            raw.push_back({0.0, 2.0 * angle / peak, peak * rng.sign()});
            total += raw.back().duration_s;
        }
        // Scale turn lengths down if they do not fit with gaps; then spread them over the voyage.
        const double usable = 0.8 * duration_s;
        if (total > usable) {
            const double factor = usable / total;
            for (auto& t : raw) t.duration_s *= factor;
            total = usable;
        }
        const double gap = (duration_s - total) / (spec.turns + 1);
        double t = gap * rng.uniform(0.5, 1.0);
        for (auto& turn : raw) {
            turn.start_s = t;
            turns.push_back(turn);
            t += turn.duration_s + gap * rng.uniform(0.6, 1.4);
        }
    }
    const double wander = deg_to_rad(spec.wander_rate_deg_s);
    const double wander_period1 = rng.uniform(70, 130), wander_period2 = rng.uniform(30, 55);
    const double wander_phase1 = rng.uniform(0, 2 * kPi), wander_phase2 = rng.uniform(0, 2 * kPi);
    const double speed_period = rng.uniform(150, 260), speed_phase = rng.uniform(0, 2 * kPi);
    const double spin = deg_to_rad(spec.spin_rate_deg_s);

    auto yaw_rate = [&](double t) {
        if (spin != 0.0) return spin;
        double w = wander * (0.65 * std::sin(2 * kPi * t / wander_period1 + wander_phase1) +
                             0.35 * std::sin(2 * kPi * t / wander_period2 + wander_phase2));
        for (const auto& turn : turns) w += turn.peak_rad_s * raised_cosine(t - turn.start_s, turn.duration_s);
        return w;
    };
    auto speed = [&](double t) {
        const double lo = spec.speed_min_m_s, hi = spec.speed_max_m_s;
        if (spec.speed_ramp) return lo + (hi - lo) * smoothstep(t / (0.6 * duration_s));
        return 0.5 * (lo + hi) + 0.5 * (hi - lo) * std::sin(2 * kPi * t / speed_period + speed_phase);
    };

    // Start somewhere in the world, not at the origin.
    double x = rng.uniform(-400, 400), y = rng.uniform(-400, 400), yaw = rng.uniform(-kPi, kPi);
    const auto n = static_cast<std::size_t>(std::ceil(std::max(duration_s, 1.0) / dt_)) + 1;
    samples_.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double t = i * dt_;
        const double v = speed(t), w = yaw_rate(t);
        samples_.push_back({x, y, yaw, v * std::cos(yaw), v * std::sin(yaw), w});
        // Midpoint integration of the unicycle model.
        const double w_mid = yaw_rate(t + 0.5 * dt_), v_mid = speed(t + 0.5 * dt_);
        const double yaw_mid = yaw + 0.5 * dt_ * w;
        x += dt_ * v_mid * std::cos(yaw_mid);
        y += dt_ * v_mid * std::sin(yaw_mid);
        yaw += dt_ * w_mid;
    }
}

Pose2 Motion::pose(double tau_s) const {
    const double u = tau_s / dt_;
    if (u <= 0.0) {
        const auto& s = samples_.front();
        return {s.x + s.vx * tau_s, s.y + s.vy * tau_s, wrap_angle(s.yaw + s.yaw_rate * tau_s)};
    }
    const std::size_t last = samples_.size() - 1;
    if (u >= static_cast<double>(last)) {
        const auto& s = samples_.back();
        const double dt = tau_s - last * dt_;
        return {s.x + s.vx * dt, s.y + s.vy * dt, wrap_angle(s.yaw + s.yaw_rate * dt)};
    }
    const auto i = static_cast<std::size_t>(u);
    const double f = u - i;
    const Sample& a = samples_[i];
    const Sample& b = samples_[i + 1];
    // Cubic Hermite interpolation with the sampled velocities: C1 positions between samples.
    const double h00 = (1 + 2 * f) * (1 - f) * (1 - f), h10 = f * (1 - f) * (1 - f), h01 = f * f * (3 - 2 * f),
                 h11 = f * f * (f - 1);
    const double x = h00 * a.x + h10 * dt_ * a.vx + h01 * b.x + h11 * dt_ * b.vx;
    const double y = h00 * a.y + h10 * dt_ * a.vy + h01 * b.y + h11 * dt_ * b.vy;
    const double yaw = h00 * a.yaw + h10 * dt_ * a.yaw_rate + h01 * b.yaw + h11 * dt_ * b.yaw_rate;
    return {x, y, wrap_angle(yaw)};
}

std::vector<Pose2> Motion::route(double spacing_s) const {
    std::vector<Pose2> r;
    const double d = duration_s();
    for (double t = 0.0; t <= d + 1e-9; t += spacing_s) r.push_back(pose(t));
    return r;
}

Pose2 World::object_pose(const WorldObject& object, const Motion& motion, double tau_s) const {
    if (object.kind != WorldObject::Kind::MovingShip) return object.pose;
    const double tau = object.tau0_s + object.rate * tau_s;
    Pose2 p = motion.pose(tau);
    // Lateral offset to the right of the own route's direction of travel (left if lateral < 0).
    const double nx = std::sin(p.yaw), ny = -std::cos(p.yaw);
    p.x += object.lateral_m * nx;
    p.y += object.lateral_m * ny;
    if (object.rate < 0) p.yaw = wrap_angle(p.yaw + std::numbers::pi);
    return p;
}

}  // namespace lodestar::sim
