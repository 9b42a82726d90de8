#include "io/formats/oxford.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <iterator>
#include <limits>
#include <numbers>
#include <opencv2/imgcodecs.hpp>

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

constexpr int kMetadataColumns = 11;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

double wrap_0_2pi(double a) {
    a = std::fmod(a, kTwoPi);
    return a < 0 ? a + kTwoPi : a;
}

std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos) return {};
    const auto last = s.find_last_not_of(" \t\r\n");
    return s.substr(first, last - first + 1);
}

}  // namespace

OxfordPolarScan decode_oxford_polar(const cv::Mat& raw, const std::string& origin, const OxfordPolarOptions& options) {
    if (options.encoder_size <= 0 || !(options.range_resolution_m > 0))
        throw std::invalid_argument("Oxford polar options: encoder_size and range_resolution_m must be positive");
    if (raw.empty()) throw InputError(fmt::format("{}: no image data", origin));
    if (raw.type() != CV_8UC1)
        throw InputError(fmt::format("{}: polar scan is not 8-bit single-channel (OpenCV type {})", origin,
                                     raw.type()));
    if (raw.cols <= kMetadataColumns + 1)
        throw InputError(fmt::format("{}: polar scan is {} columns wide; expected {} metadata columns and range bins",
                                     origin, raw.cols, kMetadataColumns));
    const int bins = raw.cols - kMetadataColumns;
    if (options.expected_bins > 0 && bins != options.expected_bins)
        throw InputError(fmt::format("{}: polar scan is {} columns wide, expected {} ({} + {} bins)", origin,
                                     raw.cols, kMetadataColumns + options.expected_bins, kMetadataColumns,
                                     options.expected_bins));
    OxfordPolarScan scan;
    scan.range_resolution_m = options.range_resolution_m;
    const int rows = raw.rows;
    scan.spoke_time_s.resize(rows);
    scan.spoke_azimuth_rad.resize(rows);
    scan.valid.resize(rows);
    scan.encoder.resize(rows);
    // The unit of the stamps (µs for Oxford and Boreas, ns for MulRan) is detected from the first row.
    double ticks_per_second = 0.0;
    std::int64_t previous = 0;
    for (int r = 0; r < rows; ++r) {
        const std::uint8_t* p = raw.ptr<std::uint8_t>(r);
        std::uint64_t t = 0;
        for (int i = 7; i >= 0; --i) t = (t << 8) | p[i];
        const auto stamp = static_cast<std::int64_t>(t);
        const int encoder = p[8] | (p[9] << 8);
        if (r == 0) ticks_per_second = std::abs(static_cast<double>(stamp)) > 1e17 ? 1e9 : 1e6;
        if (stamp <= 0)
            throw InputError(fmt::format("{}: row {}: time stamp {} is not a positive UNIX time", origin, r, stamp));
        if (r > 0 && stamp < previous)
            throw InputError(fmt::format("{}: row {}: spoke time {} goes backwards (previous {})", origin, r, stamp,
                                         previous));
        if (encoder >= options.encoder_size)
            throw InputError(fmt::format("{}: row {}: encoder count {} outside [0, {})", origin, r, encoder,
                                         options.encoder_size));
        previous = stamp;
        scan.spoke_time_s[r] = static_cast<double>(stamp) / ticks_per_second;
        scan.encoder[r] = encoder;
        // Oxford: azimuth = encoder / encoder_size * 2 pi, clockwise from forward; lodestar counts counter-clockwise.
        scan.spoke_azimuth_rad[r] = wrap_0_2pi(-kTwoPi * encoder / options.encoder_size);
        scan.valid[r] = p[10] == 255;
    }
    scan.power = raw.colRange(kMetadataColumns, raw.cols).clone();
    (void)bins;
    return scan;
}

OxfordPolarScan decode_oxford_polar_png(const std::uint8_t* data, std::size_t size, const std::string& origin,
                                        const OxfordPolarOptions& options) {
    // The header first, so that a hostile file cannot make the decoder claim gigabytes.
    const auto header = parse_png_header(data, size);
    if (!header) throw InputError(fmt::format("{}: not a readable PNG (truncated or corrupt?)", origin));
    if (header->colour_type != 0 || header->bit_depth != 8)
        throw InputError(fmt::format("{}: polar scan is not 8-bit single-channel (PNG bit depth {}, colour type {})",
                                     origin, header->bit_depth, header->colour_type));
    if (header->width <= 0 || header->height <= 0 || header->width > kMaxOxfordPolarColumns ||
        header->height > kMaxOxfordPolarRows)
        throw InputError(fmt::format("{}: polar scan is {}x{} pixels, outside 1..{} columns and 1..{} rows", origin,
                                     header->width, header->height, kMaxOxfordPolarColumns, kMaxOxfordPolarRows));
    if (size > static_cast<std::size_t>(std::numeric_limits<int>::max()))
        throw InputError(fmt::format("{}: file too large", origin));
    if (const auto damaged = png_chunk_layout_error(data, size))
        throw InputError(fmt::format("{}: {}", origin, *damaged));
    const cv::Mat buffer(1, static_cast<int>(size), CV_8UC1, const_cast<std::uint8_t*>(data));
    cv::Mat raw;
    try {
        raw = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
        throw InputError(fmt::format("{}: cannot decode PNG: {}", origin, e.what()));
    }
    if (raw.empty()) throw InputError(fmt::format("{}: not a readable PNG (truncated or corrupt?)", origin));
    return decode_oxford_polar(raw, origin, options);
}

