#pragma once
// Reading UDP datagrams out of packet captures (pcap and pcapng, through libpcap): Ethernet (with VLAN tags),
// BSD loopback, Linux cooked and raw-IP link types; IPv4 with fragment reassembly (Navico's 17,160-byte
// frames arrive as a dozen fragments); UDP; an optional filter on the destination address and port.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/net/navico.hpp"

namespace lodestar::io {

/// One UDP datagram, reassembled.
struct UdpDatagram {
    double time_s = 0.0;  ///< capture (arrival) time of the packet that completed it
    Ipv4Endpoint source;
    Ipv4Endpoint destination;
    std::vector<std::uint8_t> payload;
    std::uint64_t packet_number = 0;  ///< 1-based capture packet number of the completing packet
};

/// Reassembles IPv4 fragments and extracts UDP datagrams. Bounded: at most `max_pending` datagrams in
/// reassembly, none larger than 65,535 bytes, each forgotten `timeout_s` after its first fragment.
class Ipv4UdpExtractor {
public:
    struct Limits {
        std::size_t max_pending = 64;
        double timeout_s = 5.0;
    };
    Ipv4UdpExtractor() : Ipv4UdpExtractor(Limits{}) {}
    explicit Ipv4UdpExtractor(const Limits& limits);
    /// Feeds one IPv4 packet starting at its IP header (`size` captured bytes). Returns the UDP datagram this
    /// packet completes, if any. Malformed packets are counted in `problems()` and skipped.
    /// `destination_address`: when set, packets to other addresses are ignored before reassembly.
    std::optional<UdpDatagram> add(const std::uint8_t* ip, std::size_t size, double time_s, std::uint64_t packet_number,
                                   std::optional<std::uint32_t> destination_address = std::nullopt);
    const std::map<std::string, std::uint64_t>& problems() const { return problems_; }
    std::size_t pending() const { return pending_.size(); }

private:
    struct Key {
        std::uint32_t src, dst;
        std::uint16_t id;
        std::uint8_t protocol;
        auto operator<=>(const Key&) const = default;
    };
    struct Pending {
        std::vector<std::uint8_t> data;                           // IP payload bytes (UDP header included)
        std::vector<std::pair<std::size_t, std::size_t>> pieces;  // [begin, end) received
        std::size_t total = 0;                                    // known once the last fragment came
        double first_time_s = 0.0;
        std::uint64_t order = 0;
    };
    std::optional<UdpDatagram> finish_udp(std::uint32_t src, std::uint32_t dst, const std::uint8_t* udp,
                                          std::size_t size, double time_s, std::uint64_t packet_number);
    void expire(double now_s);

    Limits limits_;
    std::map<Key, Pending> pending_;
    std::uint64_t order_ = 0;
    std::map<std::string, std::uint64_t> problems_;
};

/// PcapUdpReader::problems() keys of a capture that ends in a damaged record: cut short, or gzip data that do not
/// inflate. The packets before it are read.
inline constexpr const char* kPcapTruncatedFile = "pcap_truncated_file";
inline constexpr const char* kGzipBadData = "gzip_bad_data";

/// Reads UDP datagrams from a pcap or pcapng file in capture order.
class PcapUdpReader {
public:
    /// A gzip-compressed file (found by its magic number, whatever its name) is decompressed as it is read.
    /// Throws InputError when the file cannot be opened or its link type is not supported.
    /// `filter`: only datagrams to this destination (address, and port when non-zero) are returned.
    explicit PcapUdpReader(const std::string& path, std::optional<Ipv4Endpoint> filter = std::nullopt);
    /// Same over the bytes of a capture held in memory (kept by the reader); `origin` names it in messages.
    PcapUdpReader(std::vector<std::uint8_t> bytes, const std::string& origin,
                  std::optional<Ipv4Endpoint> filter = std::nullopt);
    ~PcapUdpReader();
    PcapUdpReader(const PcapUdpReader&) = delete;
    PcapUdpReader& operator=(const PcapUdpReader&) = delete;

    /// The next datagram passing the filter, or nothing at the end of the file. A truncated last record
    /// ends the file (counted as kPcapTruncatedFile, or kGzipBadData where the gzip data broke off).
    std::optional<UdpDatagram> next();
    /// Reasons -> counts of packets skipped (link layer, IP, UDP, reassembly).
    std::map<std::string, std::uint64_t> problems() const;
    std::uint64_t packets_read() const { return packets_; }
    int link_type() const { return link_type_; }
    const std::string& path() const { return path_; }

private:
    void adopt(void* handle);  // takes a pcap_t*, checks its link type (closing it and throwing when unsupported)
    struct GzipStream;

    std::unique_ptr<GzipStream> gzip_;  // the decompressing stream libpcap reads, for a gzipped file (closed by pcap_)

    std::string path_;
    void* pcap_ = nullptr;  // pcap_t*
    int link_type_ = 0;
    std::optional<Ipv4Endpoint> filter_;
    Ipv4UdpExtractor extractor_;
    std::uint64_t packets_ = 0;
    std::map<std::string, std::uint64_t> problems_;
    std::vector<std::uint8_t> memory_;  // the capture bytes of the in-memory constructor (read by pcap_)
};

/// True when the file starts with a pcap or pcapng magic number, or is gzip data that does.
bool looks_like_pcap(const std::string& path);

}  // namespace lodestar::io
