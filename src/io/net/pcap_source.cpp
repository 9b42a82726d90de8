#include "io/net/pcap_source.hpp"

#include <fmt/format.h>
#include <pcap/pcap.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "io/frame_source.hpp"

namespace lodestar::io {

namespace {
std::uint16_t be16(const std::uint8_t* p) {
    return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}
std::uint32_t be32(const std::uint8_t* p) {
    return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}
constexpr std::size_t kMaxIpDatagram = 65535;
constexpr int kLinkTypeIpv4 = 228;  // LINKTYPE_IPV4
constexpr int kLinkTypeSll2 = 276;  // LINKTYPE_LINUX_SLL2
constexpr int kLinkTypeRaw = 101;   // LINKTYPE_RAW (libpcap usually maps it to DLT_RAW)

bool starts_with_gzip_magic(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    unsigned char m[2] = {0, 0};
    if (!in.read(reinterpret_cast<char*>(m), 2)) return false;
    return m[0] == 0x1f && m[1] == 0x8b;
}

bool is_capture_magic(const unsigned char* m) {
    const std::uint32_t be = be32(m);
    return be == 0xA1B2C3D4u || be == 0xD4C3B2A1u || be == 0xA1B23C4Du || be == 0x4D3CB2A1u || be == 0x0A0D0D0Au;
}
}  // namespace

/// A gzip file read through stdio (fopencookie), so that libpcap decompresses as it reads: memory stays bounded
/// however large the capture. zlib's error, when there is one, is kept for the reader's counts.
struct PcapUdpReader::GzipStream {
    gzFile gz = nullptr;
    std::string error;  // zlib's message of a failed read, empty while the data are good

