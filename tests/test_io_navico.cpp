// Navico spoke decoding, pcap reading with IP reassembly, and revolution assembly, on synthetic packets and on
// the real HALO and 4G captures.
#include <doctest/doctest.h>
#include <fmt/format.h>
#include <pcap/pcap.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <random>
#include <set>

#include "io/net/navico.hpp"
#include "io/net/pcap_source.hpp"
#include "io/net/revolution_assembler.hpp"
#include "io/net/stream_sources.hpp"
#include "test_support.hpp"

using namespace lodestar;
using namespace lodestar::io;

namespace {

/// A synthetic Navico frame: `lines` lines starting at raw angle `angle_raw` (step 2), samples = nibble pattern.
std::vector<std::uint8_t> make_frame(int angle_raw, int lines = 32, std::uint16_t large = 0x80,
                                     std::uint16_t small = 780, std::uint16_t heading = 0x8000) {
    std::vector<std::uint8_t> f(8 + lines * 536, 0);
    f[0] = 0x01;
    f[5] = static_cast<std::uint8_t>(lines);
    f[6] = 0x00;
    f[7] = 0x02;
    for (int i = 0; i < lines; ++i) {
        std::uint8_t* h = f.data() + 8 + i * 536;
        h[0] = 24;
        h[1] = 0x02;
        h[4] = 0x00;
        h[5] = 0x44;
        h[6] = large & 0xFF;
        h[7] = large >> 8;
        const int a = (angle_raw + 2 * i) % 4096;
        h[8] = a & 0xFF;
        h[9] = a >> 8;
        h[10] = heading & 0xFF;
        h[11] = heading >> 8;
        h[12] = small & 0xFF;
        h[13] = small >> 8;
        for (int b = 0; b < 512; ++b) h[24 + b] = static_cast<std::uint8_t>(((b + a) & 0x0F) | (((b + 3) & 0x0F) << 4));
    }
    return f;
}

/// Writes packets into a pcap file of the given link type.
struct PcapWriter {
    pcap_t* p;
    pcap_dumper_t* d;
    PcapWriter(const std::string& path, int link_type) {
        p = pcap_open_dead(link_type, 65535);
        d = pcap_dump_open(p, path.c_str());
        REQUIRE(d != nullptr);
    }
    void write(const std::vector<std::uint8_t>& bytes, double t) {
        pcap_pkthdr h{};
        h.ts.tv_sec = static_cast<long>(t);
        h.ts.tv_usec = static_cast<long>((t - std::floor(t)) * 1e6);
        h.caplen = h.len = static_cast<bpf_u_int32>(bytes.size());
        pcap_dump(reinterpret_cast<u_char*>(d), &h, bytes.data());
    }
    ~PcapWriter() {
        pcap_dump_close(d);
        pcap_close(p);
    }
};

/// IPv4 fragments (header + payload pieces of `mtu_payload` bytes, a multiple of 8) of one UDP datagram.
std::vector<std::vector<std::uint8_t>> ip_fragments(const std::vector<std::uint8_t>& udp_payload, std::uint32_t dst,
                                                    std::uint16_t port, std::uint16_t id, std::size_t mtu_payload) {
    std::vector<std::uint8_t> udp(8 + udp_payload.size());
    udp[0] = 0x1F;
    udp[1] = 0x90;
    udp[2] = port >> 8;
    udp[3] = port & 0xFF;
    const std::size_t ulen = udp.size();
    udp[4] = static_cast<std::uint8_t>(ulen >> 8);
    udp[5] = static_cast<std::uint8_t>(ulen);
    std::copy(udp_payload.begin(), udp_payload.end(), udp.begin() + 8);
    std::vector<std::vector<std::uint8_t>> out;
    for (std::size_t at = 0; at < udp.size(); at += mtu_payload) {
        const std::size_t n = std::min(mtu_payload, udp.size() - at);
        std::vector<std::uint8_t> ip(20 + n, 0);
        ip[0] = 0x45;
        ip[2] = static_cast<std::uint8_t>((20 + n) >> 8);
        ip[3] = static_cast<std::uint8_t>(20 + n);
        ip[4] = id >> 8;
        ip[5] = id & 0xFF;
        const bool more = at + n < udp.size();
        const std::uint16_t fo = static_cast<std::uint16_t>((more ? 0x2000 : 0) | (at / 8));
        ip[6] = fo >> 8;
        ip[7] = fo & 0xFF;
        ip[8] = 1;
        ip[9] = 17;
        ip[12] = 10;
        ip[15] = 24;
        ip[16] = dst >> 24;
        ip[17] = (dst >> 16) & 0xFF;
        ip[18] = (dst >> 8) & 0xFF;
        ip[19] = dst & 0xFF;
        std::copy(udp.begin() + at, udp.begin() + at + n, ip.begin() + 20);
        out.push_back(std::move(ip));
    }
    return out;
}

std::vector<std::uint8_t> ethernet(const std::vector<std::uint8_t>& ip, bool vlan = false) {
    // Destination and source MAC (zero), then an optional 802.1Q tag, then the IPv4 ethertype.
    std::vector<std::uint8_t> e(vlan ? 18 : 14, 0);
    if (vlan) {
        e[12] = 0x81;
        e[15] = 0x05;
    }
    e[e.size() - 2] = 0x08;
    e.resize(e.size() + ip.size());
    std::copy(ip.begin(), ip.end(), e.end() - static_cast<std::ptrdiff_t>(ip.size()));
    return e;
}

std::vector<std::uint8_t> loopback(const std::vector<std::uint8_t>& ip) {
    std::vector<std::uint8_t> e(4 + ip.size(), 0);
    e[0] = 2;  // AF_INET, written little-endian
    std::copy(ip.begin(), ip.end(), e.begin() + 4);
    return e;
}

Spoke make_spoke(int angle, int n, double t, int samples = 64, double range = 100.0, std::uint8_t value = 200) {
    Spoke s;
    s.angle_index = angle;
    s.spokes_per_revolution = n;
    s.range_last_m = range;
    s.samples.assign(samples, value);
    s.time_s = t;
    return s;
}

}  // namespace

