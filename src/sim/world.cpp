// Procedural world: fractal coastlines shaped around the route, islands, rocks, breakwaters, piers, buoys, ships.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "sim/world.hpp"

namespace lodestar::sim {

namespace {

constexpr double kPi = std::numbers::pi;

// Noise streams.
enum Stream : std::uint64_t {
    kCoastOctave = 1000,  // + octave
    kChannelWidth = 20,
    kIslandShape = 21,
    kShoreHeight = 22,
    kHills = 23,
    kSlope = 24,
    kCellJitter = 25,
    kFineOctave = 1100,  // + octave
    kLayout = 30,
};

/// Fractal (fBm) displacement of the coastline in metres, octaves from 1024 m down to `finest_m`.
/// Amplitude of the coastline octave of period `scale_m`: ~ scale^0.75, a fractal dimension of about 1.25.
double octave_amplitude(double scale_m) { return 130.0 * std::pow(scale_m / 1024.0, 0.75); }

double coast_noise(std::uint64_t seed, double x, double y, const std::vector<double>& scales,
                   const std::vector<double>& amplitudes) {
    double sum = 0.0;
    for (std::size_t k = 0; k < scales.size(); ++k)
        sum += amplitudes[k] * value_noise(seed, kCoastOctave + k, x, y, scales[k]);
    return sum;
}

struct CoarseGrid {
    double origin_x = 0, origin_y = 0, cell = 8.0;
    int width = 0, height = 0;
    std::vector<float> land;      // signed land field, metres (> 0 land)
    std::vector<float> height_m;  // terrain height where land
    std::vector<float> route_distance;

