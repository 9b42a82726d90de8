#include "io/formats/sequence.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "io/formats/trajectory_io.hpp"
#include "model/config.hpp"

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

constexpr std::uint32_t kMaxAzimuthBins = 1u << 20;
constexpr std::int32_t kNoAcquisition = std::numeric_limits<std::int32_t>::min();
/// Largest |base time| of an azimuth_times.bin record: year 2255 in microseconds, far from int64 overflow.
constexpr std::int64_t kMaxAzimuthBaseUs = std::int64_t{9'000'000'000} * 1'000'000;

std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos) return {};
    const auto last = s.find_last_not_of(" \t\r\n");
    return s.substr(first, last - first + 1);
}

std::string read_text(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

void put_u32(std::string& out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
void put_u64(std::string& out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
std::uint64_t get_le(const unsigned char* p, int bytes) {
    std::uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
    return v;
}

int yaml_line(const YAML::Node& node) { return node.Mark().line + 1; }

double yaml_number(const YAML::Node& node, const std::string& origin, const char* key) {
    double v = 0.0;
    try {
        if (!node.IsScalar()) throw YAML::Exception(node.Mark(), "not a scalar");
        v = node.as<double>();
    } catch (const YAML::Exception&) {
        throw InputError(fmt::format("{}:{}: {}: expected a number", origin, yaml_line(node), key));
    }
    if (!std::isfinite(v)) throw InputError(fmt::format("{}:{}: {}: not finite", origin, yaml_line(node), key));
    return v;
}

int yaml_int(const YAML::Node& node, const std::string& origin, const char* key) {
    try {
        if (!node.IsScalar()) throw YAML::Exception(node.Mark(), "not a scalar");
        return node.as<int>();
    } catch (const YAML::Exception&) {
        throw InputError(fmt::format("{}:{}: {}: expected an integer", origin, yaml_line(node), key));
    }
}

}  // namespace

bool is_sequence_dir(const fs::path& dir) {
    std::error_code ec;
    return fs::is_regular_file(SequencePaths{dir}.timestamps(), ec);
}

std::vector<std::string> parse_sequence_meta(const std::string& yaml_text, const std::string& origin,
                                             RadarMeta& meta) {
    YAML::Node root;
    try {
        root = YAML::Load(yaml_text);
    } catch (const YAML::Exception& e) {
        throw InputError(fmt::format("{}:{}: not valid YAML: {}", origin, e.mark.line + 1, e.msg));
    }
    std::vector<std::string> missing;
    if (root.IsNull()) return {"resolution", "center", "contour_rcs"};
    if (!root.IsMap()) throw InputError(fmt::format("{}:{}: expected a mapping of keys", origin, yaml_line(root)));
    bool has_resolution = false, has_center = false, has_rcs = false;
    for (const auto& item : root) {
        const std::string key = item.first.IsScalar() ? item.first.Scalar() : std::string("(not a name)");
        const YAML::Node& value = item.second;
        const int line = yaml_line(item.first);
        if (key == "resolution") {
            meta.resolution_m_per_px = yaml_number(value, origin, "resolution");
            if (meta.resolution_m_per_px <= 0)
                throw InputError(fmt::format("{}:{}: resolution must be positive (m/px)", origin, line));
            has_resolution = true;
        } else if (key == "center") {
            if (!value.IsSequence() || value.size() != 2)
                throw InputError(fmt::format("{}:{}: center: expected [x, y] (column, row)", origin, line));
            meta.center_x_px = yaml_number(value[0], origin, "center[0]");
            meta.center_y_px = yaml_number(value[1], origin, "center[1]");
            has_center = true;
        } else if (key == "orientation") {
            const std::string o = value.IsScalar() ? value.as<std::string>() : std::string();
            if (o != "head-up")
                throw InputError(fmt::format("{}:{}: orientation '{}' is not supported (expected head-up)", origin,
                                             line, o));
        } else if (key == "contour_rcs") {
            try {
                meta.contour_rcs = parse_contour_rcs(value.IsScalar() ? value.as<std::string>() : std::string());
            } catch (const std::invalid_argument& e) {
                throw InputError(fmt::format("{}:{}: {}", origin, line, e.what()));
            }
            has_rcs = true;
        } else if (key == "image_size") {
            meta.image_size_px = yaml_int(value, origin, "image_size");
            if (meta.image_size_px <= 0)
                throw InputError(fmt::format("{}:{}: image_size must be positive", origin, line));
        } else if (key == "spokes_per_revolution") {
            meta.spokes_per_revolution = yaml_int(value, origin, "spokes_per_revolution");
            if (meta.spokes_per_revolution < 0)
                throw InputError(fmt::format("{}:{}: spokes_per_revolution must not be negative", origin, line));
        } else if (key == "rotation_period") {
            meta.rotation_period_s = yaml_number(value, origin, "rotation_period");
            if (meta.rotation_period_s < 0)
                throw InputError(fmt::format("{}:{}: rotation_period must not be negative", origin, line));
        } else if (key == "azimuth_times") {
            // Informational: names the sidecar file; its presence on disk is what counts.
        } else {
            throw InputError(fmt::format("{}:{}: unknown key '{}' (expected resolution, center, orientation, "
                                         "contour_rcs, image_size, spokes_per_revolution, rotation_period, "
                                         "azimuth_times)",
                                         origin, line, key));
        }
    }
    if (!has_resolution) missing.push_back("resolution");
    if (!has_center) missing.push_back("center");
    if (!has_rcs) missing.push_back("contour_rcs");
    return missing;
}

std::string sequence_meta_to_yaml(const RadarMeta& meta) {
    std::string out = "# lodestar sequence metadata (docs/sequence-format.md)\n";
    fmt::format_to(std::back_inserter(out), "resolution: {}  # metres per pixel\n", meta.resolution_m_per_px);
    fmt::format_to(std::back_inserter(out), "center: [{}, {}]  # radar position in pixels: x = column, y = row\n",
                   meta.center_x_px, meta.center_y_px);
    out += "orientation: head-up\n";
    fmt::format_to(std::back_inserter(out), "contour_rcs: {}\n", to_string(meta.contour_rcs));
    if (meta.image_size_px > 0) fmt::format_to(std::back_inserter(out), "image_size: {}\n", meta.image_size_px);
    if (meta.spokes_per_revolution > 0)
        fmt::format_to(std::back_inserter(out), "spokes_per_revolution: {}\n", meta.spokes_per_revolution);
    if (meta.rotation_period_s > 0)
        fmt::format_to(std::back_inserter(out), "rotation_period: {}  # seconds\n", meta.rotation_period_s);
    return out;
}

std::optional<std::pair<int, int>> read_png_size(const fs::path& png) {
    std::ifstream in(png, std::ios::binary);
    if (!in) return std::nullopt;
    std::uint8_t header[26];
    if (!in.read(reinterpret_cast<char*>(header), sizeof header)) return std::nullopt;
    const auto h = parse_png_header(header, sizeof header);
    if (!h) return std::nullopt;
    return std::make_pair(h->width, h->height);
}

std::optional<TimestampLine> parse_timestamp_line(std::string_view line, const std::string& where,
                                                  std::optional<double> previous_stamp_s) {
    const std::string_view text = trim(line);
    if (text.empty()) return std::nullopt;
    const auto sep = text.find_first_of(" \t");
    if (sep == std::string_view::npos)
        throw InputError(fmt::format("{}: expected '<unix seconds>\\t<sequence number>'", where));
    const std::string_view stamp_text = text.substr(0, sep);
    const std::string_view number = trim(text.substr(sep + 1));
    double stamp = 0.0;
    const auto [ptr, ec] = std::from_chars(stamp_text.data(), stamp_text.data() + stamp_text.size(), stamp);
    if (ec != std::errc() || ptr != stamp_text.data() + stamp_text.size() || !std::isfinite(stamp))
        throw InputError(fmt::format("{}: timestamp '{}' is not a number", where, stamp_text));
    if (number.empty() || number.find_first_not_of("0123456789") != std::string_view::npos || number.size() > 18)
        throw InputError(fmt::format("{}: sequence number '{}' is not a non-negative integer", where, number));
    if (previous_stamp_s && !(stamp > *previous_stamp_s))
        throw InputError(fmt::format("{}: timestamp {} does not increase (previous {:.6f})", where, stamp_text,
                                     *previous_stamp_s));
    TimestampLine out;
    out.stamp_s = stamp;
    out.number_text = std::string(number);
    std::from_chars(number.data(), number.data() + number.size(), out.number);
    return out;
}

std::vector<TimestampLine> parse_timestamps(std::string_view text, const std::string& origin) {
    std::vector<TimestampLine> out;
    std::size_t pos = 0;
    std::uint64_t line_number = 0;
    while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos) end = text.size();
        ++line_number;
        const std::optional<double> previous =
            out.empty() ? std::nullopt : std::optional<double>(out.back().stamp_s);
        if (auto entry = parse_timestamp_line(text.substr(pos, end - pos), fmt::format("{}:{}", origin, line_number),
                                              previous))
            out.push_back(std::move(*entry));
        pos = end + 1;
    }
    return out;
}