TEST_CASE("navico frame decoding: nibbles, range formulas, heading, malformed frames") {
    const auto f = make_frame(100, 32, 0x80, 780, 0x4d28);
    NavicoFrame d = decode_navico_frame(f.data(), f.size());
    REQUIRE(d.lines.size() == 32);
    CHECK(d.problems.empty());
    CHECK(d.lines[0].spoke.angle_index == 50);
    CHECK(d.lines[31].spoke.angle_index == 50 + 31);
    CHECK(d.lines[0].spoke.range_last_m == doctest::Approx(195.0));
    REQUIRE(d.lines[0].spoke.heading_rad);
    CHECK(*d.lines[0].spoke.heading_rad * 180 / std::numbers::pi == doctest::Approx(296.0).epsilon(0.001));
    // Low nibble first, x17.
    const int a = 100;
    CHECK(d.lines[0].spoke.samples[0] == ((0 + a) & 0x0F) * 17);
    CHECK(d.lines[0].spoke.samples[1] == ((0 + 3) & 0x0F) * 17);
    CHECK(d.lines[0].spoke.samples[2 * 7 + 1] == ((7 + 3) & 0x0F) * 17);
    CHECK(expand_navico_nibble(15) == 255);

    // HALO vs 4G range for large != 0x80.
    const auto g = make_frame(0, 1, 0x6379, 512);
    CHECK(decode_navico_frame(g.data(), g.size(), NavicoModel::Halo).lines[0].spoke.range_last_m ==
          doctest::Approx(25465.0));
    CHECK(decode_navico_frame(g.data(), g.size(), NavicoModel::Gen4).lines.empty());  // 1.6 Mm: implausible
    const auto g2 = make_frame(0, 1, 3, 512);
    CHECK(decode_navico_frame(g2.data(), g2.size(), NavicoModel::Gen4).lines[0].spoke.range_last_m == 192.0);
    CHECK(!decode_navico_heading(0x8000));
    CHECK(!decode_navico_heading(0x07e4));

    // Malformed: too short, wrong header, truncated, bad line header, zero lines, random bytes.
    CHECK(decode_navico_frame(f.data(), 5).problems.count("navico_frame_too_short") == 1);
    auto bad = f;
    bad[7] = 0x03;
    CHECK(decode_navico_frame(bad.data(), bad.size()).problems.count("navico_bad_frame_header") == 1);
    NavicoFrame t = decode_navico_frame(f.data(), f.size() - 600);
    CHECK(t.lines.size() == 30);
    CHECK(t.problems.count("navico_truncated_frame") == 1);
    bad = f;
    bad[8 + 536 * 3] = 7;
    CHECK(decode_navico_frame(bad.data(), bad.size()).lines.size() == 31);
    bad = f;
    bad[5] = 0;
    CHECK(decode_navico_frame(bad.data(), bad.size()).lines.empty());
    std::mt19937 rng(7);
    for (int k = 0; k < 200; ++k) {
        std::vector<std::uint8_t> junk(rng() % 20000);
        for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
        if (!junk.empty() && k % 2) {
            junk[0] = 1;
            if (junk.size() > 7) junk[6] = 0, junk[7] = 2;
        }
        NavicoFrame j = decode_navico_frame(junk.data(), junk.size());
        CHECK(j.lines.size() <= (junk.size() >= 8 ? (junk.size() - 8) / 536 : 0));
    }
}

