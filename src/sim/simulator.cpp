// The simulator: spoke acquisition, ray marching in polar space with radar shadow, beam and range smear,
// sea clutter, speckle, interference, missing spokes, 4-bit quantisation, scan conversion.
#include "sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "sim/world.hpp"

namespace lodestar::sim {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kSpokes = 2048;
constexpr double kAntennaHeightM = 12.0;
constexpr double kBlindRangeM = 25.0;
constexpr double kBeamWidthDeg = 1.75;  // two-way -3 dB beam width
constexpr double kBeamPenalty = 0.8;    // log-amplitude loss at one beam width off boresight
constexpr int kBeamHalfWindow = 9;      // narrow rays combined on each side
constexpr float kDetection = 0.3f;      // log-amplitude below which nothing is displayed
constexpr double kDynamicRangeDb = 40.0;  // log-amplitude 0..1 spans this many dB
constexpr std::size_t kMaxWorldCells = 40u << 20;

enum NoiseStream : std::uint64_t {
    kMissing = 200,
    kBurst = 201,
    kBurstLength = 202,
    kClutter = 203,
    kClutterTexture = 204,
    kSpeckle = 205,
    kInterference = 206,
    kTexture = 207,
    kFaceLevel = 208,
    kEpoch = 209,
    kWind = 210,
};

}  // namespace

struct SimulatorImpl {
    ScenarioOptions options;
    const ScenarioSpec& spec;
    int frames;
    double spoke_period_s;
    std::int64_t publication_spokes;
    double epoch_s;  // UNIX time of acquisition 0
    PolarGeometry base_geometry;  // at options.resolution_m (frame 0 unless a range step starts there)
    int center_x, center_y;  // radar pixel when options.center_px is set
    int converter_size;      // side of the scan converter's image: the output image, or larger and cropped
    std::vector<double> resolutions;        // distinct ranges of the voyage (metres per sample)
    std::vector<ScanConverter> converters;  // one per entry of `resolutions`
    Motion motion;
    World world;
    RadarMeta radar_meta;
    std::vector<float> beam_penalty;  // per narrow-ray offset 0..kBeamHalfWindow
    double wind_direction;

    static bool valid_resolution(double r) { return std::isfinite(r) && r > 0.0 && r <= 100.0; }

    static const ScenarioSpec& checked_spec(const ScenarioOptions& o) {
        if (o.frames < 0) throw std::invalid_argument("simulator: frames must be >= 0 (0 = scenario default)");
        if (o.size_px < 32 || o.size_px > 8192)
            throw std::invalid_argument("simulator: size_px must be in [32, 8192], got " + std::to_string(o.size_px));
        if (!valid_resolution(o.resolution_m))
            throw std::invalid_argument("simulator: resolution_m must be in (0, 100] metres per pixel");
        const ScenarioSpec& spec = scenario_spec(o.scenario);
        if (!std::isfinite(o.publication_period_s) || o.publication_period_s < 0.0 ||
            (o.publication_period_s > 0.0 &&
             (o.publication_period_s < 8 * spec.rotation_period_s / kSpokes ||
              o.publication_period_s > spec.rotation_period_s + 1e-9)))
            throw std::invalid_argument("simulator: publication period must be 0 (the scenario's) or in [" +
                                        std::to_string(8 * spec.rotation_period_s / kSpokes) + ", " +
                                        std::to_string(spec.rotation_period_s) + "] s (at most one revolution)");
        if (o.center_px) {
            const auto& c = *o.center_px;
            if (c.x() < 0 || c.y() < 0 || c.x() >= o.size_px || c.y() >= o.size_px)
                throw std::invalid_argument("simulator: centre [" + std::to_string(c.x()) + ", " +
                                            std::to_string(c.y()) + "] lies outside the " +
                                            std::to_string(o.size_px) + " px image");
        }
        int previous = -1;
        for (const auto& step : o.range_steps) {
            if (step.first_frame <= previous || step.first_frame < 0)
                throw std::invalid_argument("simulator: range steps must have increasing first frames >= 0");
            if (!valid_resolution(step.resolution_m))
                throw std::invalid_argument("simulator: range step resolution must be in (0, 100] metres per sample");
            previous = step.first_frame;
        }
        return spec;
    }
    static PolarGeometry make_geometry(const ScenarioOptions& o, double range_step_m) {
        PolarGeometry g;
        g.spokes = kSpokes;
        g.samples = (o.size_px - 1) / 2 + 2;  // reaches the inscribed circle of a centred image
        g.range_step_m = range_step_m;
        g.first_sample_range_m = 0.0;
        g.azimuth_offset_rad = kPi / kSpokes;  // spoke centres at the centres of the AzimuthTimes bins
        g.direction = -1;                      // clockwise seen from above
        return g;
    }
    static std::vector<double> distinct_resolutions(const ScenarioOptions& o) {
        std::vector<double> r{o.resolution_m};
        for (const auto& step : o.range_steps)
            if (std::find(r.begin(), r.end(), step.resolution_m) == r.end()) r.push_back(step.resolution_m);
        return r;
    }
    /// An integer radar pixel needs a converter image of odd side whose centre pixel is the radar, cropped.
    static int converter_size_of(const ScenarioOptions& o) {
        if (!o.center_px) return o.size_px;
        const int n = o.size_px, cx = o.center_px->x(), cy = o.center_px->y();
        return 2 * std::max({cx, n - 1 - cx, cy, n - 1 - cy}) + 1;
    }
    double max_range_m() const {
        double r = 0.0;
        for (double res : resolutions) r = std::max(r, make_geometry(options, res).max_range_m());
        return r;
    }

