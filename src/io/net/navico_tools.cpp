#include "io/net/navico_tools.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "io/frame_source.hpp"
#include "io/net/pcap_source.hpp"
#include "io/net/pcap_writer.hpp"
#include "io/net/spoke.hpp"
#include "io/formats/trajectory_io.hpp"

namespace lodestar::io {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::uint16_t get_le16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
void set_le16(std::uint8_t* p, std::uint16_t v) {
    p[0] = static_cast<std::uint8_t>(v);
    p[1] = static_cast<std::uint8_t>(v >> 8);
}
int positive_mod(long a, int n) {
    const long m = a % n;
    return static_cast<int>(m < 0 ? m + n : m);
}
double parse_number(const std::string& text, const std::string& what) {
    std::size_t used = 0;
    double v = 0.0;
    try {
        v = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used == 0 || used != text.size() || !std::isfinite(v))
        throw std::invalid_argument(fmt::format("{}: '{}' is not a number", what, text));
    return v;
}
}  // namespace

double YawProfile::yaw_rad(double t_s) const {
    const double a = value_deg * std::numbers::pi / 180.0;
    switch (kind) {
        case Kind::Constant:
            return a * t_s;
        case Kind::Turn: {
            const double u = std::clamp((t_s - start_s) / period_s, 0.0, 1.0);
            return a * 0.5 * (1.0 - std::cos(std::numbers::pi * u));
        }
        case Kind::Zigzag:
            return a * std::sin(kTwoPi * t_s / period_s);
    }
    return 0.0;
}

std::string YawProfile::describe() const {
    switch (kind) {
        case Kind::Constant:
            return fmt::format("constant {} deg/s", value_deg);
        case Kind::Turn:
            return fmt::format("turn of {} deg over {} s from t = {} s", value_deg, period_s, start_s);
        case Kind::Zigzag:
            return fmt::format("zigzag of +-{} deg, period {} s", value_deg, period_s);
    }
    return "?";
}

YawProfile parse_yaw_profile(const std::string& text, double period_s) {
    const auto colon = text.find(':');
    if (colon == std::string::npos)
        throw std::invalid_argument(fmt::format("yaw profile '{}': expected constant:DEG_S, turn:DEG or zigzag:DEG", text));
    const std::string kind = text.substr(0, colon);
    YawProfile p;
    p.value_deg = parse_number(text.substr(colon + 1), "yaw profile " + text);
    if (kind == "constant")
        p.kind = YawProfile::Kind::Constant;
    else if (kind == "turn")
        p.kind = YawProfile::Kind::Turn;
    else if (kind == "zigzag")
        p.kind = YawProfile::Kind::Zigzag;
    else
        throw std::invalid_argument(fmt::format("yaw profile '{}': unknown kind '{}' (constant, turn, zigzag)", text, kind));
    if (period_s < 0.0 || !std::isfinite(period_s))
        throw std::invalid_argument(fmt::format("yaw profile period {} s must be positive", period_s));
    if (period_s > 0.0) p.period_s = period_s;
    return p;
}

std::vector<double> parse_range_list(const std::string& text) {
    std::vector<double> out;
    std::stringstream in(text);
    for (std::string item; std::getline(in, item, ',');) {
        const double r = parse_number(item, "range list");
        if (!(r > 0.0)) throw std::invalid_argument(fmt::format("range list: {} m is not a positive range", item));
        out.push_back(r);
    }
    if (out.empty()) throw std::invalid_argument("range list: empty");
    return out;
}

