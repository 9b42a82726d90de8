#include "io/open_source.hpp"

#include <fmt/format.h>

#include <mutex>

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

std::vector<SourceKind> builtin_source_kinds() {
    std::vector<SourceKind> kinds;
    kinds.push_back({"sequence", "a sequence directory with radar/timestamp.txt (docs/sequence-format.md)",
                     [](const std::string& input) { return is_sequence_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<SequenceReader>(input, options.meta);
                     }});
    kinds.push_back({"oxford", "an Oxford Radar RobotCar directory with radar.timestamps and radar/<µs>.png",
                     [](const std::string& input) { return is_oxford_dir(input); },
                     [](const std::string& input, const SourceOptions& options) -> std::unique_ptr<FrameSource> {
                         return std::make_unique<OxfordSource>(input, options.oxford);
                     }});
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