TEST_CASE("beacon and endpoint parsing") {
    CHECK(parse_ipv4("236.6.9.51") == ((236u << 24) | (6u << 16) | (9u << 8) | 51u));
    CHECK(!parse_ipv4("236.6.9"));
    CHECK(!parse_ipv4("256.1.1.1"));
    CHECK(!parse_ipv4("1.2.3.4x"));
    const auto e = parse_ipv4_endpoint("236.6.9.51:7059");
    REQUIRE(e);
    CHECK(e->port == 7059);
    CHECK(e->to_string() == "236.6.9.51:7059");
    CHECK(!parse_ipv4_endpoint("236.6.9.51:70590"));
    CHECK(!parse_ipv4_endpoint("236.6.9.51"));
    std::vector<std::uint8_t> beacon(222, 0);
    beacon[0] = 0x01;
    beacon[1] = 0xB2;
    const char* serial = "1902501034";
    std::copy(serial, serial + 10, beacon.begin() + 2);
    auto put = [&](std::size_t at, std::uint32_t a, std::uint16_t p) {
        beacon[at] = a >> 24, beacon[at + 1] = (a >> 16) & 0xFF, beacon[at + 2] = (a >> 8) & 0xFF;
        beacon[at + 3] = a & 0xFF, beacon[at + 4] = p >> 8, beacon[at + 5] = p & 0xFF;
    };
    put(88, e->address, 7059);
    put(124, e->address + 2, 7062);
    const auto b = parse_navico_beacon(beacon.data(), beacon.size());
    REQUIRE(b);
    CHECK(b->serial == "1902501034");
    CHECK(b->data_a == *e);
    CHECK(b->data_b.port == 7062);
    CHECK(!parse_navico_beacon(beacon.data(), 100));
    beacon[1] = 0xB1;
    CHECK(!parse_navico_beacon(beacon.data(), beacon.size()));
}