    explicit SimulatorImpl(const ScenarioOptions& o)
        : options(o),
          spec(checked_spec(o)),
          frames(o.frames > 0 ? o.frames : spec.default_frames),
          spoke_period_s(spec.rotation_period_s / kSpokes),
          publication_spokes(std::llround(
              (o.publication_period_s > 0.0 ? o.publication_period_s : spec.publication_period_s) / spoke_period_s)),
          epoch_s(1.7e9 + std::floor(unit_of(hash_of(o.seed, kEpoch, 0)) * 3.0e7) +
                  std::floor(unit_of(hash_of(o.seed, kEpoch, 1)) * 1e6) * 1e-6),
          base_geometry(make_geometry(o, o.resolution_m)),
          center_x(o.center_px ? o.center_px->x() : 0),
          center_y(o.center_px ? o.center_px->y() : 0),
          converter_size(converter_size_of(o)),
          resolutions(distinct_resolutions(o)),
          motion(spec, o.seed, (newest_acquisition(frames - 1) + kBeamHalfWindow + 2) * spoke_period_s + 5.0),
          world(build_world(spec, o.seed, motion, max_range_m(),
                            0.5 * *std::min_element(resolutions.begin(), resolutions.end()), kMaxWorldCells)) {
        for (double res : resolutions) converters.emplace_back(make_geometry(o, res), converter_size, res);
        radar_meta = meta_at(o.resolution_m);
        const double spoke_width_deg = 360.0 / kSpokes;
        for (int j = 0; j <= kBeamHalfWindow; ++j) {
            const double off = j * spoke_width_deg / kBeamWidthDeg;
            beam_penalty.push_back(static_cast<float>(kBeamPenalty * off * off));
        }
        wind_direction = 2 * kPi * unit_of(hash_of(o.seed, kWind, 0));
    }

    const ScanConverter& converter_at(double range_step_m) const {
        for (std::size_t i = 0; i < resolutions.size(); ++i)
            if (resolutions[i] == range_step_m) return converters[i];
        throw std::invalid_argument("simulator: no converter for range step " + std::to_string(range_step_m));
    }
    RadarMeta meta_at(double range_step_m) const {
        RadarMeta m = converter_at(range_step_m).meta();
        if (options.center_px) {
            m.center_x_px = center_x;
            m.center_y_px = center_y;
            m.image_size_px = options.size_px;
        }
        m.contour_rcs = spec.contour_rcs;
        m.rotation_period_s = spec.rotation_period_s;
        return m;
    }
    double range_step_of(int index) const {
        double r = options.resolution_m;
        for (const auto& step : options.range_steps)
            if (index >= step.first_frame) r = step.resolution_m;
        return r;
    }
    /// Head-up image of a polar frame at a range of the voyage: converted, cropped around an off-centre radar.
    cv::Mat to_cartesian(const cv::Mat& polar, double range_step_m) const {
        cv::Mat full = converter_at(range_step_m).convert(polar);
        if (!options.center_px) return full;
        const int half = (converter_size - 1) / 2;
        return full(cv::Rect(half - center_x, half - center_y, options.size_px, options.size_px)).clone();
    }