// ---------------------------------------------------------------------------------------------------------------
// Reader

namespace {

/// Reads azimuth_times.bin record by record from any stream, alongside timestamp.txt.
struct AzimuthRecords {
    std::unique_ptr<std::istream> in_stream;
    std::istream& in;
    std::string origin;
    std::uint64_t offset = 0;
    bool has_pending = false;
    std::uint64_t pending_number = 0;
    std::int64_t pending_base_us = 0;
    std::uint32_t pending_bins = 0;
    std::uint64_t unmatched = 0;

    AzimuthRecords(std::unique_ptr<std::istream> stream, std::string name)
        : in_stream(std::move(stream)), in(*in_stream), origin(std::move(name)) {
        if (!in) throw InputError(fmt::format("{}: cannot open file", origin));
        char magic[8];
        if (!in.read(magic, 8) || std::memcmp(magic, kAzimuthTimesMagic, 8) != 0)
            throw InputError(fmt::format("{}: not an azimuth times file (expected magic '{}')", origin,
                                         kAzimuthTimesMagic));
        offset = 8;
        read_header();
    }

    void read_header() {
        unsigned char h[20];
        in.read(reinterpret_cast<char*>(h), sizeof h);
        const auto got = in.gcount();
        if (got == 0) {
            has_pending = false;
            return;
        }
        if (got != static_cast<std::streamsize>(sizeof h))
            throw InputError(fmt::format("{}: byte {}: truncated record header", origin, offset));
        pending_number = get_le(h, 8);
        pending_base_us = static_cast<std::int64_t>(get_le(h + 8, 8));
        pending_bins = static_cast<std::uint32_t>(get_le(h + 16, 4));
        if (pending_bins == 0 || pending_bins > kMaxAzimuthBins)
            throw InputError(fmt::format("{}: byte {}: implausible bin count {}", origin, offset, pending_bins));
        // The writer stores stamps rounded to the microsecond from finite UNIX times; a base this far out is
        // damage, and base + offset would overflow.
        if (pending_base_us < -kMaxAzimuthBaseUs || pending_base_us > kMaxAzimuthBaseUs)
            throw InputError(fmt::format("{}: byte {}: implausible base time {} us", origin, offset + 8,
                                         pending_base_us));
        has_pending = true;
    }

