#include "io/formats/pohang.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos) return {};
    const auto last = s.find_last_not_of(" \t\r\n");
    return s.substr(first, last - first + 1);
}

/// Fields of a line: tab-separated when it has a tab (empty fields kept), else separated by runs of spaces.
std::vector<std::string_view> split_fields(std::string_view line) {
    std::vector<std::string_view> out;
    if (line.find('\t') != std::string_view::npos) {
        std::size_t pos = 0;
        while (true) {
            const std::size_t tab = line.find('\t', pos);
            out.push_back(trim(line.substr(pos, tab == std::string_view::npos ? std::string_view::npos : tab - pos)));
            if (tab == std::string_view::npos) break;
            pos = tab + 1;
        }
        return out;
    }
    std::size_t pos = 0;
    while (pos < line.size()) {
        const std::size_t start = line.find_first_not_of(' ', pos);
        if (start == std::string_view::npos) break;
        const std::size_t end = line.find(' ', start);
        out.push_back(line.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start));
        pos = end == std::string_view::npos ? line.size() : end;
    }
    return out;
}

std::optional<double> to_number(std::string_view text) {
    double v = 0.0;
    if (text.empty()) return std::nullopt;
    const char* begin = text.data();
    if (*begin == '+') ++begin;
    const auto [ptr, ec] = std::from_chars(begin, text.data() + text.size(), v);
    if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

double number_field(const std::vector<std::string_view>& f, std::size_t i, const std::string& where,
                    const char* what) {
    const auto v = to_number(f[i]);
    if (!v) throw InputError(fmt::format("{}: field {} ({}) '{}' is not a number", where, i + 1, what, f[i]));
    return *v;
}

/// Calls `fn(line, "origin:N")` for each non-blank line of `text`.
template <typename Fn>
void for_each_line(std::string_view text, const std::string& origin, Fn&& fn) {
    std::size_t pos = 0;
    std::uint64_t number = 0;
    while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos) end = text.size();
        ++number;
        const std::string_view line = trim(text.substr(pos, end - pos));
        if (!line.empty() && line[0] != '#') fn(line, fmt::format("{}:{}", origin, number));
        pos = end + 1;
    }
}

std::string read_text(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// Yaw of a quaternion (x, y, z, w) about its frame's z axis. Throws on a zero quaternion.
double quaternion_yaw(double x, double y, double z, double w, const std::string& where) {
    const double n = std::sqrt(x * x + y * y + z * z + w * w);
    if (!(n > 1e-9)) throw InputError(fmt::format("{}: zero quaternion", where));
    x /= n, y /= n, z /= n, w /= n;
    return std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
}

LocalTangentFrame& frame_at(std::optional<LocalTangentFrame>& frame, const PohangOptions& options,
                            const GeodeticPoint& first) {
    if (!frame) frame.emplace(options.origin.value_or(first));
    return *frame;
}

void check_increasing(std::optional<double>& previous, double stamp, const std::string& where) {
    if (previous && !(stamp > *previous))
        throw InputError(fmt::format("{}: time {:.6f} does not increase (previous {:.6f})", where, stamp, *previous));
    previous = stamp;
}

}  // namespace

PohangGroundTruth parse_pohang_ground_truth(const std::string& text) {
    if (text == "auto") return PohangGroundTruth::Auto;
    if (text == "baseline") return PohangGroundTruth::Baseline;
    if (text == "gps") return PohangGroundTruth::Gps;
    if (text == "gps-ahrs") return PohangGroundTruth::GpsAhrs;
    if (text == "none") return PohangGroundTruth::None;
    throw std::invalid_argument(
        fmt::format("unknown Pohang ground truth '{}' (expected auto, baseline, gps, gps-ahrs or none)", text));
}

bool is_pohang_dir(const fs::path& dir) {
    std::error_code ec;
    const PohangPaths p{dir};
    return fs::is_regular_file(p.timestamps(), ec) && !fs::exists(p.radar_paths().meta(), ec);
}

