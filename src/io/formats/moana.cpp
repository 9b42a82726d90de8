#include "io/formats/moana.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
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

std::optional<double> to_number(std::string_view text) {
    text = trim(text);
    double v = 0.0;
    if (text.empty()) return std::nullopt;
    const char* begin = text.data();
    if (*begin == '+') ++begin;
    const auto [ptr, ec] = std::from_chars(begin, text.data() + text.size(), v);
    if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

/// Digits only (no sign, no blanks), at most 19 of them and below 2^63.
std::optional<std::int64_t> digits_to_int64(std::string_view text) {
    if (text.empty() || text.size() > 19 || text.find_first_not_of("0123456789") != std::string_view::npos)
        return std::nullopt;
    std::int64_t v = 0;
    const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
    return v;
}

double ns_to_seconds(std::int64_t ns) {
    return static_cast<double>(ns / 1'000'000'000) + static_cast<double>(ns % 1'000'000'000) * 1e-9;
}

}  // namespace

MoanaRadar parse_moana_radar(const std::string& text) {
    if (text == "x-band" || text == "x") return MoanaRadar::XBand;
    if (text == "w-band" || text == "w") return MoanaRadar::WBand;
    throw std::invalid_argument(fmt::format("unknown MOANA radar '{}' (expected x-band or w-band)", text));
}

const char* to_string(MoanaRadar radar) { return radar == MoanaRadar::XBand ? "x-band" : "w-band"; }

bool is_moana_dir(const fs::path& dir) {
    std::error_code ec;
    const MoanaPaths p{dir};
    return fs::is_directory(p.radar_dir(MoanaRadar::XBand), ec) || fs::is_directory(p.radar_dir(MoanaRadar::WBand), ec);
}

std::optional<std::int64_t> parse_moana_image_name(std::string_view name) {
    if (name.size() < 5 || name.substr(name.size() - 4) != ".png") return std::nullopt;
    return digits_to_int64(name.substr(0, name.size() - 4));  // the name exactly: no blanks around the digits
}

std::vector<MoanaFix> parse_moana_gnss(std::string_view text, const std::string& origin) {
    std::vector<MoanaFix> out;
    std::size_t pos = 0;
    std::uint64_t number = 0;
    while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos) end = text.size();
        ++number;
        const std::string_view line = trim(text.substr(pos, end - pos));
        pos = end + 1;
        if (line.empty() || line[0] == '#') continue;
        const std::string where = fmt::format("{}:{}", origin, number);
        std::vector<std::string_view> f;
        std::size_t at = 0;
        while (true) {
            const std::size_t comma = line.find(',', at);
            f.push_back(line.substr(at, comma == std::string_view::npos ? std::string_view::npos : comma - at));
            if (comma == std::string_view::npos) break;
            at = comma + 1;
        }
        if (f.size() != 13)
            throw InputError(fmt::format("{}: expected 13 comma-separated values (nanoseconds, latitude, longitude, "
                                         "altitude, 9 covariance values), found {}",
                                         where, f.size()));
        const auto ns = digits_to_int64(trim(f[0]));
        if (!ns) throw InputError(fmt::format("{}: time '{}' is not a count of nanoseconds", where, trim(f[0])));
        MoanaFix fix;
        fix.stamp_s = ns_to_seconds(*ns);
        const char* names[] = {"latitude", "longitude", "altitude"};
        double v[3];
        for (int i = 0; i < 3; ++i) {
            const auto x = to_number(f[i + 1]);
            if (!x) throw InputError(fmt::format("{}: {} '{}' is not a number", where, names[i], trim(f[i + 1])));
            v[i] = *x;
        }
        for (std::size_t i = 4; i < 13; ++i)
            if (!to_number(f[i]))
                throw InputError(fmt::format("{}: covariance value {} '{}' is not a number", where, i - 3, trim(f[i])));
        if (std::abs(v[0]) > 90.0 || std::abs(v[1]) > 180.0)
            throw InputError(fmt::format("{}: latitude {} / longitude {} is not a position in degrees", where, v[0],
                                         v[1]));
        fix.position = {v[0], v[1], v[2]};
        if (!out.empty() && !(fix.stamp_s > out.back().stamp_s))
            throw InputError(fmt::format("{}: time {} does not increase", where, trim(f[0])));
        out.push_back(fix);
    }
    return out;
}