    /// The record of image `number`, when the next record is it.
    /// Records carry increasing numbers: one below `number` belongs to no frame and is skipped.
    std::optional<AzimuthTimes> take(std::uint64_t number) {
        while (has_pending && pending_number < number) {
            in.seekg(static_cast<std::streamoff>(pending_bins) * 4, std::ios::cur);
            offset += 20 + static_cast<std::uint64_t>(pending_bins) * 4;
            ++unmatched;
            read_header();
        }
        if (!has_pending || pending_number != number) return std::nullopt;
        std::vector<unsigned char> raw(static_cast<std::size_t>(pending_bins) * 4);
        if (!in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size())))
            throw InputError(fmt::format("{}: byte {}: truncated record of image {}", origin, offset + 20, number));
        AzimuthTimes t;
        t.time_s.resize(pending_bins);
        for (std::uint32_t i = 0; i < pending_bins; ++i) {
            const auto off = static_cast<std::int32_t>(static_cast<std::uint32_t>(get_le(&raw[4 * i], 4)));
            t.time_s[i] = off == kNoAcquisition ? std::numeric_limits<double>::quiet_NaN()
                                                : static_cast<double>(pending_base_us + off) / 1e6;
        }
        offset += 20 + raw.size();
        read_header();
        return t;
    }
};

}  // namespace