std::optional<TimestampLine> parse_pohang_timestamp_line(std::string_view line, const std::string& where,
                                                         std::optional<double> previous_stamp_s) {
    const std::string_view text = trim(line);
    if (text.empty()) return std::nullopt;
    const std::vector<std::string_view> f = split_fields(text);
    if (f.size() != 2)
        throw InputError(fmt::format("{}: expected 2 fields '<unix seconds>\\t<image number>', found {}", where,
                                     f.size()));
    const bool first_dot = f[0].find('.') != std::string_view::npos;
    const bool second_dot = f[1].find('.') != std::string_view::npos;
    const bool number_first = !first_dot && second_dot;
    const std::string normalised =
        number_first ? fmt::format("{}\t{}", f[1], f[0]) : fmt::format("{}\t{}", f[0], f[1]);
    return parse_timestamp_line(normalised, where, previous_stamp_s);
}

std::optional<SweepSector> parse_sweep_sector_line(std::string_view line, const std::string& where,
                                                   std::optional<double> previous_stamp_s) {
    const std::string_view text = trim(line);
    if (text.empty()) return std::nullopt;
    const std::vector<std::string_view> f = split_fields(text);
    if (f.size() != 4)
        throw InputError(fmt::format(
            "{}: expected 4 fields '<unix seconds>\\t<image number>\\t<start deg>\\t<end deg>', found {}", where,
            f.size()));
    SweepSector s;
    s.stamp_s = number_field(f, 0, where, "time");
    if (f[1].empty() || f[1].size() > 18 || f[1].find_first_not_of("0123456789") != std::string_view::npos)
        throw InputError(fmt::format("{}: image number '{}' is not a non-negative integer", where, f[1]));
    std::from_chars(f[1].data(), f[1].data() + f[1].size(), s.number);
    s.start_deg = number_field(f, 2, where, "start angle");
    s.end_deg = number_field(f, 3, where, "end angle");
    if (std::abs(s.start_deg) > 720.0 || std::abs(s.end_deg) > 720.0)
        throw InputError(fmt::format("{}: sector angles {} / {} outside [-720, 720] degrees", where, s.start_deg,
                                     s.end_deg));
    if (previous_stamp_s && s.stamp_s < *previous_stamp_s)
        throw InputError(fmt::format("{}: time {:.6f} goes back (previous {:.6f})", where, s.stamp_s,
                                     *previous_stamp_s));
    return s;
}

std::vector<SweepSector> parse_sweep_sectors(std::string_view text, const std::string& origin) {
    std::vector<SweepSector> out;
    std::optional<double> previous;
    for_each_line(text, origin, [&](std::string_view line, const std::string& where) {
        if (auto s = parse_sweep_sector_line(line, where, previous)) {
            previous = s->stamp_s;
            out.push_back(*s);
        }
    });
    return out;
}

AzimuthTimes azimuth_times_from_sectors(const std::vector<SweepSector>& sectors, int bins, double max_sector_deg) {
    if (bins <= 0) throw std::invalid_argument("azimuth_times_from_sectors: bins must be positive");
    AzimuthTimes t;
    t.time_s.assign(static_cast<std::size_t>(bins), std::numeric_limits<double>::quiet_NaN());
    for (const SweepSector& s : sectors) {
        const double span = std::min(std::fmod(std::fmod(s.end_deg - s.start_deg, 360.0) + 360.0, 360.0),
                                     max_sector_deg);
        for (int i = 0; i < bins; ++i) {
            // Bin centre, counter-clockwise from the bow; its bearing is clockwise from the bow (image up).
            const double azimuth_deg = 360.0 * (i + 0.5) / bins;
            const double bearing_deg = 360.0 - azimuth_deg;
            const double from_start = std::fmod(std::fmod(bearing_deg - s.start_deg, 360.0) + 360.0, 360.0);
            if (from_start > span) continue;
            double& v = t.time_s[static_cast<std::size_t>(i)];
            if (!(v >= s.stamp_s)) v = s.stamp_s;
        }
    }
    return t;
}