TEST_CASE("pcap reading: fragment reassembly out of order, link types, filter, malformed packets") {
    test::ScratchDir scratch("navico-pcap");
    const std::uint32_t group = *parse_ipv4("236.6.7.8");
    const std::uint32_t other = *parse_ipv4("236.6.7.9");
    for (int link : {DLT_EN10MB, DLT_NULL, DLT_RAW}) {
        CAPTURE(link);
        const std::string path = (scratch.path / fmt::format("synthetic-{}.pcap", link)).string();
        {
            PcapWriter w(path, link);
            auto wrap = [&](const std::vector<std::uint8_t>& ip, bool vlan = false) {
                return link == DLT_EN10MB ? ethernet(ip, vlan) : link == DLT_NULL ? loopback(ip) : ip;
            };
            for (int k = 0; k < 4; ++k) {
                auto frags = ip_fragments(make_frame(64 * k), group, 6678, static_cast<std::uint16_t>(100 + k), 1480);
                CHECK(frags.size() == 12);
                if (k == 1) std::reverse(frags.begin(), frags.end());  // out of order
                if (k == 2) std::swap(frags[3], frags[7]);
                for (auto& fr : frags) w.write(wrap(fr, k == 3), 1000.0 + 0.03 * k);
                // Interleave a datagram to another group, and garbage.
                for (auto& fr : ip_fragments(make_frame(0, 2), other, 6679, 900 + k, 1480)) w.write(wrap(fr), 1000.0);
                w.write({0x45, 0x00}, 1000.0);
            }
            // A lone fragment that never completes, and a fragment claiming to be beyond 64 KiB.
            auto lone = ip_fragments(make_frame(0), group, 6678, 555, 1480);
            w.write(wrap(lone[0]), 1001.0);
            auto big = lone[1];
            big[6] = 0x3F;
            big[7] = 0xF0;
            w.write(wrap(big), 1001.0);
        }
        PcapUdpReader all(path);
        int n_group = 0, n_other = 0;
        while (auto d = all.next()) {
            if (d->destination.address == group) {
                ++n_group;
                CHECK(d->payload.size() == 17160);
                CHECK(d->destination.port == 6678);
            } else {
                ++n_other;
            }
        }
        CHECK(n_group == 4);
        CHECK(n_other == 4);
        const auto problems = all.problems();
        CHECK(problems.count("ip_fragment_beyond_64k") == 1);
        CHECK(problems.count("not_ipv4") + problems.count("not_ipv4_link_frame") + problems.count("ip_bad_header") >=
              1);

        PcapUdpReader filtered(path, Ipv4Endpoint{group, 6678});
        int k = 0;
        while (auto d = filtered.next()) {
            NavicoFrame f = decode_navico_frame(d->payload.data(), d->payload.size());
            REQUIRE(f.lines.size() == 32);
            CHECK(f.lines[0].angle_raw == 64 * k);
            ++k;
        }
        CHECK(k == 4);
    }
    CHECK_THROWS_AS(PcapUdpReader((scratch.path / "missing.pcap").string()), InputError);
    // A capture without Navico spoke frames is refused with a message, not read as an empty stream.
    const std::string no_navico = (scratch.path / "no-navico.pcap").string();
    {
        PcapWriter w(no_navico, DLT_RAW);
        for (auto& fr : ip_fragments(std::vector<std::uint8_t>(100, 0x55), group, 6678, 1, 1480)) w.write(fr, 5.0);
    }
    auto empty_source = open_stream_source(no_navico, StreamOptions{});
    REQUIRE(empty_source);
    CHECK_THROWS_AS(empty_source->next(), InputError);
    const auto text = scratch.path / "text.pcap";
    {
        std::FILE* f = std::fopen(text.c_str(), "w");
        std::fputs("not a capture at all, just text\n", f);
        std::fclose(f);
    }
    CHECK(!looks_like_pcap(text.string()));
    CHECK_THROWS_AS(open_stream_source(text.string(), StreamOptions{}), InputError);
    CHECK(open_stream_source((scratch.path / "nothing.png").string(), StreamOptions{}) == nullptr);
    CHECK(open_stream_source("oxford://x", StreamOptions{}) == nullptr);
    CHECK_THROWS_AS(open_stream_source("navico://236.6.9.51", StreamOptions{}), InputError);
    CHECK_THROWS_AS(open_stream_source("navico://236.6.9.51:7059?bogus=1", StreamOptions{}), InputError);
    CHECK_THROWS_AS(open_stream_source("tcp://localhost:99999", StreamOptions{}), InputError);
}