OxfordPolarScan read_oxford_polar(const fs::path& path, const OxfordPolarOptions& options) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) throw InputError(fmt::format("{}: file not found", path.string()));
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(fmt::format("{}: read error", path.string()));
    return decode_oxford_polar_png(bytes.data(), bytes.size(), path.string(), options);
}

ScanConverter OxfordScanGrid::make_converter(const OxfordPolarScan& scan, const OxfordSourceOptions& options,
                                             const std::string& origin) {
    const int rows = static_cast<int>(scan.encoder.size());
    if (rows < 2) throw InputError(fmt::format("{}: fewer than 2 spokes", origin));
    // The azimuth grid: the median encoder step between consecutive rows gives the spoke count.
    const int e = options.polar.encoder_size;
    std::vector<int> steps;
    for (int r = 1; r < rows; ++r) steps.push_back(((scan.encoder[r] - scan.encoder[r - 1]) % e + e) % e);
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    const int step = steps[steps.size() / 2];
    if (step <= 0) throw InputError(fmt::format("{}: encoder counts do not advance", origin));
    PolarGeometry polar;
    polar.spokes = static_cast<int>(std::lround(static_cast<double>(e) / step));
    polar.samples = scan.power.cols;
    polar.range_step_m = options.polar.range_resolution_m;
    polar.first_sample_range_m = 0.5 * options.polar.range_resolution_m;  // bin centres (dev-kit convention)
    polar.direction = -1;
    polar.azimuth_offset_rad = wrap_0_2pi(-kTwoPi * (scan.encoder[0] % step) / e);
    double resolution = options.cartesian_resolution_m_per_px;
    if (resolution <= 0) resolution = polar.max_range_m() / ((options.cartesian_size_px - 1) / 2.0);
    return ScanConverter(polar, options.cartesian_size_px, resolution);
}

OxfordScanGrid::OxfordScanGrid(const OxfordPolarScan& first, const OxfordSourceOptions& options,
                               const std::string& origin)
    : converter_(make_converter(first, options, origin)) {
    meta_ = converter_.meta();
    meta_.contour_rcs = options.contour_rcs;
    const auto rows = static_cast<double>(first.spoke_time_s.size());
    const double span = first.spoke_time_s.back() - first.spoke_time_s.front();
    if (span > 0) meta_.rotation_period_s = span * rows / (rows - 1.0);
}

OxfordScanGrid::Counts OxfordScanGrid::convert(const OxfordPolarScan& scan, SourceFrame& frame) const {
    const PolarGeometry& polar = converter_.polar();
    cv::Mat grid(polar.spokes, polar.samples, CV_8UC1, cv::Scalar(0));
    std::vector<double> times(polar.spokes, std::numeric_limits<double>::quiet_NaN());
    Counts counts;
    for (std::size_t r = 0; r < scan.spoke_azimuth_rad.size(); ++r) {
        const int j = polar.spoke_of(scan.spoke_azimuth_rad[r]);
        if (!std::isnan(times[j])) {
            ++counts.duplicate_spokes;
            continue;
        }
        times[j] = scan.spoke_time_s[r];
        scan.power.row(static_cast<int>(r)).copyTo(grid.row(j));
    }
    counts.missing_spokes = static_cast<std::uint64_t>(
        std::count_if(times.begin(), times.end(), [](double t) { return std::isnan(t); }));
    converter_.convert(grid, frame.image);
    frame.azimuth_times = converter_.azimuth_times(times);
    return counts;
}

bool is_oxford_dir(const fs::path& dir) {
    std::error_code ec;
    return fs::is_regular_file(dir / "radar.timestamps", ec) && fs::is_directory(dir / "radar", ec);
}

const char* to_string(PolarLayout layout) {
    switch (layout) {
        case PolarLayout::Oxford: return "Oxford Radar RobotCar";
        case PolarLayout::Boreas: return "Boreas";
        case PolarLayout::MulRan: return "MulRan (polar_oxford_form)";
    }
    return "?";
}