Trajectory parse_pohang_baseline(std::string_view text, const std::string& origin, const PohangOptions& options,
                                 std::optional<LocalTangentFrame>& frame) {
    Trajectory out;
    std::optional<double> previous;
    std::optional<Eigen::Vector2d> first_local_en;  // zone 0: metres relative to the first row
    for_each_line(text, origin, [&](std::string_view line, const std::string& where) {
        const auto f = split_fields(line);
        if (f.size() != 8)
            throw InputError(fmt::format("{}: expected 8 fields (time, qx, qy, qz, qw, 3 positions), found {}",
                                         where, f.size()));
        const double t = number_field(f, 0, where, "time");
        check_increasing(previous, t, where);
        const double yaw_q = quaternion_yaw(number_field(f, 1, where, "qx"), number_field(f, 2, where, "qy"),
                                            number_field(f, 3, where, "qz"), number_field(f, 4, where, "qw"), where);
        const double a = number_field(f, 5, where, "position 1");
        const double b = number_field(f, 6, where, "position 2");
        number_field(f, 7, where, "position 3");
        const double north = options.baseline_north_first ? a : b;
        const double east = options.baseline_north_first ? b : a;
        // Heading relative to the position axes (grid north for UTM), clockwise.
        const double grid_heading = options.baseline_yaw_ned ? yaw_q : heading_from_yaw(yaw_q);
        StampedPose p;
        p.stamp_s = t;
        if (options.baseline_utm_zone == 0) {
            if (!first_local_en) first_local_en = Eigen::Vector2d(east, north);
            p.pose = {east - first_local_en->x(), north - first_local_en->y(), yaw_from_heading(grid_heading)};
        } else {
            if (!(east > 100e3 && east < 900e3 && north > -10e6 && north < 10e6))
                throw InputError(fmt::format("{}: easting {} / northing {} is not a UTM position (set the baseline "
                                             "UTM zone to 0 for local metres, or swap the axis order)",
                                             where, east, north));
            double convergence = 0.0;
            GeodeticPoint g;
            try {
                g = utm_to_geodetic({options.baseline_utm_zone, true, east, north}, &convergence);
            } catch (const std::invalid_argument& e) {
                throw InputError(fmt::format("{}: {}", where, e.what()));
            }
            const Eigen::Vector2d en = frame_at(frame, options, g).to_local(g);
            p.pose = {en.x(), en.y(), yaw_from_heading(grid_heading + convergence)};
        }
        out.push_back(p);
    });
    return out;
}

namespace {

/// NMEA ddmm.mmmm (or dddmm.mmmm) to degrees.
double nmea_to_degrees(double v) {
    const double sign = v < 0 ? -1.0 : 1.0;
    const double a = std::abs(v);
    const double deg = std::floor(a / 100.0);
    return sign * (deg + (a - 100.0 * deg) / 60.0);
}

}  // namespace