    std::int64_t newest_acquisition(int index) const {
        return kSpokes - 1 + static_cast<std::int64_t>(index) * publication_spokes;
    }
    double tau_of(std::int64_t a) const { return static_cast<double>(a) * spoke_period_s; }
    int slot_of(std::int64_t a) const { return static_cast<int>(((a % kSpokes) + kSpokes) % kSpokes); }

    double unit(std::uint64_t stream, std::int64_t a, std::uint64_t b = 0) const {
        return unit_of(hash_of(options.seed, stream, static_cast<std::uint64_t>(a), b));
    }

    /// Missing spokes: isolated drop-outs and short bursts, a pure function of the acquisition number.
    bool missing(std::int64_t a) const {
        if (unit(kMissing, a) < 0.0015) return true;
        constexpr int kMaxBurst = 24;
        for (int back = 0; back < kMaxBurst; ++back) {
            const std::int64_t b = a - back;
            if (unit(kBurst, b) < 1.5e-4) {
                const int length = 3 + static_cast<int>(unit(kBurstLength, b) * (kMaxBurst - 3));
                if (back < length) return true;
            }
        }
        return false;
    }

    struct Interval {
        int j0, j1;
        float height;
    };

    /// One narrow ray (the beam axis) of acquisition `a`: log-amplitude per range bin and whether the sea
    /// surface is visible (not in radar shadow) in that bin.
    void trace(std::int64_t a, const PolarGeometry& geometry, float* amp, std::uint8_t* sea_visible) const {
        const int samples = geometry.samples;
        const double rs = geometry.range_step_m;
        const double step = 0.5 * rs;
        const int steps = 2 * samples - 1;  // sample j at range (j + 0.5) * step, bin (j + 1) / 2
        const double tau = tau_of(a);
        const Pose2 pose = motion.pose(tau);
        const double theta = pose.yaw + geometry.azimuth_of(slot_of(a));
        const double ux = std::cos(theta), uy = std::sin(theta);
        const double max_range = (steps + 0.5) * step;
        const double ray_spacing = 2 * kPi / kSpokes;

        // Objects crossing this ray.
        Interval intervals[32];
        int n_iv = 0;
        for (const auto& object : world.objects) {
            const Pose2 op = world.object_pose(object, motion, tau);
            const double rx = op.x - pose.x, ry = op.y - pose.y;
            const double along = rx * ux + ry * uy;
            const double bound = std::hypot(object.half_length_m, object.half_beam_m) + along * ray_spacing;
            if (along + bound < kBlindRangeM || along - bound > max_range) continue;
            if (std::abs(rx * uy - ry * ux) > bound) continue;
            // Slab test in the object frame; extents inflated to half the ray spacing so that no narrow
            // target falls between two rays.
            const double c = std::cos(op.yaw), s = std::sin(op.yaw);
            const double ox = -(c * rx + s * ry), oy = -(-s * rx + c * ry);  // ray origin in object frame
            const double dx = c * ux + s * uy, dy = -s * ux + c * uy;
            const double min_half = 0.55 * std::max(along, 0.0) * ray_spacing;
            const double hx = std::max(object.half_length_m, min_half), hy = std::max(object.half_beam_m, min_half);
            double t_in = -1e300, t_out = 1e300;
            auto slab = [&](double o, double d, double h) {
                if (std::abs(d) < 1e-12) {
                    if (std::abs(o) > h) t_in = 1e300;
                    return;
                }
                double t1 = (-h - o) / d, t2 = (h - o) / d;
                if (t1 > t2) std::swap(t1, t2);
                t_in = std::max(t_in, t1);
                t_out = std::min(t_out, t2);
            };
            slab(ox, dx, hx);
            slab(oy, dy, hy);
            if (!(t_in < t_out) || t_out < kBlindRangeM) continue;
            int j0 = static_cast<int>(std::ceil(std::max(t_in, 0.0) / step - 0.5));
            int j1 = static_cast<int>(std::floor(t_out / step - 0.5));
            if (j1 < j0) j1 = j0 = static_cast<int>(std::lround(0.5 * (t_in + t_out) / step - 0.5));
            if (j0 >= steps || n_iv == 32) continue;
            intervals[n_iv++] = {j0, std::min(j1, steps - 1), static_cast<float>(object.height_m)};
        }

        const bool high = spec.contour_rcs == ContourRcs::High;
        // Low-RCS shores (beaches, mud flats, low banks) are a wider band of weak returns.
        const float face_depth = static_cast<float>((high ? 1.2 : 3.0) * rs);
        const float penetration = static_cast<float>(spec.land_penetration_m);
        const double inv_cell = 1.0 / world.cell_m;
        double gx = (pose.x - world.origin_x) * inv_cell, gy = (pose.y - world.origin_y) * inv_cell;
        const double sx = ux * step * inv_cell, sy = uy * step * inv_cell;
        const int j_first = static_cast<int>(kBlindRangeM / step);
        gx += (j_first + 0.5) * sx;
        gy += (j_first + 0.5) * sy;
        const auto width = static_cast<unsigned>(world.width), height = static_cast<unsigned>(world.height);
        const std::uint8_t* cells = world.cells.data();
        const float h_ant = static_cast<float>(kAntennaHeightM);

        float max_tan = -std::numeric_limits<float>::infinity();
        bool prev_visible = false, prev_water = true, run_after_water = false;
        int shadow_samples = 0;  // consecutive land samples hidden behind nearer terrain
        const int hill_shadow_samples = static_cast<int>(std::ceil(30.0 / step));
        float run_start = 0.0f, shore_range = 0.0f, prev_height = 0.0f;
        for (int j = j_first; j < steps; ++j, gx += sx, gy += sy) {
            const float r = static_cast<float>((j + 0.5) * step);
            const int bin = (j + 1) >> 1;
            const auto ix = static_cast<unsigned>(static_cast<int>(gx)), iy = static_cast<unsigned>(static_cast<int>(gy));
            const bool inside = gx >= 0.0 && gy >= 0.0 && ix < width && iy < height;
            const std::size_t cell_index = inside ? static_cast<std::size_t>(iy) * width + ix : 0;
            const std::uint8_t code = inside ? cells[cell_index] : 0;
            Material material = cell_material(code);
            float h = static_cast<float>(cell_height_m(code));
            if (n_iv) {
                for (int q = 0; q < n_iv; ++q)
                    if (j >= intervals[q].j0 && j <= intervals[q].j1) {
                        material = Material::Metal;
                        h = std::max(h, intervals[q].height);
                    }
            }
            if (material == Material::Water) {
                if (-h_ant / r > max_tan) sea_visible[bin] = 1;
                prev_visible = false;
                prev_water = true;
                shadow_samples = 0;
                prev_height = 0.0f;
                continue;
            }
            if (prev_water) shore_range = r;
            const float tan = (h - h_ant) / r;
            const bool visible = tan > max_tan;
            if (visible) {
                // A new visible run starts at the shore, or at a hill face after a real shadow (not a
                // one-sample dip of the rough surface, which continues the interior).
                if (prev_water || (!prev_visible && shadow_samples >= hill_shadow_samples)) {
                    run_start = r;
                    run_after_water = prev_water;
                }
                const float depth = r - run_start;
                const float inland = r - shore_range;
                float level = 0.0f;
                if (material == Material::Metal) {
                    level = 1.35f;  // ships and buoys (radar reflectors) saturate with headroom
                } else if (depth < face_depth) {
                    const float u = static_cast<float>(unit(kFaceLevel, static_cast<std::int64_t>(cell_index), 1));
                    if (run_after_water)
                        level = high ? 1.25f : 0.33f + 0.08f * u;  // the shore face (contour)
                    else
                        level = high ? 0.87f : 1.0f;  // a hill face emerging from shadow
                } else {
                    // Land interior: returns from the rough surface where it faces the radar, fading inland.
                    const float fade = std::min(1.0f, inland / penetration);
                    const float rise = std::clamp((h - prev_height) * 0.5f, 0.0f, 1.0f);
                    float p = (material == Material::Concrete ? 0.9f : 0.25f + 0.5f * rise) * (1.0f - fade);
                    const double u = unit(kTexture, static_cast<std::int64_t>(cell_index));
                    if (u < p) level = high ? 0.72f - 0.25f * fade : 1.0f - 0.25f * fade;
                }
                amp[bin] = std::max(amp[bin], level);
                max_tan = tan;
                shadow_samples = 0;
            } else {
                ++shadow_samples;
            }
            prev_visible = visible;
            prev_water = false;
            prev_height = h;
        }
    }

