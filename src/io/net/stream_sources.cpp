#include "io/net/stream_sources.hpp"

#include <fmt/format.h>

#include <cctype>
#include <filesystem>

#include "io/net/uri.hpp"

namespace lodestar::io {

namespace {

/// The query parameters of navico:// and pcap:// URIs onto the options.
void apply_navico_query(const Uri& u, StreamOptions& o) {
    for (const auto& [key, value] : u.query) {
        if (key == "interface") {
            if (!parse_ipv4(value))
                throw InputError(fmt::format("{}: interface '{}' is not an IPv4 address", u.text, value));
            o.interface_address = value;
        } else if (key == "model") {
            const auto m = parse_navico_model(value);
            if (!m)
                throw InputError(
                    fmt::format("{}: unknown Navico model '{}' (auto, br24, 3g, 4g, halo)", u.text, value));
            o.navico_model = *m;
        } else if (key == "radar") {
            if (value != "A" && value != "B" && value != "a" && value != "b")
                throw InputError(fmt::format("{}: radar must be A or B", u.text));
            o.navico_radar = static_cast<char>(std::toupper(static_cast<unsigned char>(value[0])));
        } else if (key == "group") {
            const auto e = parse_ipv4_endpoint(value);
            if (!e) throw InputError(fmt::format("{}: group '{}' is not ADDRESS:PORT", u.text, value));
            o.pcap_filter = e;
        } else if (key == "idle_timeout") {
            o.idle_timeout_s = parse_query_number(u, key, value);
        } else {
            throw InputError(fmt::format("{}: unknown parameter '{}'", u.text, key));
        }
    }
}

bool has_capture_extension(const std::string& path) {
    return path.ends_with(".pcap") || path.ends_with(".pcapng") || path.ends_with(".cap") ||
           path.ends_with(".pcap.gz") || path.ends_with(".pcapng.gz");
}

}  // namespace

std::unique_ptr<FrameSource> open_stream_source(const std::string& uri_or_path, const StreamOptions& options) {
    if (const auto uri = parse_uri(uri_or_path)) {
        StreamOptions o = options;
        if (uri->scheme == "navico") {
            apply_navico_query(*uri, o);
            if (uri->body == "auto") return std::make_unique<NavicoUdpSource>(std::nullopt, o);
            const auto e = parse_ipv4_endpoint(uri->body);
            if (!e) throw InputError(fmt::format("{}: expected navico://GROUP:PORT or navico://auto", uri_or_path));
            return std::make_unique<NavicoUdpSource>(*e, o);
        }
        if (uri->scheme == "tcp") {
            if (!uri->query.empty()) throw InputError(fmt::format("{}: tcp:// takes no parameters", uri_or_path));
            const HostPort hp = parse_host_port(*uri);
            return std::make_unique<TcpSpokeSource>(hp.host, hp.port, o);
        }
        if (uri->scheme == "pcap") {
            apply_navico_query(*uri, o);
            if (!std::filesystem::exists(uri->body)) throw InputError(fmt::format("{}: no such file", uri->body));
            return std::make_unique<PcapNavicoSource>(uri->body, o);
        }
        return nullptr;
    }
    std::error_code ec;
    if (!std::filesystem::is_regular_file(uri_or_path, ec)) return nullptr;
    if (!looks_like_pcap(uri_or_path)) {
        if (has_capture_extension(uri_or_path))
            throw InputError(fmt::format("{}: not a pcap or pcapng file, plain or gzipped (bad magic number)", uri_or_path));
        return nullptr;
    }
    return std::make_unique<PcapNavicoSource>(uri_or_path, options);
}

}  // namespace lodestar::io