NavicoRewriteReport rewrite_navico_capture(const std::string& input, const std::string& output,
                                           const NavicoRewriteOptions& options) {
    if (options.revolutions_per_step < 1)
        throw std::invalid_argument("range steps: at least one revolution per step");
    for (double r : options.range_steps_m)
        if (!encode_navico_range(r, options.model))
            throw InputError(fmt::format("{}: a range of {} m cannot be written in the range fields of this model",
                                         input, r));
    PcapUdpReader reader(input);  // decompresses a gzipped capture as it reads
    PcapWriter writer(output);
    NavicoRewriteReport report;
    report.data_group = options.data_group;
    RotationPeriodEstimator estimator(kNavicoSpokesPerRevolution, 64, options.nominal_rotation_period_s);
    Trajectory truth;
    std::optional<double> t0;
    std::optional<int> previous_angle, previous_input_angle, previous_output_angle;
    double next_truth_s = -1e300;
    constexpr std::size_t line_bytes = kNavicoLineHeaderBytes + kNavicoLineDataBytes;
    constexpr double spokes_per_radian = kNavicoSpokesPerRevolution / kTwoPi;
    constexpr double heading_units_per_radian = 4096.0 / kTwoPi;

    while (auto d = reader.next()) {
        std::vector<std::uint8_t>& payload = d->payload;
        const bool on_group = report.data_group && d->destination.address == report.data_group->address &&
                              (report.data_group->port == 0 || d->destination.port == report.data_group->port);
        if (!report.data_group || on_group) {
            NavicoFrame frame = decode_navico_frame(payload.data(), payload.size(), options.model);
            for (const auto& [k, v] : frame.problems) report.problems[k] += v;
            if (!frame.lines.empty()) {
                if (!report.data_group) report.data_group = d->destination;
                ++report.navico_frames;
                const int last_angle = frame.lines.back().spoke.angle_index;
                estimator.add(d->time_s, last_angle);
                // Lines as decoded, matched to their bytes by position (a skipped bad line keeps its bytes).
                std::size_t next_line = 0;
                std::vector<std::pair<std::size_t, int>> fills;  // (line position, spokes to insert before it)
                const std::size_t lines = std::min<std::size_t>(
                    payload[5], (payload.size() - kNavicoFrameHeaderBytes) / line_bytes);
                for (std::size_t i = 0; i < lines && next_line < frame.lines.size(); ++i) {
                    std::uint8_t* h = payload.data() + kNavicoFrameHeaderBytes + i * line_bytes;
                    if (h[0] != kNavicoLineHeaderBytes || get_le16(h + kNavicoLineAngleOffset) !=
                                                              frame.lines[next_line].angle_raw)
                        continue;
                    const NavicoLine& line = frame.lines[next_line++];
                    const int index = line.spoke.angle_index;
                    if (previous_angle && index < *previous_angle) ++report.revolutions;
                    previous_input_angle = previous_angle;
                    previous_angle = index;
                    const double t = estimator.spoke_time(d->time_s, last_angle, index);
                    if (!t0) {
                        t0 = t;
                        report.first_spoke_s = t;
                    }
                    report.last_spoke_s = std::max(report.last_spoke_s, t);
                    ++report.spokes;
                    if (options.yaw) {
                        const double psi = options.yaw->yaw_rad(t - *t0);
                        report.max_abs_yaw_rad = std::max(report.max_abs_yaw_rad, std::abs(psi));
                        // Clockwise angle index grows by psi: body azimuth phi - psi (counter-clockwise).
                        const long shift = std::lround(psi * spokes_per_radian);
                        const int angle_index = positive_mod(index + shift, kNavicoSpokesPerRevolution);
                        // Turning against the sweep, the shift steps up by one spoke now and then and would
                        // leave an angle unsent, which a radar on a turning boat never does: the skipped angle
                        // gets this spoke too (nearest neighbour in angle).
                        if (options.fill_gaps && previous_output_angle && previous_input_angle &&
                            positive_mod(index - *previous_input_angle, kNavicoSpokesPerRevolution) == 1) {
                            const int step = positive_mod(angle_index - *previous_output_angle,
                                                          kNavicoSpokesPerRevolution);
                            if (step >= 2 && step <= 4) fills.emplace_back(i, step - 1);
                        }
                        previous_output_angle = angle_index;
                        set_le16(h + kNavicoLineAngleOffset,
                                 static_cast<std::uint16_t>(2 * angle_index + (line.angle_raw & 1)));
                        // Heading (clockwise from north) falls by psi where the word carries a value.
                        const std::uint16_t hw = line.heading_raw;
                        if ((hw & 0xF000) == 0x4000 || (hw & 0xF000) == 0x0000) {
                            const long value = (hw & 0x0FFF) - std::lround(psi * heading_units_per_radian);
                            set_le16(h + kNavicoLineHeadingOffset,
                                     static_cast<std::uint16_t>((hw & 0xF000) | positive_mod(value, 4096)));
                            ++report.headings_adjusted;
                        }
                        if (!options.ground_truth_path.empty() && t >= next_truth_s &&
                            (truth.empty() || t > truth.back().stamp_s)) {
                            truth.push_back({t, Pose2{0.0, 0.0, wrap_angle(psi)}});
                            next_truth_s = t + options.ground_truth_interval_s;
                        }
                    }
                    if (!options.range_steps_m.empty() && !line.br24) {
                        const std::size_t step =
                            (report.revolutions / static_cast<std::uint64_t>(options.revolutions_per_step)) %
                            options.range_steps_m.size();
                        const double new_range = options.range_steps_m[step];
                        const auto fields = *encode_navico_range(new_range, options.model);
                        set_le16(h + kNavicoLineLargeRangeOffset, fields.first);
                        set_le16(h + kNavicoLineSmallRangeOffset, fields.second);
                        // Sample b lies at b * R / (S - 1): take the recorded sample at the same metric range.
                        const double old_range = line.spoke.range_last_m;
                        std::uint8_t* data = h + kNavicoLineHeaderBytes;
                        std::uint8_t resampled[kNavicoLineDataBytes] = {0};
                        for (int b = 0; b < kNavicoSamplesPerSpoke; ++b) {
                            const long j = std::lround(b * new_range / old_range);
                            if (j >= kNavicoSamplesPerSpoke) break;
                            const unsigned nibble = (data[j / 2] >> (4 * (j % 2))) & 0x0F;
                            resampled[b / 2] |= static_cast<std::uint8_t>(nibble << (4 * (b % 2)));
                        }
                        std::memcpy(data, resampled, sizeof resampled);
                        ++report.ranges_rewritten;
                    }
                }
                if (!fills.empty()) {
                    // Rebuild the frame with the filler lines (copies of the line after them, earlier angles).
                    std::vector<std::uint8_t> rebuilt(payload.begin(), payload.begin() + kNavicoFrameHeaderBytes);
                    std::size_t f = 0;
                    std::size_t count = 0;
                    for (std::size_t i = 0; i < lines; ++i) {
                        const std::uint8_t* h = payload.data() + kNavicoFrameHeaderBytes + i * line_bytes;
                        if (f < fills.size() && fills[f].first == i) {
                            const int angle = get_le16(h + kNavicoLineAngleOffset) / 2;
                            for (int k = fills[f].second; k >= 1; --k) {
                                const std::size_t at = rebuilt.size();
                                rebuilt.insert(rebuilt.end(), h, h + line_bytes);
                                set_le16(rebuilt.data() + at + kNavicoLineAngleOffset,
                                         static_cast<std::uint16_t>(
                                             2 * positive_mod(angle - k, kNavicoSpokesPerRevolution)));
                                ++count;
                                ++report.gap_spokes_filled;
                            }
                            ++f;
                        }
                        rebuilt.insert(rebuilt.end(), h, h + line_bytes);
                        ++count;
                    }
                    rebuilt.insert(rebuilt.end(), payload.begin() + kNavicoFrameHeaderBytes + lines * line_bytes,
                                   payload.end());
                    rebuilt[5] = static_cast<std::uint8_t>(std::min<std::size_t>(count, kNavicoMaxLines));
                    payload = std::move(rebuilt);
                }
            }
        }
        writer.write_udp(d->time_s, d->source, d->destination, payload);
        ++report.datagrams;
    }
    writer.close();
    for (const auto& [k, v] : reader.problems()) report.problems[k] += v;
    if (report.navico_frames == 0)
        throw InputError(fmt::format("{}: no Navico spoke frames among {} packets", input, reader.packets_read()));
    report.rotation_period_s = estimator.period_s();
    if (options.yaw && !options.ground_truth_path.empty()) {
        write_tum(options.ground_truth_path, truth);
        report.ground_truth_poses = truth.size();
    }
    return report;
}

}  // namespace lodestar::io