    Simulator::PolarFrame render_polar(int index, double range_step_m) const {
        if (index < 0 || index >= frames)
            throw std::out_of_range("simulator: frame index " + std::to_string(index) + " outside [0, " +
                                    std::to_string(frames) + ")");
        if (!valid_resolution(range_step_m))
            throw std::invalid_argument("simulator: range step must be in (0, 100] metres per sample");
        const PolarGeometry geometry = make_geometry(options, range_step_m);
        const int samples = geometry.samples;
        const std::int64_t a_new = newest_acquisition(index);
        const std::int64_t a_first = a_new - kSpokes + 1;
        const std::int64_t k0 = a_first - kBeamHalfWindow;
        const int rays = kSpokes + 2 * kBeamHalfWindow;
        // Scratch buffers reused per thread (fully overwritten here), so rendering does not page-fault afresh.
        thread_local std::vector<float> amp;
        thread_local std::vector<std::uint8_t> sea;
        amp.assign(static_cast<std::size_t>(rays) * samples, 0.0f);
        sea.assign(static_cast<std::size_t>(rays) * samples, 0);
        for (int q = 0; q < rays; ++q)
            trace(k0 + q, geometry, amp.data() + static_cast<std::size_t>(q) * samples,
                  sea.data() + static_cast<std::size_t>(q) * samples);

        Simulator::PolarFrame out;
        out.stamp_s = epoch_s + tau_of(a_new);
        out.newest_acquisition = a_new;
        out.range_step_m = range_step_m;
        // A plain constructor, not cv::Mat::zeros: a MatExpr goes through an operation object that OpenCV creates
        // lazily on first use, whose initialisation (inside uninstrumented OpenCV) ThreadSanitizer reports as a race
        // when the first frames render on two threads at once.
        out.polar = cv::Mat(kSpokes, samples, CV_8UC1, cv::Scalar(0));
        out.spoke_time_s.assign(kSpokes, std::numeric_limits<double>::quiet_NaN());

        const double rs = geometry.range_step_m;
        const int blind_bins = static_cast<int>(std::ceil(kBlindRangeM / rs));
        // Sea clutter: mean falls off as R^-3 beyond the clutter range (dB below saturation).
        const double clutter_rc = spec.clutter_range_m;
        const int clutter_bins = std::min(
            samples, static_cast<int>(clutter_rc * std::pow(10.0, (spec.clutter_db + 46.0) / 30.0) / rs) + 1);
        std::vector<float> acc(samples);
        for (std::int64_t a = a_first; a <= a_new; ++a) {
            if (missing(a)) continue;
            const int slot = slot_of(a);
            out.spoke_time_s[slot] = epoch_s + tau_of(a);
            const int q = static_cast<int>(a - k0);
            const float* centre = amp.data() + static_cast<std::size_t>(q) * samples;
            std::copy(centre, centre + samples, acc.begin());
            // Beam pattern (Gaussian in log-amplitude): neighbouring narrow rays leak in, attenuated.
            for (int j = 1; j <= kBeamHalfWindow; ++j) {
                const float* left = centre - static_cast<std::ptrdiff_t>(j) * samples;
                const float* right = centre + static_cast<std::ptrdiff_t>(j) * samples;
                const float pen = beam_penalty[j];
                for (int b = 0; b < samples; ++b) acc[b] = std::max(acc[b], std::max(left[b], right[b]) - pen);
            }
            // Range smear: the pulse extends a target's echo to the next range cells.
            for (int b = samples - 1; b >= 2; --b)
                acc[b] = std::max({acc[b], acc[b - 1] - 0.25f, acc[b - 2] - 0.5f});
            if (samples > 1) acc[1] = std::max(acc[1], acc[0] - 0.25f);

            // Sea clutter near the vessel where the sea surface is not in shadow, stronger upwind.
            const Pose2 pose = motion.pose(tau_of(a));
            const double theta = pose.yaw + geometry.azimuth_of(slot);
            const double wind_db = spec.clutter_db + 4.0 * std::cos(theta - wind_direction);
            const std::uint8_t* sea_row = sea.data() + static_cast<std::size_t>(q) * samples;
            for (int b0 = blind_bins; b0 < clutter_bins; b0 += 8) {
                const double r = (b0 + 4) * rs;
                const double mean_db = wind_db - 30.0 * std::log10(std::max(r, clutter_rc) / clutter_rc);
                // Slowly varying texture (wave groups) times spiky Weibull (shape 0.5) speckle: K-like clutter.
                const double texture = -std::log(std::max(1e-12, unit(kClutterTexture, a / 6, b0 / 8)));
                const double need = std::pow(10.0, (-kDetection * kDynamicRangeDb - mean_db) / 10.0) / texture;
                const double u_max = std::exp(-std::sqrt(need));
                for (int b = b0; b < std::min(b0 + 8, clutter_bins); ++b) {
                    if (!sea_row[b]) continue;
                    const double u = unit(kClutter, a, static_cast<std::uint64_t>(b));
                    if (u >= u_max) continue;
                    const double l = -std::log(std::max(u, 1e-300));
                    const double db = mean_db + 10.0 * std::log10(l * l * texture);
                    acc[b] = std::max(acc[b], static_cast<float>(1.0 + db / kDynamicRangeDb));
                }
            }
            // Sparse speckle anywhere.
            for (int k = 0; k < 2; ++k)
                if (unit(kSpeckle, a, 3 * k) < 0.2) {
                    const int b = blind_bins + static_cast<int>(unit(kSpeckle, a, 3 * k + 1) * (samples - blind_bins));
                    acc[std::min(b, samples - 1)] = std::max(
                        acc[std::min(b, samples - 1)], static_cast<float>(0.3 + 0.7 * unit(kSpeckle, a, 3 * k + 2)));
                }
            // Interference from another radar: an occasional spoke sprinkled with pulses.
            if (unit(kInterference, a, 0) < 0.003) {
                for (int k = 0; k < 40; ++k) {
                    const int b = blind_bins + static_cast<int>(unit(kInterference, a, 2 * k + 1) * (samples - blind_bins));
                    acc[std::min(b, samples - 1)] = static_cast<float>(0.3 + 0.5 * unit(kInterference, a, 2 * k + 2));
                }
            }
            // Blind zone and 4-bit quantisation (levels 0, 17, ..., 255).
            std::uint8_t* row = out.polar.ptr<std::uint8_t>(slot);
            for (int b = blind_bins; b < samples; ++b) {
                const float v = acc[b];
                if (v < kDetection) continue;
                const int level = std::clamp(static_cast<int>(v * 15.0f + 0.5f), 1, 15);
                row[b] = static_cast<std::uint8_t>(17 * level);
            }
        }
        return out;
    }
};