namespace {
/// `path` gzip-compressed into `gz_path` (zlib), the first `keep` bytes of the compressed stream only when given.
void gzip_file(const std::string& path, const std::string& gz_path, std::size_t keep = SIZE_MAX) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string full = gz_path + ".full";
    gzFile gz = gzopen(full.c_str(), "wb");
    REQUIRE(gz != nullptr);
    REQUIRE(gzwrite(gz, bytes.data(), static_cast<unsigned>(bytes.size())) == static_cast<int>(bytes.size()));
    REQUIRE(gzclose(gz) == Z_OK);
    std::ifstream zin(full, std::ios::binary);
    std::string z((std::istreambuf_iterator<char>(zin)), std::istreambuf_iterator<char>());
    z.resize(std::min(keep, z.size()));
    std::ofstream(gz_path, std::ios::binary).write(z.data(), static_cast<std::streamsize>(z.size()));
    std::filesystem::remove(full);
}
}  // namespace

TEST_CASE("a gzipped capture is read as it is decompressed; a cut or damaged one ends early, counted") {
    test::ScratchDir scratch("navico-pcap-gz");
    const std::uint32_t group = *parse_ipv4("236.6.7.8");
    const std::string plain = (scratch.path / "frames.pcap").string();
    {
        PcapWriter w(plain, DLT_EN10MB);
        for (int k = 0; k < 64; ++k)
            for (auto& fr : ip_fragments(make_frame(32 * k), group, 6678, static_cast<std::uint16_t>(k), 1480))
                w.write(ethernet(fr, false), 1000.0 + 0.01 * k);
    }
    // Any name: the gzip magic number decides, not the extension.
    const std::string gz = (scratch.path / "frames.pcap.gz").string();
    const std::string gz_renamed = (scratch.path / "frames-compressed.pcap").string();
    gzip_file(plain, gz);
    gzip_file(plain, gz_renamed);
    CHECK(looks_like_pcap(gz));
    CHECK(looks_like_pcap(gz_renamed));
    auto read_all = [](PcapUdpReader& reader) {
        std::vector<std::vector<std::uint8_t>> payloads;
        while (auto d = reader.next()) payloads.push_back(d->payload);
        return payloads;
    };
    PcapUdpReader plain_reader(plain);
    const auto expected = read_all(plain_reader);
    REQUIRE(expected.size() == 64);
    for (const std::string& path : {gz, gz_renamed}) {
        CAPTURE(path);
        PcapUdpReader reader(path);
        CHECK(read_all(reader) == expected);  // lossless, packet for packet
        CHECK(reader.problems().empty());
        CHECK(reader.packets_read() == plain_reader.packets_read());
    }
    // Cut short: the packets before the cut, then the end, counted as bad gzip data (not silently complete).
    const std::string cut = (scratch.path / "cut.pcap.gz").string();
    gzip_file(plain, cut, std::filesystem::file_size(gz) / 2);
    PcapUdpReader cut_reader(cut);
    const auto partial = read_all(cut_reader);
    CHECK(partial.size() > 0);
    CHECK(partial.size() < expected.size());
    CHECK(std::equal(partial.begin(), partial.end(), expected.begin()));
    CHECK(cut_reader.problems().count("gzip_bad_data") == 1);
    // The stream source reads it too (what `lodestar run X.pcap.gz` opens).
    auto source = open_stream_source(gz, StreamOptions{});
    REQUIRE(source);
    CHECK(dynamic_cast<PcapNavicoSource*>(source.get()) != nullptr);
    // gzip data that are not a capture, and a gzip header alone, are refused naming the file.
    const std::string text = (scratch.path / "text.txt").string();
    std::ofstream(text) << "not a capture at all, just text\n";
    const std::string text_gz = (scratch.path / "text.pcap.gz").string();
    gzip_file(text, text_gz);
    CHECK(!looks_like_pcap(text_gz));
    CHECK_THROWS_AS(open_stream_source(text_gz, StreamOptions{}), InputError);
    const std::string header_only = (scratch.path / "header.pcap.gz").string();
    gzip_file(plain, header_only, 10);
    try {
        PcapUdpReader reader(header_only);
        FAIL("a gzip header alone was read as a capture");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()).find(header_only) != std::string::npos);
    }
}