struct SequenceReader::AzimuthReader : AzimuthRecords {
    explicit AzimuthReader(const fs::path& path)
        : AzimuthRecords(std::make_unique<std::ifstream>(path, std::ios::binary), path.string()) {}
};

std::vector<std::optional<AzimuthTimes>> parse_azimuth_times(std::string_view bytes, const std::string& origin,
                                                             const std::vector<std::uint64_t>& numbers) {
    AzimuthRecords records(std::make_unique<std::istringstream>(std::string(bytes)), origin);
    std::vector<std::optional<AzimuthTimes>> out;
    out.reserve(numbers.size());
    for (const std::uint64_t number : numbers) out.push_back(records.take(number));
    return out;
}

SequenceReader::SequenceReader(fs::path dir, const MetaOverrides& overrides) : paths_{std::move(dir)} {
    const std::string seq_name = paths_.root.string();
    std::error_code ec;
    if (!fs::is_directory(paths_.root, ec))
        throw InputError(fmt::format("{}: sequence directory not found", seq_name));
    if (!fs::is_regular_file(paths_.timestamps(), ec))
        throw InputError(fmt::format("{}: not found (a sequence needs radar/timestamp.txt)",
                                     paths_.timestamps().string()));
    std::vector<std::string> missing = {"resolution", "center", "contour_rcs"};
    if (fs::exists(paths_.meta(), ec))
        missing = parse_sequence_meta(read_text(paths_.meta()), paths_.meta().string(), meta_);
    if (overrides.resolution_m_per_px) {
        if (!(*overrides.resolution_m_per_px > 0))
            throw InputError(fmt::format("resolution override {} must be positive", *overrides.resolution_m_per_px));
        meta_.resolution_m_per_px = *overrides.resolution_m_per_px;
        std::erase(missing, "resolution");
    }
    if (overrides.center_px) {
        meta_.center_x_px = overrides.center_px->x();
        meta_.center_y_px = overrides.center_px->y();
        std::erase(missing, "center");
    }
    if (overrides.contour_rcs) {
        meta_.contour_rcs = *overrides.contour_rcs;
        std::erase(missing, "contour_rcs");
    }
    if (overrides.spokes_per_revolution) meta_.spokes_per_revolution = *overrides.spokes_per_revolution;
    if (overrides.rotation_period_s) meta_.rotation_period_s = *overrides.rotation_period_s;
    if (!missing.empty()) {
        std::string names;
        for (const auto& m : missing) names += (names.empty() ? "" : ", ") + m;
        const bool has_meta = fs::exists(paths_.meta(), ec);
        throw InputError(fmt::format("{}: {}; radar metadata missing: {} (give them as overrides, e.g. "
                                     "--resolution, --center, --contour-rcs)",
                                     paths_.meta().string(), has_meta ? "incomplete" : "not found", names));
    }

    // One pass over timestamp.txt to count frames (no parsing), then rewind for streaming.
    timestamps_.open(paths_.timestamps(), std::ios::binary);
    if (!timestamps_) throw InputError(fmt::format("{}: cannot open file", paths_.timestamps().string()));
    std::string line;
    std::string first_number;
    while (std::getline(timestamps_, line)) {
        const std::string_view t = trim(line);
        if (t.empty()) continue;
        if (frame_count_ == 0) {
            const auto sep = t.find_last_of(" \t");
            if (sep != std::string_view::npos) first_number = std::string(trim(t.substr(sep + 1)));
        }
        ++frame_count_;
    }
    timestamps_.clear();
    timestamps_.seekg(0);

    if (meta_.image_size_px == 0 && !first_number.empty()) {
        if (const auto size = read_png_size(paths_.image(first_number))) {
            if (size->first != size->second)
                throw InputError(fmt::format("{}: image is {}x{}, expected square",
                                             paths_.image(first_number).string(), size->first, size->second));
            meta_.image_size_px = size->first;
        }
    }
    if (meta_.image_size_px > 0) {
        const double n = meta_.image_size_px;
        if (meta_.center_x_px < 0 || meta_.center_x_px > n - 1 || meta_.center_y_px < 0 || meta_.center_y_px > n - 1)
            throw InputError(fmt::format("{}: center [{}, {}] lies outside the {}x{} image", paths_.meta().string(),
                                         meta_.center_x_px, meta_.center_y_px, meta_.image_size_px,
                                         meta_.image_size_px));
    }
    if (fs::exists(paths_.azimuth_times(), ec)) azimuth_ = std::make_unique<AzimuthReader>(paths_.azimuth_times());
}