std::vector<std::string> scenario_names() {
    std::vector<std::string> names;
    for (const auto& s : scenario_specs()) names.push_back(s.name);
    return names;
}

std::string scenario_description(const std::string& name) { return scenario_spec(name).description; }

Simulator::Simulator(const ScenarioOptions& options) : impl_(std::make_shared<const SimulatorImpl>(options)) {}

int Simulator::frame_count() const { return impl_->frames; }
RadarMeta Simulator::meta() const { return impl_->radar_meta; }
RadarMeta Simulator::meta_of(int index) const { return impl_->meta_at(impl_->range_step_of(index)); }
double Simulator::range_step_of(int index) const { return impl_->range_step_of(index); }
PolarGeometry Simulator::polar_geometry_of(int index) const {
    return SimulatorImpl::make_geometry(impl_->options, impl_->range_step_of(index));
}
const ScenarioOptions& Simulator::options() const { return impl_->options; }
const PolarGeometry& Simulator::polar_geometry() const { return impl_->base_geometry; }
double Simulator::publication_period_s() const { return impl_->publication_spokes * impl_->spoke_period_s; }
std::size_t Simulator::world_bytes() const { return impl_->world.cells.size(); }

Simulator::PolarFrame Simulator::render_polar(int index) const {
    return impl_->render_polar(index, impl_->range_step_of(index));
}
Simulator::PolarFrame Simulator::render_polar(int index, double range_step_m) const {
    return impl_->render_polar(index, range_step_m);
}