Trajectory parse_pohang_gps(std::string_view text, const std::string& origin, const PohangOptions& options,
                            std::optional<LocalTangentFrame>& frame, NavigationCounts* counts) {
    Trajectory out;
    NavigationCounts local_counts;
    std::optional<double> previous;
    for_each_line(text, origin, [&](std::string_view line, const std::string& where) {
        const auto f = split_fields(line);
        if (f.size() != 11)
            throw InputError(fmt::format("{}: expected 11 fields (time, gps time, lat, N/S, lon, E/W, heading, "
                                         "quality, satellites, HDOP, geoid height), found {}",
                                         where, f.size()));
        ++local_counts.rows;
        const double t = number_field(f, 0, where, "time");
        check_increasing(previous, t, where);
        if (f[2].empty() || f[4].empty() || f[6].empty() || f[7].empty()) {
            ++local_counts.skipped;  // no fix or no heading in this row
            return;
        }
        double lat = number_field(f, 2, where, "latitude");
        double lon = number_field(f, 4, where, "longitude");
        const double heading_deg = number_field(f, 6, where, "heading");
        const double quality = number_field(f, 7, where, "quality");
        if (lat == 0.0 || lon == 0.0 || heading_deg == 180.0 || quality == 0.0) {
            ++local_counts.skipped;  // the dataset's player drops these rows
            return;
        }
        if (options.gps_nmea_format) lat = nmea_to_degrees(lat), lon = nmea_to_degrees(lon);
        if (f[3] == "S" || f[3] == "s") lat = -std::abs(lat);
        else if (!(f[3] == "N" || f[3] == "n" || f[3].empty()))
            throw InputError(fmt::format("{}: latitude hemisphere '{}' (expected N or S)", where, f[3]));
        if (f[5] == "W" || f[5] == "w") lon = -std::abs(lon);
        else if (!(f[5] == "E" || f[5] == "e" || f[5].empty()))
            throw InputError(fmt::format("{}: longitude hemisphere '{}' (expected E or W)", where, f[5]));
        if (std::abs(lat) > 90.0 || std::abs(lon) > 180.0)
            throw InputError(fmt::format("{}: latitude {} / longitude {} is not a position in degrees", where, lat,
                                         lon));
        const GeodeticPoint g{lat, lon, 0.0};
        const Eigen::Vector2d en = frame_at(frame, options, g).to_local(g);
        out.push_back({t, {en.x(), en.y(), yaw_from_heading(deg_to_rad(heading_deg))}});
    });
    if (counts) *counts = local_counts;
    return out;
}

std::vector<AhrsYaw> parse_pohang_ahrs(std::string_view text, const std::string& origin,
                                       const PohangOptions& options) {
    std::vector<AhrsYaw> out;
    std::optional<double> previous;
    for_each_line(text, origin, [&](std::string_view line, const std::string& where) {
        const auto f = split_fields(line);
        if (f.size() != 11)
            throw InputError(fmt::format("{}: expected 11 fields (time, qx, qy, qz, qw, angular velocity x y z, "
                                         "linear acceleration x y z), found {}",
                                         where, f.size()));
        const double t = number_field(f, 0, where, "time");
        check_increasing(previous, t, where);
        for (std::size_t i = 5; i < 11; ++i) number_field(f, i, where, i < 8 ? "angular velocity" : "acceleration");
        const double yaw_q = quaternion_yaw(number_field(f, 1, where, "qx"), number_field(f, 2, where, "qy"),
                                            number_field(f, 3, where, "qz"), number_field(f, 4, where, "qw"), where);
        const double offset = deg_to_rad(options.ahrs_heading_offset_deg);
        const double yaw = options.ahrs_yaw_ned ? yaw_from_heading(yaw_q + offset) : wrap_angle(yaw_q - offset);
        out.push_back({t, yaw});
    });
    return out;
}

Trajectory combine_gps_ahrs(const Trajectory& gps, const std::vector<AhrsYaw>& ahrs, NavigationCounts* counts) {
    Trajectory out;
    std::size_t j = 0;
    std::uint64_t dropped = 0;
    for (const StampedPose& p : gps) {
        while (j + 1 < ahrs.size() && ahrs[j + 1].stamp_s < p.stamp_s) ++j;
        if (ahrs.size() < 2 || p.stamp_s < ahrs[j].stamp_s || j + 1 >= ahrs.size() ||
            p.stamp_s > ahrs[j + 1].stamp_s) {
            ++dropped;
            continue;
        }
        const double span = ahrs[j + 1].stamp_s - ahrs[j].stamp_s;
        const double u = span > 0 ? (p.stamp_s - ahrs[j].stamp_s) / span : 0.0;
        const double yaw = wrap_angle(ahrs[j].yaw_rad + u * wrap_angle(ahrs[j + 1].yaw_rad - ahrs[j].yaw_rad));
        out.push_back({p.stamp_s, {p.pose.x, p.pose.y, yaw}});
    }
    if (counts) {
        counts->rows = gps.size();
        counts->skipped = dropped;
    }
    return out;
}