    static ssize_t read(void* cookie, char* buffer, size_t size) {
        auto* self = static_cast<GzipStream*>(cookie);
        if (self->gz == nullptr || !self->error.empty()) return -1;
        const unsigned n = static_cast<unsigned>(std::min<size_t>(size, 1u << 30));
        const int got = gzread(self->gz, buffer, n);
        if (got < 0) {
            int code = 0;
            self->error = gzerror(self->gz, &code);
            return -1;
        }
        // A truncated gzip member gives its data, then 0 with Z_BUF_ERROR set: note it, the packets before it stand.
        if (got == 0) {
            int code = 0;
            const char* message = gzerror(self->gz, &code);
            if (code != Z_OK && code != Z_STREAM_END) self->error = message;
        }
        return got;
    }
    static int close(void* cookie) {
        auto* self = static_cast<GzipStream*>(cookie);
        if (self->gz) gzclose(self->gz);
        self->gz = nullptr;
        return 0;
    }
};

Ipv4UdpExtractor::Ipv4UdpExtractor(const Limits& limits) : limits_(limits) {
    if (limits_.max_pending == 0) limits_.max_pending = 1;
}

void Ipv4UdpExtractor::expire(double now_s) {
    for (auto it = pending_.begin(); it != pending_.end();) {
        if (now_s - it->second.first_time_s > limits_.timeout_s) {
            ++problems_["ip_reassembly_timeout"];
            it = pending_.erase(it);
        } else {
            ++it;
        }
    }
}

std::optional<UdpDatagram> Ipv4UdpExtractor::finish_udp(std::uint32_t src, std::uint32_t dst, const std::uint8_t* udp,
                                                        std::size_t size, double time_s, std::uint64_t packet_number) {
    if (size < 8) {
        ++problems_["udp_too_short"];
        return std::nullopt;
    }
    const std::size_t udp_length = be16(udp + 4);
    if (udp_length < 8 || udp_length > size) {
        ++problems_["udp_bad_length"];
        return std::nullopt;
    }
    UdpDatagram d;
    d.time_s = time_s;
    d.source = {src, be16(udp)};
    d.destination = {dst, be16(udp + 2)};
    d.payload.assign(udp + 8, udp + udp_length);
    d.packet_number = packet_number;
    return d;
}

std::optional<UdpDatagram> Ipv4UdpExtractor::add(const std::uint8_t* ip, std::size_t size, double time_s,
                                                 std::uint64_t packet_number,
                                                 std::optional<std::uint32_t> destination_address) {
    if (size < 20 || (ip[0] >> 4) != 4) {
        ++problems_["not_ipv4"];
        return std::nullopt;
    }
    const std::size_t header = (ip[0] & 0x0F) * 4u;
    const std::size_t total = be16(ip + 2);
    if (header < 20 || total < header) {
        ++problems_["ip_bad_header"];
        return std::nullopt;
    }
    if (total > size) {
        ++problems_["ip_truncated_capture"];
        return std::nullopt;
    }
    const std::uint8_t protocol = ip[9];
    const std::uint32_t src = be32(ip + 12);
    const std::uint32_t dst = be32(ip + 16);
    if (destination_address && dst != *destination_address) return std::nullopt;
    if (protocol != 17) {
        ++problems_["not_udp"];
        return std::nullopt;
    }
    const std::uint16_t flags_offset = be16(ip + 6);
    const bool more_fragments = (flags_offset & 0x2000) != 0;
    const std::size_t offset = static_cast<std::size_t>(flags_offset & 0x1FFF) * 8u;
    const std::uint8_t* payload = ip + header;
    const std::size_t payload_size = total - header;
    if (!more_fragments && offset == 0) return finish_udp(src, dst, payload, payload_size, time_s, packet_number);

    expire(time_s);
    if (offset + payload_size > kMaxIpDatagram - 20) {
        ++problems_["ip_fragment_beyond_64k"];
        return std::nullopt;
    }
    if (more_fragments && payload_size % 8 != 0) {
        ++problems_["ip_fragment_bad_size"];
        return std::nullopt;
    }
    const Key key{src, dst, be16(ip + 4), protocol};
    auto it = pending_.find(key);
    if (it == pending_.end()) {
        if (pending_.size() >= limits_.max_pending) {
            auto oldest = std::min_element(pending_.begin(), pending_.end(), [](const auto& a, const auto& b) {
                return a.second.order < b.second.order;
            });
            ++problems_["ip_reassembly_evicted"];
            pending_.erase(oldest);
        }
        it = pending_.emplace(key, Pending{}).first;
        it->second.first_time_s = time_s;
        it->second.order = order_++;
    }
    Pending& p = it->second;
    const std::size_t end = offset + payload_size;
    if (!more_fragments) {
        if (p.total != 0 && p.total != end) {
            ++problems_["ip_fragment_inconsistent"];
            pending_.erase(it);
            return std::nullopt;
        }
        p.total = end;
    }
    if (p.total != 0 && end > p.total) {
        ++problems_["ip_fragment_inconsistent"];
        pending_.erase(it);
        return std::nullopt;
    }
    // A datagram has at most 65,535 / 8 fragments; more pieces are repeats, which would grow memory and the
    // coverage test below without bound.
    if (p.pieces.size() >= kMaxIpDatagram / 8 + 1) {
        ++problems_["ip_fragment_too_many"];
        pending_.erase(it);
        return std::nullopt;
    }
    if (p.data.size() < end) p.data.resize(end);
    std::memcpy(p.data.data() + offset, payload, payload_size);
    p.pieces.emplace_back(offset, end);
    if (p.total == 0) return std::nullopt;
    // Covered?  Merge the received intervals.
    std::sort(p.pieces.begin(), p.pieces.end());
    std::size_t covered_to = 0;
    for (const auto& [b, e] : p.pieces) {
        if (b > covered_to) return std::nullopt;
        covered_to = std::max(covered_to, e);
    }
    if (covered_to < p.total) return std::nullopt;
    std::vector<std::uint8_t> data = std::move(p.data);
    pending_.erase(it);
    return finish_udp(src, dst, data.data(), data.size(), time_s, packet_number);
}

PcapUdpReader::PcapUdpReader(const std::string& path, std::optional<Ipv4Endpoint> filter)
    : path_(path), filter_(filter) {
    char error[PCAP_ERRBUF_SIZE] = {0};
    if (!starts_with_gzip_magic(path)) {
        pcap_t* p = pcap_open_offline_with_tstamp_precision(path.c_str(), PCAP_TSTAMP_PRECISION_NANO, error);
        if (p == nullptr) throw InputError(fmt::format("{}: cannot read as pcap/pcapng: {}", path, error));
        adopt(p);
        return;
    }
    gzip_ = std::make_unique<GzipStream>();
    gzip_->gz = gzopen(path.c_str(), "rb");
    if (gzip_->gz == nullptr) throw InputError(fmt::format("{}: cannot open as gzip", path));
    gzbuffer(gzip_->gz, 1u << 18);
    cookie_io_functions_t functions{};
    functions.read = &GzipStream::read;
    functions.close = &GzipStream::close;
    FILE* file = fopencookie(gzip_.get(), "rb", functions);
    if (file == nullptr) {
        GzipStream::close(gzip_.get());
        throw InputError(fmt::format("{}: cannot read as gzip: fopencookie failed", path));
    }
    pcap_t* p = pcap_fopen_offline_with_tstamp_precision(file, PCAP_TSTAMP_PRECISION_NANO, error);
    if (p == nullptr) {
        std::fclose(file);
        const std::string why = gzip_->error.empty() ? std::string(error) : "bad gzip data: " + gzip_->error;
        throw InputError(fmt::format("{}: cannot read as a gzipped pcap/pcapng: {}", path, why));
    }
    adopt(p);
}

PcapUdpReader::PcapUdpReader(std::vector<std::uint8_t> bytes, const std::string& origin,
                             std::optional<Ipv4Endpoint> filter)
    : path_(origin), filter_(filter), memory_(std::move(bytes)) {
    if (memory_.empty()) throw InputError(fmt::format("{}: cannot read as pcap/pcapng: empty file", origin));
    // libpcap reads through stdio; fmemopen gives it a FILE over the bytes, closed by pcap_close.
    FILE* file = fmemopen(memory_.data(), memory_.size(), "rb");
    if (file == nullptr) throw InputError(fmt::format("{}: cannot read as pcap/pcapng: fmemopen failed", origin));
    char error[PCAP_ERRBUF_SIZE] = {0};
    pcap_t* p = pcap_fopen_offline_with_tstamp_precision(file, PCAP_TSTAMP_PRECISION_NANO, error);
    if (p == nullptr) {
        std::fclose(file);
        throw InputError(fmt::format("{}: cannot read as pcap/pcapng: {}", origin, error));
    }
    adopt(p);
}

void PcapUdpReader::adopt(void* handle) {
    auto* p = static_cast<pcap_t*>(handle);
    pcap_ = p;
    link_type_ = pcap_datalink(p);
    switch (link_type_) {
        case DLT_EN10MB:
        case DLT_NULL:
        case DLT_LOOP:
        case DLT_RAW:
        case kLinkTypeRaw:
        case kLinkTypeIpv4:
        case DLT_LINUX_SLL:
        case kLinkTypeSll2:
            break;
        default:
            pcap_close(p);
            pcap_ = nullptr;
            throw InputError(
                fmt::format("{}: unsupported link type {} ({})", path_, link_type_,
                            pcap_datalink_val_to_name(link_type_) ? pcap_datalink_val_to_name(link_type_) : "unknown"));
    }
}

PcapUdpReader::~PcapUdpReader() {
    if (pcap_) pcap_close(static_cast<pcap_t*>(pcap_));
}

std::map<std::string, std::uint64_t> PcapUdpReader::problems() const {
    auto all = problems_;
    for (const auto& [k, v] : extractor_.problems()) all[k] += v;
    return all;
}

std::optional<UdpDatagram> PcapUdpReader::next() {
    auto* p = static_cast<pcap_t*>(pcap_);
    std::optional<std::uint32_t> address_filter;
    if (filter_) address_filter = filter_->address;
    while (true) {
        pcap_pkthdr* header = nullptr;
        const u_char* bytes = nullptr;
        const int rc = pcap_next_ex(p, &header, &bytes);
        if (rc == PCAP_ERROR_BREAK) return std::nullopt;
        if (rc == PCAP_ERROR) {
            // libpcap reports a truncated last record as an error; the packets before it are good.
            ++problems_[gzip_ && !gzip_->error.empty() ? kGzipBadData : kPcapTruncatedFile];
            return std::nullopt;
        }
        if (rc != 1) continue;
        ++packets_;
        const double t = header->ts.tv_sec + header->ts.tv_usec * 1e-9;
        std::size_t size = header->caplen;
        const std::uint8_t* d = bytes;
        std::size_t skip = 0;
        bool ipv4 = false;
        switch (link_type_) {
            case DLT_EN10MB: {
                if (size < 14) break;
                std::size_t at = 12;
                std::uint16_t ethertype = be16(d + at);
                for (int tags = 0; tags < 2 && (ethertype == 0x8100 || ethertype == 0x88A8); ++tags) {
                    at += 4;
                    if (size < at + 2) break;
                    ethertype = be16(d + at);
                }
                skip = at + 2;
                ipv4 = ethertype == 0x0800 && size >= skip;
                break;
            }
            case DLT_NULL:
            case DLT_LOOP: {
                if (size < 4) break;
                std::uint32_t family;
                std::memcpy(&family, d, 4);
                if (link_type_ == DLT_LOOP) family = be32(d);
                // AF_INET is 2 everywhere; DLT_NULL is in the writer's byte order.
                ipv4 = family == 2 || family == 0x02000000u;
                skip = 4;
                break;
            }
            case DLT_LINUX_SLL:
                if (size < 16) break;
                ipv4 = be16(d + 14) == 0x0800;
                skip = 16;
                break;
            case kLinkTypeSll2:
                if (size < 20) break;
                ipv4 = be16(d) == 0x0800;
                skip = 20;
                break;
            default:  // raw IP
                ipv4 = size >= 1 && (d[0] >> 4) == 4;
                skip = 0;
                break;
        }
        if (!ipv4) {
            ++problems_["not_ipv4_link_frame"];
            continue;
        }
        auto datagram = extractor_.add(d + skip, size - skip, t, packets_, address_filter);
        if (!datagram) continue;
        if (filter_ && filter_->port != 0 && datagram->destination.port != filter_->port) continue;
        return datagram;
    }
}

bool looks_like_pcap(const std::string& path) {
    // zlib reads a file that is not gzip data as it is ("transparent" reading): one path for both.
    gzFile gz = gzopen(path.c_str(), "rb");
    if (gz == nullptr) return false;
    unsigned char m[4] = {0, 0, 0, 0};
    const int got = gzread(gz, m, 4);
    gzclose(gz);
    return got == 4 && is_capture_magic(m);
}

}  // namespace lodestar::io