TEST_CASE("rotation period estimator and per-spoke times") {
    RotationPeriodEstimator est(2048, 64, 2.5);
    CHECK(est.period_s() == 2.5);
    std::mt19937 rng(3);
    std::normal_distribution<double> jitter(0.0, 0.002);
    for (int k = 0; k < 200; ++k) est.add(100.0 + k * 32 * 2.0 / 2048 + jitter(rng), (k * 32 + 31) % 2048);
    CHECK(est.measured());
    CHECK(est.period_s() == doctest::Approx(2.0).epsilon(0.005));
    CHECK(est.spoke_time(10.0, 31, 0) == doctest::Approx(10.0 - 31 * est.period_s() / 2048));
    CHECK(est.spoke_time(10.0, 5, 2040) == doctest::Approx(10.0 - 13 * est.period_s() / 2048));
}

TEST_CASE("revolution assembler: complete revolutions, drops, duplicates, out of order, geometry change, timeout") {
    const int n = 256;
    AssemblerOptions o;
    o.image_size_px = 128;
    RevolutionAssembler asmb(o);
    std::vector<SourceFrame> out;
    const double period = 2.0;
    std::set<int> dropped = {10, 11, 12, 300 % n};
    int start = 37;
    for (int i = 0; i < 3 * n + 5; ++i) {
        const int a = (start + i) % n;
        const double t = i * period / n;
        if (i < n && dropped.count(a)) continue;
        asmb.push(make_spoke(a, n, t), out);
        if (i == 100) asmb.push(make_spoke(a, n, t), out);                         // duplicate
        if (i == n + 50) asmb.push(make_spoke((a + n - 3) % n, n, t - 0.5), out);  // repeated angle, older
    }
    REQUIRE(out.size() == 3);
    CHECK(asmb.revolutions_completed() == 3);
    const auto& c = asmb.counters();
    CHECK(c.other.at("duplicate_spoke") == 1);
    CHECK(c.other.at("missing_spokes") == 4);  // 10, 11, 12 and 44, in the first revolution only
    CHECK(out[0].seq == 0);
    CHECK(out[2].seq == 2);
    CHECK(out[0].image.rows == 128);
    CHECK(out[0].meta.resolution_m_per_px == doctest::Approx(100.0 / 64));
    CHECK(out[0].meta.rotation_period_s == doctest::Approx(period).epsilon(0.01));
    // Azimuth times: one bin per spoke, NaN for the dropped ones.
    REQUIRE(out[0].azimuth_times.size() == static_cast<std::size_t>(n));
    int nan = 0;
    for (double t : out[0].azimuth_times.time_s) nan += std::isnan(t);
    CHECK(nan == 4);
    CHECK(out[0].stamp_s == doctest::Approx((n - 1) * period / n));
    // Image: spokes of 200 cover a disc; the pixel next to the centre and one at 90 m are lit.
    CHECK(out[1].image.at<std::uint8_t>(64, 64 + 40) == 200);

    // Out-of-order within a revolution is filled; late spoke of the previous revolution dropped.
    RevolutionAssembler b(o);
    out.clear();
    for (int i = 0; i < n; ++i) {
        if (i == 20) continue;
        b.push(make_spoke(i, n, i * 0.01), out);
        if (i == 25) b.push(make_spoke(20, n, 20 * 0.01), out);
    }
    b.push(make_spoke(0, n, n * 0.01), out);            // completes
    b.push(make_spoke(n - 1, n, (n - 1) * 0.01), out);  // late
    REQUIRE(out.size() == 1);
    CHECK(b.counters().other.at("out_of_order_spoke") == 1);
    CHECK(b.counters().other.at("late_spoke") == 1);
    CHECK(b.counters().other.count("missing_spokes") == 1);
    CHECK(b.counters().other.at("missing_spokes") == 0);

    // Range change; a stalled antenna times out; sparse revolutions are not published.
    RevolutionAssembler g(o);
    out.clear();
    for (int i = 0; i < n / 2; ++i) g.push(make_spoke(i, n, i * 0.01), out);
    for (int i = 0; i < n + 1; ++i) g.push(make_spoke(i % n, n, 10 + i * 0.01, 64, 200.0), out);
    REQUIRE(out.size() == 1);
    CHECK(out[0].meta.resolution_m_per_px == doctest::Approx(200.0 / 64));
    // (the range change continues the open revolution at the new scale: nothing is dropped)
    CHECK(g.counters().other.at("geometry_change") == 1);
    CHECK(g.counters().dropped.count("geometry_change") == 0);
    for (int i = 0; i < 3 * n; ++i) g.push(make_spoke(5, n, 20 + i * 0.01, 64, 200.0), out);
    CHECK(g.counters().dropped.at("revolution_timeout") >= 1);
    CHECK(out.size() == 1);
    for (int i = 0; i < n + 1; i += 4) g.push(make_spoke(i % n, n, 100 + i * 0.01, 64, 200.0), out);
    CHECK(g.counters().dropped.at("revolution_below_coverage") == 1);
    g.push(make_spoke(7, n, 101, 64, 200.0), out);
    g.finish(out);
    CHECK(g.counters().dropped.at("revolution_incomplete_at_end") == 1);
    g.push(make_spoke(-1, n, 1), out);
    CHECK(g.counters().other.at("bad_spoke") == 1);
}