SequenceReader::~SequenceReader() = default;

std::optional<SourceFrame> SequenceReader::next() {
    if (stop_.load()) return std::nullopt;
    std::string line;
    std::string_view text;
    while (true) {
        if (!std::getline(timestamps_, line)) {
            if (timestamps_.bad())
                throw InputError(fmt::format("{}: read error", paths_.timestamps().string()));
            if (azimuth_) {
                const std::uint64_t unmatched = azimuth_->unmatched + (azimuth_->has_pending ? 1 : 0);
                azimuth_->unmatched = 0;
                azimuth_->has_pending = false;
                counters_.add_other("azimuth_times.bin records matching no frame", unmatched);
            }
            return std::nullopt;
        }
        ++line_number_;
        text = trim(line);
        if (!text.empty()) break;
    }
    const std::string where = fmt::format("{}:{}", paths_.timestamps().string(), line_number_);
    const std::optional<TimestampLine> entry = parse_timestamp_line(text, where, last_stamp_s_);
    last_stamp_s_ = entry->stamp_s;

    SourceFrame frame;
    frame.seq = next_seq_++;
    frame.stamp_s = entry->stamp_s;
    frame.source_index = entry->number;
    const fs::path image_path = paths_.image(entry->number_text);
    frame.origin = image_path.string();
    frame.meta = meta_;
    if (azimuth_) {
        if (auto t = azimuth_->take(frame.source_index)) frame.azimuth_times = std::move(*t);
    }

    const std::string reason = read_encoded_image(image_path, frame.encoded);
    counters_.record(frame, reason);
    return frame;
}

SourceCounters SequenceReader::counters() const { return counters_.snapshot(); }

std::string SequenceReader::describe() const {
    return fmt::format("sequence {} ({} frames, {}x{} px at {} m/px{})", paths_.root.string(), frame_count_,
                       meta_.image_size_px, meta_.image_size_px, meta_.resolution_m_per_px,
                       azimuth_ ? ", azimuth times" : "");
}

void SequenceReader::request_stop() { stop_.store(true); }

bool SequenceReader::has_ground_truth() const {
    std::error_code ec;
    return fs::is_regular_file(paths_.ground_truth(), ec);
}

Trajectory SequenceReader::read_ground_truth() const { return read_tum(paths_.ground_truth()); }

// ---------------------------------------------------------------------------------------------------------------
// Writer

SequenceWriter::SequenceWriter(fs::path dir, const RadarMeta& meta, SequenceWriterOptions options)
    : paths_{std::move(dir)}, meta_(meta) {
    const std::string name = paths_.root.string();
    if (!(meta.resolution_m_per_px > 0))
        throw std::invalid_argument(fmt::format("{}: sequence metadata needs a positive resolution", name));
    std::error_code ec;
    if (fs::exists(paths_.root, ec)) {
        if (!fs::is_directory(paths_.root, ec))
            throw OutputError(fmt::format("{}: exists and is not a directory", name));
        if (!fs::is_empty(paths_.root, ec)) {
            if (!options.overwrite)
                throw OutputError(fmt::format("{}: directory exists and is not empty (refusing to overwrite)", name));
            fs::remove_all(paths_.radar(), ec);
            if (ec) throw OutputError(fmt::format("{}: cannot remove: {}", paths_.radar().string(), ec.message()));
            fs::remove(paths_.ground_truth(), ec);
        }
    }
    fs::create_directories(paths_.images(), ec);
    if (ec) throw OutputError(fmt::format("{}: cannot create directory: {}", paths_.images().string(), ec.message()));
    timestamps_ = std::make_unique<AtomicOutputFile>(paths_.timestamps());
}