double layout_range_resolution_m(PolarLayout layout, double first_stamp_s, double oxford_default) {
    switch (layout) {
        case PolarLayout::Oxford: return oxford_default;
        case PolarLayout::Boreas: return first_stamp_s < 1632182400.0 ? 0.0596 : 0.04381;
        case PolarLayout::MulRan: return 0.05952;
    }
    return oxford_default;
}

namespace {

/// The stem of a scan PNG named by a stamp: digits only, 16 (µs) or 19 (ns) of them; empty otherwise.
std::string stamp_stem(const fs::path& file) {
    if (file.extension() != ".png") return {};
    const std::string stem = file.stem().string();
    if (stem.size() != 16 && stem.size() != 19) return {};
    for (char c : stem)
        if (c < '0' || c > '9') return {};
    return stem;
}

/// The folder of scan PNGs of a Boreas or MulRan directory and the length of their stems; empty when none.
std::optional<std::pair<fs::path, std::size_t>> listed_scans_dir(const fs::path& dir) {
    std::error_code ec;
    if (fs::is_regular_file(dir / "radar" / "timestamp.txt", ec)) return std::nullopt;  // a sequence
    for (const fs::path& candidate : {dir / "radar", dir}) {
        if (!fs::is_directory(candidate, ec)) continue;
        for (const auto& entry : fs::directory_iterator(candidate, ec)) {
            const std::string stem = stamp_stem(entry.path());
            if (!stem.empty() && entry.is_regular_file(ec)) return std::make_pair(candidate, stem.size());
        }
    }
    return std::nullopt;
}

}  // namespace

std::optional<PolarLayout> polar_layout_of(const fs::path& dir) {
    if (is_oxford_dir(dir)) return PolarLayout::Oxford;
    const auto listed = listed_scans_dir(dir);
    if (!listed) return std::nullopt;
    return listed->second == 19 ? PolarLayout::MulRan : PolarLayout::Boreas;
}

OxfordSource::OxfordSource(fs::path dir, const OxfordSourceOptions& options)
    : dir_(std::move(dir)), options_(options) {
    if (options.cartesian_size_px <= 0 || options.cartesian_resolution_m_per_px < 0)
        throw std::invalid_argument("OxfordSource: Cartesian size must be positive and resolution not negative");
    const std::optional<PolarLayout> layout = polar_layout_of(dir_);
    if (!layout)
        throw InputError(fmt::format("{}: neither radar.timestamps with radar/ nor PNG scans named by their stamps",
                                     dir_.string()));
    layout_ = *layout;
    if (layout_ == PolarLayout::Oxford) {
        scans_dir_ = dir_ / "radar";
        const fs::path timestamps = dir_ / "radar.timestamps";
        timestamps_.open(timestamps, std::ios::binary);
        if (!timestamps_) throw InputError(fmt::format("{}: cannot open file", timestamps.string()));
        std::string line;
        while (std::getline(timestamps_, line))
            if (!trim(line).empty()) ++frame_count_;
        timestamps_.clear();
        timestamps_.seekg(0);
    } else {
        const auto [scans, digits] = *listed_scans_dir(dir_);
        scans_dir_ = scans;
        ticks_per_second_ = digits == 19 ? 1e9 : 1e6;
        std::error_code ec;
        for (const auto& file : fs::directory_iterator(scans_dir_, ec)) {
            const std::string stem = stamp_stem(file.path());
            if (stem.size() != digits) continue;
            Entry e;
            e.name = stem;
            std::from_chars(stem.data(), stem.data() + stem.size(), e.stamp);
            listed_.push_back(std::move(e));
        }
        if (ec) throw InputError(fmt::format("{}: cannot list: {}", scans_dir_.string(), ec.message()));
        std::sort(listed_.begin(), listed_.end(), [](const Entry& a, const Entry& b) { return a.stamp < b.stamp; });
        frame_count_ = listed_.size();
    }

    first_entry_ = read_entry();
    if (!first_entry_) throw InputError(fmt::format("{}: no scans listed", dir_.string()));
    options_.polar.range_resolution_m =
        options_.range_resolution_m
            ? *options_.range_resolution_m
            : layout_range_resolution_m(layout_, static_cast<double>(first_entry_->stamp) / ticks_per_second_,
                                        options_.polar.range_resolution_m);
    if (!(options_.polar.range_resolution_m > 0.0))
        throw std::invalid_argument("OxfordSource: range resolution must be positive");
    const fs::path first_png = scans_dir_ / (first_entry_->name + ".png");
    first_scan_ = read_oxford_polar(first_png, options_.polar);
    bins_ = first_scan_->power.cols;
    options_.polar.expected_bins = bins_;
    grid_ = std::make_unique<OxfordScanGrid>(*first_scan_, options_, first_png.string());
    meta_ = grid_->meta();
}