TEST_CASE("revolution assembler, period mode: stale sectors carry their old times") {
    const int n = 360;
    AssemblerOptions o;
    o.mode = AssemblyMode::Period;
    o.publish_period_s = 0.25;
    o.image_size_px = 64;
    o.min_coverage = 0.0;
    RevolutionAssembler asmb(o);
    std::vector<SourceFrame> out;
    // One revolution per second, then the antenna covers only spokes 0..89 for a while.
    for (int i = 0; i < n; ++i) asmb.push(make_spoke(i, n, i / double(n)), out);
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 90; ++i) asmb.push(make_spoke(i, n, 1.0 + k * 0.25 + i * 0.25 / 90), out);
    asmb.finish(out);
    REQUIRE(out.size() >= 6);
    const SourceFrame& last = out.back();
    // Spokes 0..89 (azimuths -0..-90 deg, i.e. bins of 270..360 deg ccw) are fresh; the others keep times < 1 s.
    const auto& times = last.azimuth_times;
    REQUIRE(times.size() == static_cast<std::size_t>(n));
    const double fresh = times.at(-45.0 * std::numbers::pi / 180);
    const double stale = times.at(90.0 * std::numbers::pi / 180);
    CHECK(fresh > 1.5);
    CHECK(stale < 1.0);
    CHECK(stale > 0.0);
    for (std::size_t i = 1; i < out.size(); ++i) CHECK(out[i].stamp_s > out[i - 1].stamp_s);
}

namespace {
std::filesystem::path capture(const char* name) {
    return test::data_dir() / "navico-captures" / name;
}
}  // namespace