Simulator::Frame Simulator::render(int index) const {
    const double range_step_m = impl_->range_step_of(index);
    PolarFrame polar = impl_->render_polar(index, range_step_m);
    Frame frame;
    frame.stamp_s = polar.stamp_s;
    frame.image = impl_->to_cartesian(polar.polar, range_step_m);
    // The converter interpolates in range; the display keeps the radar's 4-bit levels.
    static const cv::Mat levels = [] {
        cv::Mat lut(1, 256, CV_8UC1);
        for (int v = 0; v < 256; ++v) lut.at<std::uint8_t>(v) = static_cast<std::uint8_t>(17 * ((v + 8) / 17));
        return lut;
    }();
    cv::LUT(frame.image, levels, frame.image);
    frame.azimuth_times = impl_->converter_at(range_step_m).azimuth_times(polar.spoke_time_s);
    frame.meta = impl_->meta_at(range_step_m);
    frame.T_world_body = pose_at(polar.stamp_s);
    return frame;
}

double Simulator::stamp_of(int index) const {
    if (index < 0 || index >= impl_->frames) throw std::out_of_range("simulator: frame index out of range");
    return impl_->epoch_s + impl_->tau_of(impl_->newest_acquisition(index));
}

double Simulator::acquisition_time(std::int64_t acquisition) const {
    return impl_->epoch_s + impl_->tau_of(acquisition);
}