Trajectory moana_ground_truth(const std::vector<MoanaFix>& fixes, const MoanaOptions& options,
                              std::optional<LocalTangentFrame>& frame) {
    Trajectory out;
    if (fixes.empty()) return out;
    // The first fix on the ellipsoid (height 0): the plane then measures distances at sea level, whatever the
    // antenna height.
    const GeodeticPoint first{fixes.front().position.latitude_deg, fixes.front().position.longitude_deg, 0.0};
    if (!frame) frame.emplace(options.origin.value_or(first));
    std::vector<Eigen::Vector2d> en;
    en.reserve(fixes.size());
    for (const MoanaFix& f : fixes) en.push_back(frame->to_local(f.position));
    // Course over ground: from the latest fix at least `b` behind to the first at least `b` ahead (one-sided at
    // the ends); searched within a bounded window so that the cost stays linear.
    const double b = options.course_baseline_m;
    constexpr std::size_t kWindow = 200;
    std::vector<std::optional<double>> course(fixes.size());
    for (std::size_t k = 0; k < fixes.size(); ++k) {
        std::size_t back = k, ahead = k;
        for (std::size_t i = k; i-- > 0 && k - i <= kWindow;)
            if ((en[k] - en[i]).norm() >= b) {
                back = i;
                break;
            }
        for (std::size_t j = k + 1; j < fixes.size() && j - k <= kWindow; ++j)
            if ((en[j] - en[k]).norm() >= b) {
                ahead = j;
                break;
            }
        const Eigen::Vector2d d = en[ahead] - en[back];
        if (back != ahead && d.norm() >= b) course[k] = std::atan2(d.y(), d.x());
    }
    // Where the vessel did not move far enough, the last course (or the first known one, before it).
    std::optional<double> last;
    for (const auto& c : course)
        if (c) {
            last = c;
            break;
        }
    for (std::size_t k = 0; k < fixes.size(); ++k) {
        if (course[k]) last = course[k];
        out.push_back({fixes[k].stamp_s, {en[k].x(), en[k].y(), last.value_or(0.0)}});
    }
    return out;
}

std::optional<Trajectory> read_moana_ground_truth(const fs::path& dir, const MoanaOptions& options) {
    const fs::path path = options.gnss_file.is_absolute() ? options.gnss_file : dir / options.gnss_file;
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) return std::nullopt;
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
    std::ostringstream ss;
    ss << in.rdbuf();
    std::optional<LocalTangentFrame> frame;
    return moana_ground_truth(parse_moana_gnss(ss.str(), path.string()), options, frame);
}