std::optional<Trajectory> read_pohang_ground_truth(const fs::path& dir, const PohangOptions& options) {
    const PohangPaths p{dir};
    std::error_code ec;
    PohangGroundTruth which = options.ground_truth;
    if (which == PohangGroundTruth::None) return std::nullopt;
    if (which == PohangGroundTruth::Auto) {
        if (fs::is_regular_file(p.baseline(), ec)) which = PohangGroundTruth::Baseline;
        else if (fs::is_regular_file(p.gps(), ec)) which = PohangGroundTruth::Gps;
        else return std::nullopt;
    }
    std::optional<LocalTangentFrame> frame;
    if (which == PohangGroundTruth::Baseline)
        return parse_pohang_baseline(read_text(p.baseline()), p.baseline().string(), options, frame);
    const Trajectory gps = parse_pohang_gps(read_text(p.gps()), p.gps().string(), options, frame);
    if (which == PohangGroundTruth::Gps) return gps;
    return combine_gps_ahrs(gps, parse_pohang_ahrs(read_text(p.ahrs()), p.ahrs().string(), options));
}

// ---------------------------------------------------------------------------------------------------------------
// Source

PohangSource::PohangSource(fs::path dir, const PohangOptions& options, const MetaOverrides& overrides)
    : paths_{std::move(dir)}, options_(options) {
    std::error_code ec;
    if (!fs::is_directory(paths_.root, ec))
        throw InputError(fmt::format("{}: Pohang directory not found", paths_.root.string()));
    if (!fs::is_regular_file(paths_.timestamps(), ec))
        throw InputError(fmt::format("{}: not found (a Pohang directory has radar/timestamp.txt)",
                                     paths_.timestamps().string()));
    if (!(options_.sector_bins > 0 && options_.sector_bins <= 1 << 16))
        throw InputError(fmt::format("Pohang sector bins {} (expected 1 ... 65536)", options_.sector_bins));
    meta_.resolution_m_per_px = overrides.resolution_m_per_px.value_or(options_.resolution_m_per_px);
    resolution_is_default_ =
        !overrides.resolution_m_per_px && options_.resolution_m_per_px == PohangOptions{}.resolution_m_per_px;
    if (!(meta_.resolution_m_per_px > 0))
        throw InputError(fmt::format("{}: resolution {} m/px must be positive", paths_.root.string(),
                                     meta_.resolution_m_per_px));
    const Eigen::Vector2d center = overrides.center_px.value_or(options_.center_px);
    meta_.center_x_px = center.x();
    meta_.center_y_px = center.y();
    meta_.contour_rcs = overrides.contour_rcs.value_or(options_.rcs_inversion ? ContourRcs::Low : ContourRcs::High);
    meta_.spokes_per_revolution = overrides.spokes_per_revolution.value_or(0);
    meta_.rotation_period_s = overrides.rotation_period_s.value_or(0.0);

    timestamps_.open(paths_.timestamps(), std::ios::binary);
    if (!timestamps_) throw InputError(fmt::format("{}: cannot open file", paths_.timestamps().string()));
    std::string line, first_line;
    std::uint64_t first_line_number = 0, number = 0;
    while (std::getline(timestamps_, line)) {
        ++number;
        if (trim(line).empty()) continue;
        if (frame_count_ == 0) first_line = line, first_line_number = number;
        ++frame_count_;
    }
    timestamps_.clear();
    timestamps_.seekg(0);
    if (!first_line.empty()) {
        // The image size from the first image's PNG header (2048 in the dataset).
        const std::string where = fmt::format("{}:{}", paths_.timestamps().string(), first_line_number);
        const auto first = parse_pohang_timestamp_line(first_line, where);
        const fs::path png = paths_.radar_paths().image(first->number_text);
        if (const auto size = read_png_size(png)) {
            if (size->first != size->second)
                throw InputError(fmt::format("{}: image is {}x{}, expected square", png.string(), size->first,
                                             size->second));
            meta_.image_size_px = size->first;
        }
    }
    if (meta_.image_size_px > 0) {
        const double n = meta_.image_size_px;
        if (meta_.center_x_px < 0 || meta_.center_x_px > n - 1 || meta_.center_y_px < 0 || meta_.center_y_px > n - 1)
            throw InputError(fmt::format("{}: center [{}, {}] lies outside the {}x{} images (give --center)",
                                         paths_.root.string(), meta_.center_x_px, meta_.center_y_px,
                                         meta_.image_size_px, meta_.image_size_px));
    }
    if (options_.use_sectors && fs::is_regular_file(paths_.sectors(), ec)) {
        sectors_.open(paths_.sectors(), std::ios::binary);
        if (!sectors_) throw InputError(fmt::format("{}: cannot open file", paths_.sectors().string()));
        has_sectors_ = true;
    }
}

