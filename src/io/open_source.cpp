#include "io/open_source.hpp"

#include <fmt/format.h>

#include "io/net/pcap_source.hpp"

#include <mutex>

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

/// A stream URI, or a file that starts like a pcap / pcapng capture, plain or gzipped (or is named like a gzipped
/// one, so that a damaged one is refused by the capture reader with its reason).
bool is_stream_input(const std::string& input) {
    for (const char* scheme : {"navico", "tcp", "pcap"})
        if (input.rfind(std::string(scheme) + "://", 0) == 0) return true;
    std::error_code ec;
    if (!fs::is_regular_file(input, ec)) return false;
    if (input.size() > 8 && (input.ends_with(".pcap.gz") || input.ends_with(".pcapng.gz"))) return true;
    return looks_like_pcap(input);
}

std::vector<SourceKind> builtin_source_kinds() {
    std::vector<SourceKind> kinds;
    // Before "sequence": a Pohang directory has radar/timestamp.txt too, but no meta.yaml.
    kinds.push_back({"pohang",
                     "a Pohang Canal Dataset directory: radar/timestamp.txt and radar/images/, no meta.yaml "
                     "(docs/inputs.md)",
                     [](const std::string& input) { return is_pohang_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<PohangSource>(input, options.pohang, options.meta);
                     },
                     "pohang"});
    kinds.push_back({"sequence",
                     "a sequence directory with radar/timestamp.txt and radar/meta.yaml (docs/sequence-format.md)",
                     [](const std::string& input) { return is_sequence_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<SequenceReader>(input, options.meta);
                     },
                     ""});
    kinds.push_back({"moana", "a MOANA sequence with sensor_data/X_band_radar or W_band_radar/<ns>.png",
                     [](const std::string& input) { return is_moana_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<MoanaSource>(input, options.moana, options.meta);
                     },
                     ""});
    kinds.push_back({"oxford", "an Oxford Radar RobotCar directory with radar.timestamps and radar/<µs>.png",
                     [](const std::string& input) { return is_oxford_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<OxfordSource>(input, options.oxford);
                     },
                     "oxford"});
    kinds.push_back({"navtech-polar",
                     "a Boreas radar/<µs>.png or MulRan polar_oxford_form <ns>.png directory of Navtech polar scans",
                     [](const std::string& input) {
                         const auto layout = polar_layout_of(input);
                         return layout && *layout != PolarLayout::Oxford;
                     },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<OxfordSource>(input, options.oxford);
                     },
                     "oxford"});
    // A ROS1 bag (docs/input-rosbag.md); the polar kind first, for its preset, when every image topic is polar.
    auto open_rosbag = [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
        return std::make_unique<RosbagSource>(input, options.rosbag, options.meta, options.oxford);
    };
    kinds.push_back({"rosbag-polar", "a ROS1 bag of Navtech polar sensor_msgs/Image scans (Oxford rows)",
                     [](const std::string& input) {
                         return is_rosbag_path(input) && rosbag_layout_of(input) == BagImageLayout::NavtechPolar;
                     },
                     open_rosbag, "oxford"});
    kinds.push_back({"rosbag", "a ROS1 .bag of sensor_msgs/Image radar images (docs/input-rosbag.md)",
                     [](const std::string& input) { return is_rosbag_path(input); }, open_rosbag, ""});
    kinds.push_back({"stream", "navico://GROUP:PORT, navico://auto, tcp://HOST:PORT, or a pcap/pcapng capture",
                     [](const std::string& input) { return is_stream_input(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         auto source = open_stream_source(input, options.stream);
                         if (!source) throw InputError(fmt::format("{}: not a stream or capture lodestar reads", input));
                         return source;
                     },
                     ""});
    return kinds;
}

std::mutex& registry_mutex() {
    static std::mutex m;
    return m;
}
std::vector<SourceKind>& registered_kinds() {
    static std::vector<SourceKind> kinds;
    return kinds;
}

/// What is at `input`, for the error message.
std::string describe_found(const std::string& input) {
    std::error_code ec;
    const fs::path p(input);
    if (input.find("://") != std::string::npos)
        return fmt::format("scheme '{}://' is not known", input.substr(0, input.find("://")));
    if (!fs::exists(p, ec)) return "nothing exists there";
    if (fs::is_regular_file(p, ec)) return "a regular file";
    if (!fs::is_directory(p, ec)) return "neither a file nor a directory";
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(p, ec)) {
        names.push_back(entry.path().filename().string() + (entry.is_directory(ec) ? "/" : ""));
        if (names.size() > 6) break;
    }
    if (names.empty()) return "an empty directory";
    std::string list;
    for (std::size_t i = 0; i < names.size() && i < 6; ++i) list += (i ? ", " : "") + names[i];
    if (names.size() > 6) list += ", ...";
    return fmt::format("a directory holding {}", list);
}

}  // namespace

std::vector<SourceKind> source_kinds() {
    std::vector<SourceKind> kinds;
    {
        std::lock_guard lock(registry_mutex());
        kinds = registered_kinds();
    }
    for (auto& k : builtin_source_kinds()) kinds.push_back(std::move(k));
    return kinds;
}

void register_source_kind(SourceKind kind) {
    std::lock_guard lock(registry_mutex());
    registered_kinds().push_back(std::move(kind));
}

bool has_scheme(const std::string& input, const std::string& scheme) { return input.rfind(scheme + "://", 0) == 0; }

std::optional<SourceKind> match_source_kind(const std::string& input) {
    for (auto& kind : source_kinds())
        if (kind.matches && kind.matches(input)) return std::move(kind);
    return std::nullopt;
}

std::unique_ptr<FrameSource> open_source(const std::string& input, const SourceOptions& options) {
    const std::vector<SourceKind> kinds = source_kinds();
    for (const auto& kind : kinds)
        if (kind.matches && kind.matches(input)) return kind.open(input, options);
    std::string expected;
    for (const auto& kind : kinds) expected += fmt::format("{}{} ({})", expected.empty() ? "" : "; ", kind.expects,
                                                           kind.name);
    throw InputError(fmt::format("{}: cannot open as radar input: {}; expected {}", input, describe_found(input),
                                 expected));
}

}  // namespace lodestar::io