TEST_CASE("real HALO capture read as a file") {
    const auto path = capture("halo_and_0183.pcap");
    if (!std::filesystem::exists(path)) {
        MESSAGE("skipped: HALO capture not found at " << path.string());
        return;
    }
    // Raw decoding: every data frame, its angles and heading.
    PcapUdpReader reader(path.string(), *parse_ipv4_endpoint("236.6.9.51:7059"));
    int frames = 0, spokes = 0, heading_true = 0;
    std::optional<int> prev_first;
    int angle_steps_ok = 0;
    double range = 0, heading_deg = 0, t0 = 0, t1 = 0;
    while (auto d = reader.next()) {
        NavicoFrame f = decode_navico_frame(d->payload.data(), d->payload.size(), NavicoModel::Halo);
        CHECK(d->payload.size() == 17160);
        REQUIRE(f.lines.size() == 32);
        if (frames == 0) t0 = d->time_s;
        t1 = d->time_s;
        ++frames;
        spokes += static_cast<int>(f.lines.size());
        const int first = f.lines.front().spoke.angle_index;
        if (prev_first && (first - *prev_first + 2048) % 2048 == 32) ++angle_steps_ok;
        prev_first = first;
        for (const auto& l : f.lines) {
            if (l.spoke.heading_rad) {
                ++heading_true;
                heading_deg = *l.spoke.heading_rad * 180 / std::numbers::pi;
            }
            range = l.spoke.range_last_m;
        }
    }
    CHECK(frames == 204);
    CHECK(spokes == 6528);
    CHECK(angle_steps_ok == 203);
    CHECK(heading_true == 6528);
    CHECK(heading_deg == doctest::Approx(296.0).epsilon(0.005));
    CHECK(range == doctest::Approx(25465.0));
    MESSAGE("HALO: " << frames << " frames, " << spokes << " spokes over " << (t1 - t0) << " s, heading " << heading_deg
                     << " deg, range " << range << " m");

    // Through the source: revolutions assembled.
    StreamOptions o;
    o.assembler.image_size_px = 512;
    auto source = open_stream_source(path.string(), o);
    REQUIRE(source);
    std::vector<SourceFrame> revs;
    while (auto f = source->next()) revs.push_back(std::move(*f));
    const SourceCounters c = source->counters();
    auto* pcap = dynamic_cast<PcapNavicoSource*>(source.get());
    REQUIRE(pcap);
    CHECK(pcap->data_endpoint()->to_string() == "236.6.9.51:7059");
    CHECK(c.other.at("navico_spokes") == 6528);
    CHECK(revs.size() == 3);
    CHECK(c.frames_read == 3);
    CHECK(c.dropped.at("revolution_incomplete_at_end") == 1);
    CHECK(c.other.at("missing_spokes") == 0);
    const double period = pcap->navico().rotation_period_s();
    CHECK(period == doctest::Approx(2.007).epsilon(0.01));
    for (const auto& r : revs) {
        CHECK(r.image.rows == 512);
        CHECK(r.meta.resolution_m_per_px == doctest::Approx(25465.0 / 256));
        CHECK(cv::countNonZero(r.image) > 1000);
        double lo = 1e300, hi = -1e300;
        for (double t : r.azimuth_times.time_s) {
            REQUIRE(std::isfinite(t));
            lo = std::min(lo, t);
            hi = std::max(hi, t);
        }
        CHECK(hi - lo == doctest::Approx(period * 2047 / 2048).epsilon(0.02));
        CHECK(r.stamp_s == hi);
    }
    MESSAGE("HALO: " << revs.size() << " complete revolutions, rotation period " << period
                     << " s, describe: " << source->describe());
}

TEST_CASE("real 4G capture (read gzipped, as shared)") {
    const auto gz = capture("4g-noheading.pcap.gz");
    if (!std::filesystem::exists(gz)) {
        MESSAGE("skipped: 4G capture not found at " << gz.string());
        return;
    }
    const auto path = gz;
    StreamOptions o;
    o.assembler.image_size_px = 256;
    auto source = open_stream_source(path.string(), o);
    REQUIRE(source);
    std::size_t revs = 0;
    double first_stamp = 0, last_stamp = 0;
    while (auto f = source->next()) {
        if (revs == 0) first_stamp = f->stamp_s;
        last_stamp = f->stamp_s;
        CHECK(f->meta.resolution_m_per_px == doctest::Approx(195.0 / 128));
        ++revs;
    }
    auto* pcap = dynamic_cast<PcapNavicoSource*>(source.get());
    REQUIRE(pcap);
    const SourceCounters c = source->counters();
    CHECK(revs == 20);
    CHECK(c.other.at("navico_spokes") == 41664);
    CHECK(pcap->navico().last_range_m() == 195.0);
    CHECK(!pcap->navico().last_heading_rad());
    CHECK(pcap->navico().rotation_period_s() == doctest::Approx(2.514).epsilon(0.01));
    CHECK((last_stamp - first_stamp) / (revs - 1) == doctest::Approx(2.514).epsilon(0.01));
    MESSAGE("4G: " << revs << " revolutions, " << c.other.at("navico_spokes") << " spokes, period "
                   << pcap->navico().rotation_period_s() << " s, missing spokes "
                   << (c.other.count("missing_spokes") ? c.other.at("missing_spokes") : 0));
}