    double x_of(int i) const { return origin_x + (i + 0.5) * cell; }
    double y_of(int j) const { return origin_y + (j + 0.5) * cell; }
    // Bilinear sample of a field at a world point (clamped to the grid).
    double sample(const std::vector<float>& field, double x, double y) const {
        double u = (x - origin_x) / cell - 0.5, v = (y - origin_y) / cell - 0.5;
        u = std::clamp(u, 0.0, width - 1.0001);
        v = std::clamp(v, 0.0, height - 1.0001);
        const int i = static_cast<int>(u), j = static_cast<int>(v);
        const double fu = u - i, fv = v - j;
        const std::size_t k = static_cast<std::size_t>(j) * width + i;
        return (field[k] * (1 - fu) + field[k + 1] * fu) * (1 - fv) +
               (field[k + width] * (1 - fu) + field[k + width + 1] * fu) * fv;
    }
};

struct Island {
    double x, y, radius;
};

}  // namespace

World build_world(const ScenarioSpec& spec, std::uint64_t seed, const Motion& motion, double max_range_m,
                  double preferred_cell_m, std::size_t max_cells) {
    Rng rng(seed, kLayout);
    const std::vector<Pose2> route = motion.route(1.0);
    std::vector<double> arc(route.size(), 0.0);
    for (std::size_t k = 1; k < route.size(); ++k)
        arc[k] = arc[k - 1] + std::hypot(route[k].x - route[k - 1].x, route[k].y - route[k - 1].y);

    // Extent: the route's bounding box plus the radar range.
    double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300;
    for (const auto& p : route) {
        min_x = std::min(min_x, p.x), max_x = std::max(max_x, p.x);
        min_y = std::min(min_y, p.y), max_y = std::max(max_y, p.y);
    }
    const double margin = max_range_m + 100.0;
    min_x -= margin, min_y -= margin, max_x += margin, max_y += margin;

    World world;
    world.cell_m = preferred_cell_m;
    {
        const double cells = (max_x - min_x) * (max_y - min_y) / (preferred_cell_m * preferred_cell_m);
        if (cells > static_cast<double>(max_cells)) world.cell_m *= std::sqrt(cells / static_cast<double>(max_cells));
    }
    world.origin_x = min_x;
    world.origin_y = min_y;
    world.width = static_cast<int>(std::ceil((max_x - min_x) / world.cell_m));
    world.height = static_cast<int>(std::ceil((max_y - min_y) / world.cell_m));

    // ---- Coarse fields: nearest route point by a labelled distance transform ----
    CoarseGrid g;
    g.cell = std::max(8.0, 4.0 * world.cell_m);
    g.origin_x = min_x;
    g.origin_y = min_y;
    g.width = static_cast<int>(std::ceil((max_x - min_x) / g.cell)) + 1;
    g.height = static_cast<int>(std::ceil((max_y - min_y) / g.cell)) + 1;
    const std::size_t coarse_n = static_cast<std::size_t>(g.width) * g.height;
    cv::Mat mask(g.height, g.width, CV_8UC1, cv::Scalar(255));
    cv::Mat route_index(g.height, g.width, CV_32SC1, cv::Scalar(-1));
    for (std::size_t k = 0; k < route.size(); ++k) {
        const int i = std::clamp(static_cast<int>((route[k].x - g.origin_x) / g.cell), 0, g.width - 1);
        const int j = std::clamp(static_cast<int>((route[k].y - g.origin_y) / g.cell), 0, g.height - 1);
        mask.at<std::uint8_t>(j, i) = 0;
        if (route_index.at<int>(j, i) < 0) route_index.at<int>(j, i) = static_cast<int>(k);
    }
    cv::Mat dist, labels;
    cv::distanceTransform(mask, dist, labels, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
    std::vector<int> label_route;  // label -> route index
    for (int j = 0; j < g.height; ++j)
        for (int i = 0; i < g.width; ++i)
            if (mask.at<std::uint8_t>(j, i) == 0) {
                const int label = labels.at<int>(j, i);
                if (label >= static_cast<int>(label_route.size())) label_route.resize(label + 1, -1);
                label_route[label] = route_index.at<int>(j, i);
            }

    const double total_arc = arc.back();
    const int open_side = static_cast<int>(rng.sign());  // OneSide: the land side; OutPort: the side that opens
    const double open_from_m = rng.uniform(0.25, 0.4) * total_arc;
    std::vector<int> nearest(coarse_n, 0);
    g.route_distance.assign(coarse_n, 0.0f);
    g.land.assign(coarse_n, 0.0f);
    g.height_m.assign(coarse_n, 0.0f);
    std::vector<double> coarse_scales, coarse_amps;
    for (double scale = 1024.0; scale >= 2.0 * g.cell - 1e-9; scale *= 0.5) {
        coarse_scales.push_back(scale);
        coarse_amps.push_back(spec.coast_roughness * octave_amplitude(scale));
    }
    for (int j = 0; j < g.height; ++j) {
        for (int i = 0; i < g.width; ++i) {
            const std::size_t c = static_cast<std::size_t>(j) * g.width + i;
            const int label = labels.at<int>(j, i);
            int k = (label >= 0 && label < static_cast<int>(label_route.size())) ? label_route[label] : 0;
            if (k < 0) k = 0;
            nearest[c] = k;
            const double x = g.x_of(i), y = g.y_of(j);
            const double dx = x - route[k].x, dy = y - route[k].y;
            const double d = std::hypot(dx, dy);
            const double hx = std::cos(route[k].yaw), hy = std::sin(route[k].yaw);
            const double lateral = hx * dy - hy * dx;  // > 0: to port of the route
            const double along = hx * dx + hy * dy;
            g.route_distance[c] = static_cast<float>(d);
            const double s = arc[k];
            const double width =
                spec.channel_min_m + (spec.channel_max_m - spec.channel_min_m) *
                                         (0.5 + 0.5 * value_noise(seed, kChannelWidth, s, 0.0, 700.0));
            const double noise = coast_noise(seed, x, y, coarse_scales, coarse_amps);
            double f = 0.0;
            switch (spec.coast) {
                case CoastKind::Both:
                    f = d - width + noise;
                    break;
                case CoastKind::OneSide:
                    f = open_side * lateral - width + noise;
                    break;
                case CoastKind::OutPort: {
                    const bool opening = (lateral > 0) == (open_side > 0);
                    double w = width;
                    if (opening) w += 1.8 * std::max(0.0, s - open_from_m);
                    // The route leaves port: open sea ahead of its end.
                    const double ahead = (static_cast<std::size_t>(k) + 1 == route.size()) ? std::max(0.0, along) : 0;
                    // ... and the inner port is closed behind its start.
                    const double behind = k == 0 ? std::max(0.0, -along) : 0.0;
                    f = std::abs(lateral) - w + noise - 1.5 * ahead + 1.2 * behind;
                    break;
                }
            }
            g.land[c] = static_cast<float>(f);
        }
    }

    // ---- Islands and rocks in open water, away from the route ----
    std::vector<Island> islands;
    auto place_islands = [&](int count, double r_lo, double r_hi) {
        for (int n = 0, tries = 0; n < count && tries < 200; ++tries) {
            const std::size_t k = static_cast<std::size_t>(rng.uniform() * route.size()) % route.size();
            const double radius = rng.uniform(r_lo, r_hi);
            const double off = rng.uniform(spec.clearance_m + radius + 40.0, std::min(0.8 * max_range_m, 1000.0));
            const double ang = route[k].yaw + rng.sign() * kPi / 2 + rng.uniform(-0.6, 0.6);
            const double x = route[k].x + off * std::cos(ang), y = route[k].y + off * std::sin(ang);
            if (g.sample(g.route_distance, x, y) < spec.clearance_m + radius + 30.0) continue;
            if (g.sample(g.land, x, y) > -radius - 20.0) continue;
            islands.push_back({x, y, radius});
            ++n;
        }
    };
    place_islands(spec.islands, 60.0, 160.0);
    place_islands(spec.rocks, 8.0, 22.0);

    for (int j = 0; j < g.height; ++j) {
        for (int i = 0; i < g.width; ++i) {
            const std::size_t c = static_cast<std::size_t>(j) * g.width + i;
            const double x = g.x_of(i), y = g.y_of(j);
            double f = g.land[c];
            for (const auto& isl : islands) {
                const double r = std::hypot(x - isl.x, y - isl.y);
                if (r > 2.5 * isl.radius + 60) continue;
                const double shape = 0.35 * isl.radius * value_noise(seed, kIslandShape, x, y, 0.7 * isl.radius + 8) +
                                     0.15 * isl.radius * value_noise(seed, kIslandShape + 1, x, y, 0.3 * isl.radius + 4);
                f = std::max(f, isl.radius - r + shape);
            }
            // The route stays in navigable water.
            f = std::min(f, static_cast<double>(g.route_distance[c]) - spec.clearance_m);
            g.land[c] = static_cast<float>(f);
            // Terrain: low shore, rising inland, with hills.
            const double shore = 2.0 + 3.0 * (1.0 + value_noise(seed, kShoreHeight, x, y, 220.0));
            const double slope = 0.05 + 0.04 * (1.0 + value_noise(seed, kSlope, x, y, 500.0));
            const double inland = std::max(0.0, f);
            const double hills = spec.hilliness * 45.0 * std::max(0.0, value_noise(seed, kHills, x, y, 380.0)) *
                                 std::min(1.0, inland / 120.0);
            g.height_m[c] = static_cast<float>(shore + slope * std::min(inland, 400.0) + hills);
        }
    }

    // ---- Fine raster ----
    world.cells.assign(static_cast<std::size_t>(world.width) * world.height, 0);
    const double fine_finest = std::max(2.0 * world.cell_m, 3.0);
    std::vector<double> fine_scales, fine_amps;
    for (double scale = g.cell; scale >= fine_finest - 1e-9; scale *= 0.5) {
        fine_scales.push_back(scale);
        fine_amps.push_back(spec.coast_roughness * octave_amplitude(scale));
    }
    for (int iy = 0; iy < world.height; ++iy) {
        const double y = world.origin_y + (iy + 0.5) * world.cell_m;
        std::uint8_t* row = world.cells.data() + static_cast<std::size_t>(iy) * world.width;
        const int gj = std::clamp(static_cast<int>((y - g.origin_y) / g.cell), 0, g.height - 1);
        const float* coarse_row = g.land.data() + static_cast<std::size_t>(gj) * g.width;
        for (int ix = 0; ix < world.width; ++ix) {
            const double x = world.origin_x + (ix + 0.5) * world.cell_m;
            // Deep water far from any coast (the field's gradient is below 3 per metre): skip quickly.
            const int gi = std::min(static_cast<int>((x - g.origin_x) / g.cell), g.width - 1);
            if (coarse_row[gi] < -40.0f) continue;
            double f = g.sample(g.land, x, y);
            if (f < -16.0) continue;
            if (f < 16.0) {
                // Sub-coarse fractal detail of the coastline.
                for (std::size_t k = 0; k < fine_scales.size(); ++k)
                    f += fine_amps[k] * value_noise(seed, kFineOctave + k, x, y, fine_scales[k]);
            }
            if (f <= 0.0) continue;
            const double jitter =
                3.0 * (unit_of(hash_of(seed, kCellJitter, static_cast<std::uint64_t>(ix), static_cast<std::uint64_t>(iy))) - 0.5);
            row[ix] = encode_cell(Material::Land, g.sample(g.height_m, x, y) + jitter);
        }
    }

    cv::Mat raster(world.height, world.width, CV_8UC1, world.cells.data());
    auto to_cell = [&](double x, double y) {
        return cv::Point(static_cast<int>(std::lround((x - world.origin_x) / world.cell_m - 0.5)),
                         static_cast<int>(std::lround((y - world.origin_y) / world.cell_m - 0.5)));
    };
    auto fill_rect = [&](double cx, double cy, double yaw, double half_len, double half_width, std::uint8_t code) {
        const double c = std::cos(yaw), s = std::sin(yaw);
        cv::Point pts[4];
        const double corners[4][2] = {{half_len, half_width}, {-half_len, half_width}, {-half_len, -half_width},
                                      {half_len, -half_width}};
        for (int q = 0; q < 4; ++q)
            pts[q] = to_cell(cx + c * corners[q][0] - s * corners[q][1], cy + s * corners[q][0] + c * corners[q][1]);
        cv::fillConvexPoly(raster, pts, 4, cv::Scalar(code));
    };
    auto is_water = [&](double x, double y) { return world.cell_at(x, y) == 0; };
    auto footprint_in_water = [&](double cx, double cy, double yaw, double half_len, double half_width) {
        const double c = std::cos(yaw), s = std::sin(yaw);
        for (double a = -1.0; a <= 1.0; a += 0.25)
            for (double b = -1.0; b <= 1.0; b += 0.5) {
                const double u = a * (half_len + 2), v = b * (half_width + 2);
                if (!is_water(cx + c * u - s * v, cy + s * u + c * v)) return false;
            }
        return true;
    };
    // Shore along the route's normal: distance from route point k to the first land, or < 0 if none in reach.
    auto shore_distance = [&](std::size_t k, double side) {
        const double nx = -std::sin(route[k].yaw) * side, ny = std::cos(route[k].yaw) * side;
        for (double r = spec.clearance_m * 0.5; r < 1100.0; r += 4.0)
            if (g.sample(g.land, route[k].x + r * nx, route[k].y + r * ny) > 0.0) return r;
        return -1.0;
    };

    // ---- Breakwaters: long oblique moles from the shore toward the channel, with a round head ----
    for (int n = 0, tries = 0; n < spec.breakwaters && tries < 60; ++tries) {
        const std::size_t k = static_cast<std::size_t>(rng.uniform() * route.size()) % route.size();
        const double side = rng.sign();
        const double shore = shore_distance(k, side);
        if (shore < spec.clearance_m + 60.0) continue;
        const double nx = -std::sin(route[k].yaw) * side, ny = std::cos(route[k].yaw) * side;
        const double sx = route[k].x + (shore + 30.0) * nx, sy = route[k].y + (shore + 30.0) * ny;
        const double dir = std::atan2(-ny, -nx) + rng.sign() * deg_to_rad(rng.uniform(35, 65));
        const double half_w = rng.uniform(5.0, 8.0);
        double length = 0.0;
        bool wet = false;
        for (double l = 0.0; l < 480.0; l += 5.0) {
            const double x = sx + l * std::cos(dir), y = sy + l * std::sin(dir);
            if (g.sample(g.route_distance, x, y) < spec.clearance_m + half_w + 12.0) break;
            const bool water = g.sample(g.land, x, y) < 0.0;
            if (wet && !water) break;
            wet = wet || water;
            length = l;
        }
        if (!wet || length < 90.0) continue;
        const double cx = sx + 0.5 * length * std::cos(dir), cy = sy + 0.5 * length * std::sin(dir);
        const std::uint8_t code = encode_cell(Material::Concrete, rng.uniform(5.0, 8.0));
        fill_rect(cx, cy, dir, 0.5 * length, half_w, code);
        cv::circle(raster, to_cell(sx + length * std::cos(dir), sy + length * std::sin(dir)),
                   static_cast<int>(std::lround(1.6 * half_w / world.cell_m)), cv::Scalar(code), cv::FILLED);
        ++n;
    }

    // ---- Piers with moored ships alongside ----
    auto add_ship = [&](WorldObject::Kind kind, double cx, double cy, double yaw, double half_len) {
        WorldObject ship;
        ship.kind = kind;
        ship.half_length_m = half_len;
        ship.half_beam_m = std::max(2.5, half_len / 6.0);
        ship.height_m = std::clamp(half_len * 0.35, 5.0, 30.0);
        ship.pose = {cx, cy, wrap_angle(yaw)};
        world.objects.push_back(ship);
    };
    // Identical piers at a fixed spacing on both banks (perceptual aliasing).
    if (spec.pier_spacing_m > 0.0) {
        std::size_t k = 0;
        for (double s = 0.5 * spec.pier_spacing_m; s < total_arc; s += spec.pier_spacing_m) {
            while (k + 1 < route.size() && arc[k] < s) ++k;
            for (double side : {-1.0, 1.0}) {
                const double shore = shore_distance(k, side);
                const double water_len = shore - spec.clearance_m - 20.0;
                if (water_len < 40.0) continue;
                const double nx = -std::sin(route[k].yaw) * side, ny = std::cos(route[k].yaw) * side;
                const double dir = std::atan2(-ny, -nx);
                const double base_x = route[k].x + (shore + 20.0) * nx, base_y = route[k].y + (shore + 20.0) * ny;
                const double total = water_len + 20.0;
                fill_rect(base_x + 0.5 * total * std::cos(dir), base_y + 0.5 * total * std::sin(dir), dir, 0.5 * total,
                          5.0, encode_cell(Material::Concrete, 4.0));
            }
        }
    }
    for (int n = 0, tries = 0; spec.pier_spacing_m <= 0.0 && n < spec.piers && tries < 80; ++tries) {
        const std::size_t k = static_cast<std::size_t>(rng.uniform() * route.size()) % route.size();
        const double side = rng.sign();
        const double shore = shore_distance(k, side);
        if (shore < spec.clearance_m + 70.0) continue;
        const double nx = -std::sin(route[k].yaw) * side, ny = std::cos(route[k].yaw) * side;
        const double dir = std::atan2(-ny, -nx) + deg_to_rad(rng.uniform(-12, 12));
        const double water_len = std::min(rng.uniform(50, 170), shore - spec.clearance_m - 40.0);
        if (water_len < 40.0) continue;
        const double half_w = rng.uniform(4.0, 7.0);
        const double base_x = route[k].x + (shore + 20.0) * nx, base_y = route[k].y + (shore + 20.0) * ny;
        const double total = water_len + 20.0;
        const double cx = base_x + 0.5 * total * std::cos(dir), cy = base_y + 0.5 * total * std::sin(dir);
        // Reject piers that would cross the channel near another part of the route.
        const double tip_x = base_x + total * std::cos(dir), tip_y = base_y + total * std::sin(dir);
        if (g.sample(g.route_distance, tip_x, tip_y) < spec.clearance_m + 30.0) continue;
        fill_rect(cx, cy, dir, 0.5 * total, half_w, encode_cell(Material::Concrete, rng.uniform(3.0, 4.5)));
        ++n;
        // Ships on one or both sides of the pier, in the water part.
        for (double ship_side : {-1.0, 1.0}) {
            if (rng.uniform() < 0.35) continue;
            const double half_len = std::min(rng.uniform(12, 45), 0.45 * water_len);
            const double half_beam = std::max(2.5, half_len / 6.0);
            const double along = 20.0 + water_len - half_len - rng.uniform(2, 10);
            const double off = ship_side * (half_w + half_beam + 1.5);
            const double px = base_x + along * std::cos(dir) - off * std::sin(dir);
            const double py = base_y + along * std::sin(dir) + off * std::cos(dir);
            if (!footprint_in_water(px, py, dir, half_len, half_beam)) continue;
            add_ship(WorldObject::Kind::MooredShip, px, py, dir, half_len);
        }
    }

    // ---- Anchored ships in open water ----
    for (int n = 0, tries = 0; n < spec.anchored_ships && tries < 100; ++tries) {
        const std::size_t k = static_cast<std::size_t>(rng.uniform() * route.size()) % route.size();
        const double ang = route[k].yaw + rng.sign() * kPi / 2 + rng.uniform(-0.8, 0.8);
        const double off = rng.uniform(spec.clearance_m + 60, 0.8 * max_range_m);
        const double x = route[k].x + off * std::cos(ang), y = route[k].y + off * std::sin(ang);
        const double half_len = rng.uniform(30, 90);
        const double yaw = rng.uniform(-kPi, kPi);
        if (g.sample(g.route_distance, x, y) < spec.clearance_m + half_len) continue;
        if (!footprint_in_water(x, y, yaw, half_len + 20, half_len / 6 + 20)) continue;
        add_ship(WorldObject::Kind::MooredShip, x, y, yaw, half_len);
        ++n;
    }

    // ---- Channel buoys on both sides of the route ----
    std::vector<Eigen::Vector2d> buoys;
    if (spec.buoy_spacing_m > 0 && total_arc > 1.0) {
        std::size_t k = 0;
        for (double s = rng.uniform(30, spec.buoy_spacing_m); s < total_arc; s += spec.buoy_spacing_m) {
            while (k + 1 < route.size() && arc[k] < s) ++k;
            for (double side : {-1.0, 1.0}) {
                const double off = side * spec.clearance_m * rng.uniform(0.7, 0.9);
                const double x = route[k].x - off * std::sin(route[k].yaw);
                const double y = route[k].y + off * std::cos(route[k].yaw);
                if (g.sample(g.route_distance, x, y) < 0.55 * spec.clearance_m) continue;
                if (!footprint_in_water(x, y, 0.0, 6.0, 6.0)) continue;
                bool crowded = false;
                for (const auto& b : buoys) crowded = crowded || (b - Eigen::Vector2d(x, y)).norm() < 40.0;
                if (crowded) continue;
                buoys.emplace_back(x, y);
                WorldObject buoy;
                buoy.kind = WorldObject::Kind::Buoy;
                buoy.half_length_m = buoy.half_beam_m = 1.2;
                buoy.height_m = 3.5;
                buoy.pose = {x, y, 0.0};
                world.objects.push_back(buoy);
            }
        }
    }
    if (spec.spin_rate_deg_s != 0.0) {
        // A ring of buoys around the turning point, so the pure-rotation scenario has point targets too.
        for (int q = 0; q < 6; ++q) {
            const double ang = 2 * kPi * q / 6 + rng.uniform(-0.3, 0.3);
            const double off = spec.clearance_m * rng.uniform(0.6, 0.9);
            WorldObject buoy;
            buoy.kind = WorldObject::Kind::Buoy;
            buoy.half_length_m = buoy.half_beam_m = 1.2;
            buoy.height_m = 3.5;
            buoy.pose = {route[0].x + off * std::cos(ang), route[0].y + off * std::sin(ang), 0.0};
            world.objects.push_back(buoy);
        }
    }

    // ---- Moving ships: travel the own route in time warp with a lateral offset (they stay in the channel) ----
    const double duration = motion.duration_s();
    for (int n = 0; n < spec.moving_ships && duration > 10.0; ++n) {
        WorldObject ship;
        ship.kind = WorldObject::Kind::MovingShip;
        ship.half_length_m = rng.uniform(10, 45);
        ship.half_beam_m = std::max(2.5, ship.half_length_m / 5.5);
        ship.height_m = std::clamp(ship.half_length_m * 0.4, 5.0, 20.0);
        if (n % 2 == 0) {
            // Meeting ship, passing starboard to starboard of our route's right side (port-to-port passing).
            ship.rate = -rng.uniform(0.7, 1.3);
            const double meet = rng.uniform(0.15, 0.85) * duration;
            ship.tau0_s = meet * (1.0 - ship.rate);
            ship.lateral_m = rng.uniform(0.4, 0.6) * spec.clearance_m;
        } else {
            // A slower ship ahead that we overtake.
            ship.rate = rng.uniform(0.5, 0.8);
            ship.tau0_s = rng.uniform(40, 160);
            ship.lateral_m = -rng.uniform(0.35, 0.55) * spec.clearance_m;
        }
        world.objects.push_back(ship);
    }
    return world;
}

}  // namespace lodestar::sim