std::vector<SweepSector> PohangSource::sectors_of(std::uint64_t number) {
    std::vector<SweepSector> out;
    if (!has_sectors_) return out;
    std::uint64_t unmatched = 0;
    while (true) {
        if (!pending_sector_) {
            std::string line;
            if (!std::getline(sectors_, line)) break;
            ++sector_line_;
            pending_sector_ = parse_sweep_sector_line(line, fmt::format("{}:{}", paths_.sectors().string(),
                                                                        sector_line_),
                                                      last_sector_stamp_s_);
            if (!pending_sector_) continue;  // blank line
            last_sector_stamp_s_ = pending_sector_->stamp_s;
        }
        if (pending_sector_->number > number) break;
        if (pending_sector_->number == number) out.push_back(*pending_sector_);
        else ++unmatched;
        pending_sector_.reset();
    }
    counters_.add_other("timestamp_deg.txt lines matching no frame", unmatched);
    return out;
}

std::optional<SourceFrame> PohangSource::next() {
    if (stop_.load()) return std::nullopt;
    std::string line;
    while (true) {
        if (!std::getline(timestamps_, line)) {
            if (timestamps_.bad()) throw InputError(fmt::format("{}: read error", paths_.timestamps().string()));
            return std::nullopt;
        }
        ++line_number_;
        if (!trim(line).empty()) break;
    }
    const std::string where = fmt::format("{}:{}", paths_.timestamps().string(), line_number_);
    const std::optional<TimestampLine> entry = parse_pohang_timestamp_line(line, where, last_stamp_s_);
    last_stamp_s_ = entry->stamp_s;

    SourceFrame frame;
    frame.seq = next_seq_++;
    frame.stamp_s = entry->stamp_s;
    frame.source_index = entry->number;
    const fs::path image_path = paths_.radar_paths().image(entry->number_text);
    frame.origin = image_path.string();
    frame.meta = meta_;
    if (has_sectors_) {
        const std::vector<SweepSector> sectors = sectors_of(entry->number);
        if (!sectors.empty())
            frame.azimuth_times = azimuth_times_from_sectors(sectors, options_.sector_bins, options_.max_sector_deg);
    }
    const std::string reason = read_encoded_image(image_path, frame.encoded);
    counters_.record(frame, reason);
    return frame;
}

SourceCounters PohangSource::counters() const { return counters_.snapshot(); }

std::string PohangSource::describe() const {
    return fmt::format("Pohang directory {} ({} frames, {}x{} px at {} m/px{}, contour RCS {}{})",
                       paths_.root.string(), frame_count_, meta_.image_size_px, meta_.image_size_px,
                       meta_.resolution_m_per_px, resolution_is_default_ ? " (unconfirmed default)" : "",
                       meta_.contour_rcs == ContourRcs::Low ? "low (RCS inversion)" : "high",
                       has_sectors_ ? ", sweep sectors" : "");
}

}  // namespace lodestar::io