OxfordSource::~OxfordSource() = default;

std::optional<OxfordSource::Entry> OxfordSource::read_entry() {
    if (layout_ != PolarLayout::Oxford) {
        if (next_listed_ >= listed_.size()) return std::nullopt;
        return listed_[next_listed_++];  // distinct names, sorted: the stamps increase
    }
    std::string line;
    std::string_view text;
    while (true) {
        if (!std::getline(timestamps_, line)) return std::nullopt;
        ++line_number_;
        text = trim(line);
        if (!text.empty()) break;
    }
    const std::string where = fmt::format("{}:{}", (dir_ / "radar.timestamps").string(), line_number_);
    const auto sep = text.find_first_of(" \t");
    const std::string_view stamp_text = text.substr(0, sep);
    Entry entry;
    const auto [ptr, ec] = std::from_chars(stamp_text.data(), stamp_text.data() + stamp_text.size(), entry.stamp);
    if (ec != std::errc() || ptr != stamp_text.data() + stamp_text.size() || entry.stamp <= 0)
        throw InputError(fmt::format("{}: time stamp '{}' is not a positive integer (microseconds)", where,
                                     stamp_text));
    entry.name = std::to_string(entry.stamp);
    if (sep != std::string_view::npos) {
        const std::string_view flag = trim(text.substr(sep + 1));
        if (flag != "0" && flag != "1")
            throw InputError(fmt::format("{}: valid flag '{}' is not 0 or 1", where, flag));
        entry.valid = flag == "1";
    }
    if (last_stamp_ && entry.stamp <= *last_stamp_)
        throw InputError(fmt::format("{}: time stamp {} does not increase (previous {})", where, entry.stamp,
                                     *last_stamp_));
    last_stamp_ = entry.stamp;
    return entry;
}

void count_conversion(SourceCounterBook& counters, const OxfordScanGrid::Counts& counts) {
    counters.add_other("duplicate spokes", counts.duplicate_spokes);
    counters.add_other("missing spokes", counts.missing_spokes);
    counters.read();
}

SourceFrame OxfordSource::convert(const OxfordPolarScan& scan, SourceFrame frame) {
    const OxfordScanGrid::Counts counts = grid_->convert(scan, frame);
    count_conversion(counters_, counts);
    return frame;
}

std::optional<SourceFrame> OxfordSource::next() {
    if (stop_.load()) return std::nullopt;
    std::optional<Entry> entry;
    std::optional<OxfordPolarScan> scan;
    if (first_entry_) {
        entry = first_entry_;
        scan = std::move(first_scan_);
        first_entry_.reset();
        first_scan_.reset();
    } else {
        entry = read_entry();
        if (!entry) return std::nullopt;
    }
    SourceFrame frame;
    frame.seq = next_seq_++;
    frame.source_index = frame.seq;  // position of the scan in radar.timestamps (or in name order)
    // Whole seconds plus the fraction: the same double for a stamp in µs and in ns.
    const auto ticks = static_cast<std::int64_t>(ticks_per_second_);
    frame.stamp_s = static_cast<double>(entry->stamp / ticks) +
                    static_cast<double>(entry->stamp % ticks) / ticks_per_second_;
    const fs::path png = scans_dir_ / (entry->name + ".png");
    frame.origin = png.string();
    frame.meta = meta_;
    auto skip = [&](const std::string& reason, const std::string& detail) {
        counters_.skip(frame, reason, detail);
        return frame;
    };
    if (!entry->valid) return skip("marked invalid in radar.timestamps", "marked invalid in radar.timestamps");
    if (!scan) {
        std::error_code ec;
        if (!fs::is_regular_file(png, ec)) return skip("file not found", "file not found");
        try {
            scan = read_oxford_polar(png, options_.polar);
        } catch (const InputError& e) {
            // The message already names the file; keep only what follows it.
            std::string what = e.what();
            const std::string prefix = frame.origin + ": ";
            if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
            return skip("malformed scan", what);
        }
    }
    return convert(*scan, std::move(frame));
}

SourceCounters OxfordSource::counters() const { return counters_.snapshot(); }

std::string OxfordSource::describe() const {
    const PolarGeometry& p = grid_->polar();
    return fmt::format("{} polar scans {} ({} scans, {} spokes x {} bins at {} m/bin -> {}x{} px at {:.4f} m/px)",
                       to_string(layout_), dir_.string(), frame_count_, p.spokes, p.samples, p.range_step_m, meta_.image_size_px,
                       meta_.image_size_px, meta_.resolution_m_per_px);
}

}  // namespace lodestar::io