MoanaSource::MoanaSource(fs::path dir, const MoanaOptions& options, const MetaOverrides& overrides)
    : paths_{std::move(dir)} {
    std::error_code ec;
    if (!is_moana_dir(paths_.root))
        throw InputError(fmt::format("{}: not a MOANA sequence (expected sensor_data/X_band_radar or "
                                     "sensor_data/W_band_radar)",
                                     paths_.root.string()));
    radar_ = options.radar.value_or(fs::is_directory(paths_.radar_dir(MoanaRadar::XBand), ec) ? MoanaRadar::XBand
                                                                                               : MoanaRadar::WBand);
    const fs::path radar_dir = paths_.radar_dir(radar_);
    if (!fs::is_directory(radar_dir, ec))
        throw InputError(fmt::format("{}: not found (the {} radar was chosen)", radar_dir.string(), to_string(radar_)));
    std::uint64_t ignored = 0;
    for (const auto& entry : fs::directory_iterator(radar_dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (const auto ns = parse_moana_image_name(name); ns && entry.is_regular_file(ec))
            images_.emplace_back(*ns, name);
        else
            ++ignored;
    }
    if (ec) throw InputError(fmt::format("{}: cannot list: {}", radar_dir.string(), ec.message()));
    std::sort(images_.begin(), images_.end());
    for (std::size_t i = 1; i < images_.size(); ++i)
        if (images_[i].first == images_[i - 1].first)
            throw InputError(fmt::format("{}: {} and {} have the same time stamp", radar_dir.string(),
                                         images_[i - 1].second, images_[i].second));
    counters_.add_other("files not named <ns>.png (ignored)", ignored);
    if (!images_.empty()) {
        const fs::path first = radar_dir / images_.front().second;
        const auto size = read_png_size(first);
        if (!size) throw InputError(fmt::format("{}: not a PNG image", first.string()));
        if (size->first != size->second)
            throw InputError(fmt::format("{}: image is {}x{}, expected square (Cartesian)", first.string(),
                                         size->first, size->second));
        meta_.image_size_px = size->first;
    }
    const double half = meta_.image_size_px > 0 ? meta_.image_size_px / 2.0 : 0.0;
    std::optional<double> resolution = overrides.resolution_m_per_px;
    if (!resolution && options.range_m) {
        if (!(*options.range_m > 0))
            throw InputError(fmt::format("MOANA range {} m must be positive", *options.range_m));
        if (half > 0) resolution = *options.range_m / half;
    }
    if (!resolution)
        resolution = radar_ == MoanaRadar::XBand ? std::optional<double>(options.x_band_resolution_m_per_px)
                                                 : options.w_band_resolution_m_per_px;
    if (!resolution)
        throw InputError(fmt::format("{}: the W-band resolution is not known: give --resolution (m/px) or "
                                     "--moana-range (m)",
                                     radar_dir.string()));
    if (!(*resolution > 0))
        throw InputError(fmt::format("{}: resolution {} m/px must be positive", radar_dir.string(), *resolution));
    meta_.resolution_m_per_px = *resolution;
    const Eigen::Vector2d center =
        overrides.center_px.value_or(Eigen::Vector2d((meta_.image_size_px - 1) / 2.0, (meta_.image_size_px - 1) / 2.0));
    meta_.center_x_px = center.x();
    meta_.center_y_px = center.y();
    meta_.contour_rcs = overrides.contour_rcs.value_or(options.contour_rcs);
    meta_.spokes_per_revolution = overrides.spokes_per_revolution.value_or(0);
    meta_.rotation_period_s = overrides.rotation_period_s.value_or(0.0);
    if (meta_.image_size_px > 0) {
        const double n = meta_.image_size_px;
        if (meta_.center_x_px < 0 || meta_.center_x_px > n - 1 || meta_.center_y_px < 0 || meta_.center_y_px > n - 1)
            throw InputError(fmt::format("{}: center [{}, {}] lies outside the {}x{} images", radar_dir.string(),
                                         meta_.center_x_px, meta_.center_y_px, meta_.image_size_px,
                                         meta_.image_size_px));
    }
}

std::optional<SourceFrame> MoanaSource::next() {
    if (stop_.load() || next_ >= images_.size()) return std::nullopt;
    const auto& [ns, name] = images_[next_];
    SourceFrame frame;
    frame.seq = next_;
    frame.source_index = next_;
    ++next_;
    frame.stamp_s = ns_to_seconds(ns);
    const fs::path path = paths_.radar_dir(radar_) / name;
    frame.origin = path.string();
    frame.meta = meta_;
    const std::string reason = read_encoded_image(path, frame.encoded);
    counters_.record(frame, reason);
    return frame;
}

SourceCounters MoanaSource::counters() const { return counters_.snapshot(); }

std::string MoanaSource::describe() const {
    return fmt::format("MOANA {} radar in {} ({} frames, {}x{} px at {} m/px, range {} m)", to_string(radar_),
                       paths_.root.string(), images_.size(), meta_.image_size_px, meta_.image_size_px,
                       meta_.resolution_m_per_px, meta_.resolution_m_per_px * meta_.image_size_px / 2.0);
}

}  // namespace lodestar::io