Trajectory Simulator::ground_truth() const {
    Trajectory t;
    t.reserve(impl_->frames);
    for (int i = 0; i < impl_->frames; ++i) {
        const double stamp = stamp_of(i);
        t.push_back({stamp, pose_at(stamp)});
    }
    return t;
}

Pose2 Simulator::pose_at(double t_s) const { return impl_->motion.pose(t_s - impl_->epoch_s); }

std::vector<Landmark> Simulator::landmarks_at(double t_s) const {
    std::vector<Landmark> out;
    const double tau = t_s - impl_->epoch_s;
    for (const auto& object : impl_->world.objects) {
        const Pose2 p = impl_->world.object_pose(object, impl_->motion, tau);
        Landmark l;
        l.kind = object.kind == WorldObject::Kind::Buoy         ? Landmark::Kind::Buoy
                 : object.kind == WorldObject::Kind::MooredShip ? Landmark::Kind::MooredShip
                                                                 : Landmark::Kind::MovingShip;
        l.position_world = {p.x, p.y};
        l.yaw = p.yaw;
        l.half_length_m = object.half_length_m;
        l.half_beam_m = object.half_beam_m;
        out.push_back(l);
    }
    return out;
}

bool Simulator::is_land(const Eigen::Vector2d& p_world) const {
    return impl_->world.cell_at(p_world.x(), p_world.y()) != 0;
}

}  // namespace lodestar::sim