SequenceWriter::~SequenceWriter() {
    if (finished_) return;
    try {
        finish();
    } catch (...) {
        // A destructor must not throw; finish() explicitly to see the error.
    }
}

void SequenceWriter::write(const RadarFrame& frame) {
    if (finished_) throw std::logic_error("SequenceWriter::write after finish()");
    const std::string number = fmt::format("{:06d}", frame.source_index);
    const std::string what = fmt::format("{}: frame {}", paths_.root.string(), number);
    if (frame.image.empty() || frame.image.type() != CV_8UC1 || frame.image.rows != frame.image.cols)
        throw std::invalid_argument(fmt::format("{}: image must be CV_8UC1 and square", what));
    if (meta_.image_size_px == 0) meta_.image_size_px = frame.image.rows;
    if (frames_written_ == 0) {
        const double n = meta_.image_size_px;
        if (meta_.center_x_px < 0 || meta_.center_x_px > n - 1 || meta_.center_y_px < 0 || meta_.center_y_px > n - 1)
            throw std::invalid_argument(fmt::format("{}: center [{}, {}] lies outside the {}x{} image", what,
                                                    meta_.center_x_px, meta_.center_y_px, n, n));
    }
    if (frame.image.rows != meta_.image_size_px)
        throw std::invalid_argument(fmt::format("{}: image is {}x{}, the sequence is {}x{}", what, frame.image.cols,
                                                frame.image.rows, meta_.image_size_px, meta_.image_size_px));
    if (!std::isfinite(frame.stamp_s)) throw std::invalid_argument(fmt::format("{}: stamp is not finite", what));
    const std::int64_t stamp_us = std::llround(frame.stamp_s * 1e6);
    if (last_stamp_us_ && stamp_us <= *last_stamp_us_)
        throw std::invalid_argument(fmt::format("{}: stamp {:.6f} does not increase (to the microsecond)", what,
                                                frame.stamp_s));
    if (frames_written_ > 0 && frame.source_index <= last_source_index_)
        throw std::invalid_argument(fmt::format("{}: source_index does not increase", what));

    std::vector<std::uint8_t> png;
    if (!cv::imencode(".png", frame.image, png))
        throw OutputError(fmt::format("{}: PNG encoding failed", what));
    write_file_atomic(paths_.image(number),
                      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));

    if (!frame.azimuth_times.empty()) {
        const auto& t = frame.azimuth_times.time_s;
        if (t.size() > kMaxAzimuthBins)
            throw std::invalid_argument(fmt::format("{}: {} azimuth bins is too many", what, t.size()));
        std::string record;
        record.reserve(20 + 4 * t.size());
        put_u64(record, frame.source_index);
        put_u64(record, static_cast<std::uint64_t>(stamp_us));
        put_u32(record, static_cast<std::uint32_t>(t.size()));
        for (double v : t) {
            std::int32_t off = kNoAcquisition;
            if (std::isfinite(v)) {
                const std::int64_t d = std::llround(v * 1e6) - stamp_us;
                if (d <= kNoAcquisition || d > std::numeric_limits<std::int32_t>::max())
                    throw std::invalid_argument(
                        fmt::format("{}: azimuth time {:.6f} too far from the stamp", what, v));
                off = static_cast<std::int32_t>(d);
            }
            put_u32(record, static_cast<std::uint32_t>(off));
        }
        if (!azimuth_) {
            azimuth_ = std::make_unique<AtomicOutputFile>(paths_.azimuth_times());
            azimuth_->write(kAzimuthTimesMagic, 8);
        }
        azimuth_->write(record.data(), record.size());
    }
    timestamps_->stream() << fmt::format("{:.6f}\t{}\n", static_cast<double>(stamp_us) / 1e6, number);
    last_stamp_us_ = stamp_us;
    last_source_index_ = frame.source_index;
    ++frames_written_;
}

void SequenceWriter::write_ground_truth(const Trajectory& trajectory) { write_tum(paths_.ground_truth(), trajectory); }

void SequenceWriter::finish() {
    if (finished_) return;
    finished_ = true;
    write_file_atomic(paths_.meta(), sequence_meta_to_yaml(meta_));
    if (azimuth_) azimuth_->commit();
    timestamps_->commit();
}

}  // namespace lodestar::io
