// The pcap writer, the Navico frame encoder and the capture rewriting tool (yaw profiles, range steps): round
// trips through the project's own pcap reader and Navico decoder, on synthetic frames and the real 4G capture.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <random>

#include "io/net/navico.hpp"
#include "io/net/navico_tools.hpp"
#include "io/net/pcap_source.hpp"
#include "io/net/pcap_writer.hpp"
#include "io/net/spoke.hpp"
#include "io/net/stream_sources.hpp"
#include "io/formats/trajectory_io.hpp"
#include "test_support.hpp"

using namespace lodestar;
using namespace lodestar::io;

namespace {

const Ipv4Endpoint kRadar{(192u << 24) | (168u << 16) | (1u << 8) | 70u, 6000};
const Ipv4Endpoint kData{(236u << 24) | (6u << 16) | (7u << 8) | 8u, 6678};

/// 32 lines from spoke index `first` (one spoke per line), samples from a fixed pattern of the angle.
std::vector<NavicoLine> synthetic_lines(int first, int count, std::uint16_t heading_raw, double range_m) {
    std::vector<NavicoLine> lines;
    const auto fields = *encode_navico_range(range_m, NavicoModel::Halo);
    for (int i = 0; i < count; ++i) {
        NavicoLine l;
        l.angle_raw = 2 * ((first + i) % kNavicoSpokesPerRevolution);
        l.status = 2;
        l.scan_number = first + i;
        l.heading_raw = heading_raw;
        l.large_range_raw = fields.first;
        l.small_range_raw = fields.second;
        l.spoke.samples.resize(kNavicoSamplesPerSpoke);
        for (int b = 0; b < kNavicoSamplesPerSpoke; ++b)
            l.spoke.samples[b] = expand_navico_nibble(static_cast<unsigned>((b / 16 + l.angle_raw) % 16));
        lines.push_back(std::move(l));
    }
    return lines;
}

/// A synthetic capture: `revolutions` of 2048 spokes in 32-spoke frames, `period_s` per revolution.
void write_synthetic_capture(const std::string& path, int revolutions, double period_s, std::uint16_t heading_raw,
                             double range_m) {
    PcapWriter w(path);
    const double t0 = 1.7e9;
    for (int f = 0; f < revolutions * 64; ++f) {
        const auto lines = synthetic_lines((f * 32) % kNavicoSpokesPerRevolution, 32, heading_raw, range_m);
        // Arrival of the frame = time of its last spoke.
        w.write_udp(t0 + (f * 32 + 31) * period_s / kNavicoSpokesPerRevolution, kRadar, kData,
                    encode_navico_frame(lines));
    }
    w.close();
}

/// Removes the filler lines the yaw tool inserts at skipped angles (copies of the next line, one angle earlier),
/// counting them; checks that they are such copies.
std::size_t strip_fillers(NavicoFrame& frame) {
    std::size_t removed = 0;
    for (std::size_t i = 0; i + 1 < frame.lines.size();) {
        const NavicoLine& a = frame.lines[i];
        const NavicoLine& b = frame.lines[i + 1];
        if (a.scan_number == b.scan_number && a.spoke.samples == b.spoke.samples &&
            (a.spoke.angle_index + 1) % kNavicoSpokesPerRevolution == b.spoke.angle_index) {
            frame.lines.erase(frame.lines.begin() + static_cast<long>(i));
            ++removed;
        } else {
            ++i;
        }
    }
    return removed;
}

std::vector<UdpDatagram> read_all(const std::string& path) {
    PcapUdpReader r(path);
    std::vector<UdpDatagram> all;
    while (auto d = r.next()) all.push_back(std::move(*d));
    return all;
}

}  // namespace

TEST_CASE("pcap writer: datagrams of every size come back through the reader, fragments reassembled") {
    test::ScratchDir scratch("pcap-writer");
    const std::string path = (scratch.path / "w.pcap").string();
    std::mt19937 rng(7);
    const std::vector<std::size_t> sizes = {0, 1, 100, 1472, 1473, 17160, 40000, 65507};
    std::vector<std::vector<std::uint8_t>> payloads;
    {
        PcapWriter w(path);
        for (std::size_t i = 0; i < sizes.size(); ++i) {
            std::vector<std::uint8_t> p(sizes[i]);
            for (auto& b : p) b = static_cast<std::uint8_t>(rng());
            w.write_udp(1445178010.123456789 + i * 0.031, kRadar, i % 2 ? kData : kRadar, p);
            payloads.push_back(std::move(p));
        }
        CHECK_THROWS_AS(w.write_udp(1.0, kRadar, kData, std::vector<std::uint8_t>(65508)), std::invalid_argument);
        CHECK(w.datagrams_written() == sizes.size());
        CHECK(w.packets_written() > sizes.size() + 50);  // the big ones are fragmented
    }
    PcapUdpReader r(path);
    CHECK(r.link_type() == 1);
    for (std::size_t i = 0; i < sizes.size(); ++i) {
        auto d = r.next();
        REQUIRE(d);
        CHECK(d->payload == payloads[i]);
        CHECK(d->source == kRadar);
        CHECK(d->destination == (i % 2 ? kData : kRadar));
        CHECK(d->time_s == doctest::Approx(1445178010.123456789 + i * 0.031).epsilon(1e-15));
    }
    CHECK(!r.next());
    CHECK(r.problems().empty());
    CHECK_THROWS_AS(PcapWriter((scratch.path / "missing-dir" / "x.pcap").string()), InputError);
}

TEST_CASE("navico encoder: decode(encode(lines)) gives the lines back, ranges exact") {
    std::mt19937 rng(11);
    std::vector<NavicoLine> lines;
    for (int i = 0; i < 32; ++i) {
        NavicoLine l;
        l.angle_raw = static_cast<int>(rng() % 2048) * 2;
        l.status = 2;
        l.scan_number = static_cast<int>(rng() % 65536);
        l.heading_raw = static_cast<std::uint16_t>(i % 2 ? 0x4000 | (rng() % 4096) : 0x8000);
        const double range = std::vector<double>{98.0, 195.0, 796.0, 3183.0, 16383.75, 57860.0}[i % 6];
        const auto f = encode_navico_range(range, NavicoModel::Halo);
        REQUIRE(f);
        l.large_range_raw = f->first;
        l.small_range_raw = f->second;
        l.spoke.samples.resize(kNavicoSamplesPerSpoke);
        for (auto& s : l.spoke.samples) s = expand_navico_nibble(rng() % 16);
        lines.push_back(std::move(l));
    }
    const std::vector<std::uint8_t> bytes = encode_navico_frame(lines);
    CHECK(bytes.size() == 17160u);
    const NavicoFrame frame = decode_navico_frame(bytes.data(), bytes.size(), NavicoModel::Halo);
    CHECK(frame.problems.empty());
    REQUIRE(frame.lines.size() == lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i) {
        const NavicoLine& a = lines[i];
        const NavicoLine& b = frame.lines[i];
        CHECK(b.angle_raw == a.angle_raw);
        CHECK(b.status == a.status);
        CHECK(b.scan_number == a.scan_number);
        CHECK(b.heading_raw == a.heading_raw);
        CHECK(b.large_range_raw == a.large_range_raw);
        CHECK(b.small_range_raw == a.small_range_raw);
        CHECK(b.spoke.samples == a.spoke.samples);
        CHECK(b.spoke.range_last_m == doctest::Approx(std::vector<double>{98, 195, 796, 3183, 16383.75, 57860}[i % 6]));
        if (i % 2) CHECK(b.spoke.heading_rad);
    }
    // BR24 lines keep their mark and 24-bit range.
    std::vector<NavicoLine> br = {lines[0]};
    br[0].br24 = true;
    br[0].br24_range_raw = 0x001234;
    const auto br_bytes = encode_navico_frame(br);
    const NavicoFrame br_frame = decode_navico_frame(br_bytes.data(), br_bytes.size());
    REQUIRE(br_frame.lines.size() == 1);
    CHECK(br_frame.lines[0].br24);
    CHECK(br_frame.lines[0].br24_range_raw == 0x001234u);
    CHECK(br_frame.lines[0].spoke.range_last_m == doctest::Approx(0x001234 * 10.0 / std::numbers::sqrt2));
    // Gen4 above 16 km: 64 m steps, large field only.
    CHECK(encode_navico_range(24000.0, NavicoModel::Gen4)->first == 375);
    CHECK(!encode_navico_range(0.0, NavicoModel::Halo));
    CHECK(!encode_navico_range(1e6, NavicoModel::Halo));
    std::vector<NavicoLine> bad = {lines[0]};
    bad[0].spoke.samples.resize(10);
    CHECK_THROWS_AS(encode_navico_frame(bad), std::invalid_argument);
}

TEST_CASE("yaw profiles parse and have the documented shape") {
    const YawProfile c = parse_yaw_profile("constant:3");
    CHECK(c.yaw_rad(10.0) == doctest::Approx(30.0 * std::numbers::pi / 180));
    const YawProfile t = parse_yaw_profile("turn:60", 20.0);
    CHECK(t.yaw_rad(0.0) == 0.0);
    CHECK(t.yaw_rad(t.start_s + 10.0) == doctest::Approx(30.0 * std::numbers::pi / 180));
    CHECK(t.yaw_rad(t.start_s + 25.0) == doctest::Approx(60.0 * std::numbers::pi / 180));
    const YawProfile z = parse_yaw_profile("zigzag:20", 40.0);
    CHECK(z.yaw_rad(10.0) == doctest::Approx(20.0 * std::numbers::pi / 180));
    CHECK(z.yaw_rad(30.0) == doctest::Approx(-20.0 * std::numbers::pi / 180));
    CHECK_THROWS_AS(parse_yaw_profile("spin:3"), std::invalid_argument);
    CHECK_THROWS_AS(parse_yaw_profile("constant:x"), std::invalid_argument);
    CHECK_THROWS_AS(parse_yaw_profile("constant"), std::invalid_argument);
    CHECK(parse_range_list("796,397.5") == std::vector<double>{796.0, 397.5});
    CHECK_THROWS_AS(parse_range_list("796,-1"), std::invalid_argument);
}

TEST_CASE("yaw tool on a synthetic capture: angles shifted by psi(t_spoke), heading turned, samples kept, truth") {
    test::ScratchDir scratch("navico-yaw-synthetic");
    const std::string in = (scratch.path / "in.pcap").string();
    const std::string out = (scratch.path / "out.pcap").string();
    const std::string truth = (scratch.path / "out.tum").string();
    const double period = 2.5;
    const std::uint16_t heading = 0x4000 | 1000;
    write_synthetic_capture(in, 6, period, heading, 195.0);
    NavicoRewriteOptions options;
    options.yaw = parse_yaw_profile("constant:3");
    options.ground_truth_path = truth;
    const NavicoRewriteReport r = rewrite_navico_capture(in, out, options);
    CHECK(r.spokes == 6u * 2048u);
    CHECK(r.headings_adjusted == r.spokes);
    CHECK(r.rotation_period_s == doctest::Approx(period).epsilon(1e-6));
    const auto a = read_all(in);
    const auto b = read_all(out);
    REQUIRE(a.size() == b.size());
    const double t0 = 1.7e9 + 0.0;  // the first spoke's time
    double max_error = 0;
    std::size_t fillers = 0;
    std::optional<int> previous_angle;
    for (std::size_t i = 0; i < a.size(); ++i) {
        CHECK(a[i].time_s == doctest::Approx(b[i].time_s).epsilon(1e-15));
        const NavicoFrame fa = decode_navico_frame(a[i].payload.data(), a[i].payload.size());
        NavicoFrame fb = decode_navico_frame(b[i].payload.data(), b[i].payload.size());
        // Turning counter-clockwise, the output sweeps every angle once: no angle skipped, none repeated.
        for (const NavicoLine& l : fb.lines) {
            if (previous_angle) CHECK((l.spoke.angle_index - *previous_angle + 2048) % 2048 == 1);
            previous_angle = l.spoke.angle_index;
        }
        fillers += strip_fillers(fb);
        REQUIRE(fa.lines.size() == fb.lines.size());
        for (std::size_t j = 0; j < fa.lines.size(); ++j) {
            const int n = static_cast<int>(i * 32 + j);  // spoke number: its time is t0 + n * period / 2048
            const double psi = 3.0 * std::numbers::pi / 180 * (n * period / 2048);
            // A landmark at body azimuth phi (ccw) is seen at phi - psi: the clockwise index grows by psi.
            const double expected = fa.lines[j].spoke.angle_index + psi * 2048 / (2 * std::numbers::pi);
            max_error = std::max(max_error, std::abs(std::remainder(fb.lines[j].spoke.angle_index - expected, 2048.0)));
            CHECK(fb.lines[j].spoke.samples == fa.lines[j].spoke.samples);
            REQUIRE(fb.lines[j].spoke.heading_rad);
            CHECK(std::abs(std::remainder(*fa.lines[j].spoke.heading_rad - *fb.lines[j].spoke.heading_rad - psi,
                                          2 * std::numbers::pi)) <= std::numbers::pi / 4096 + 1e-9);
        }
    }
    CHECK(max_error <= 0.5 + 1e-6);  // rounded to the nearest spoke
    // 3 deg/s over 15 s: 45 deg = 256 spokes gained, each one a skipped angle filled.
    CHECK(fillers == r.gap_spokes_filled);
    CHECK(std::abs(static_cast<double>(fillers) - 45.0 * 2048 / 360) <= 2.0);
    const Trajectory gt = read_tum(truth);
    REQUIRE(gt.size() > 1000);
    for (const auto& p : gt) {
        CHECK(p.pose.x == 0.0);
        CHECK(p.pose.y == 0.0);
        CHECK(p.pose.yaw == doctest::Approx(wrap_angle(3.0 * std::numbers::pi / 180 * (p.stamp_s - t0))).epsilon(1e-6));
    }
}

TEST_CASE("range steps: range fields step every K revolutions, samples keep their metric range") {
    test::ScratchDir scratch("navico-ranges");
    const std::string in = (scratch.path / "in.pcap").string();
    const std::string out = (scratch.path / "out.pcap").string();
    write_synthetic_capture(in, 6, 2.5, 0x8000, 800.0);
    NavicoRewriteOptions options;
    options.range_steps_m = {800.0, 400.0, 1600.0};
    options.revolutions_per_step = 2;
    const NavicoRewriteReport r = rewrite_navico_capture(in, out, options);
    CHECK(r.ranges_rewritten == 6u * 2048u);
    const auto a = read_all(in);
    const auto b = read_all(out);
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        const NavicoFrame fa = decode_navico_frame(a[i].payload.data(), a[i].payload.size());
        const NavicoFrame fb = decode_navico_frame(b[i].payload.data(), b[i].payload.size());
        const double expected = options.range_steps_m[(i / 64) / 2 % 3];
        for (std::size_t j = 0; j < fb.lines.size(); ++j) {
            REQUIRE(fb.lines[j].spoke.range_last_m == expected);
            // The sample at metric range rho is the recorded sample at rho (nearest), zero beyond 800 m.
            for (int s = 0; s < kNavicoSamplesPerSpoke; s += 37) {
                const double rho = s * expected / 1023.0;
                const long k = std::lround(s * expected / 800.0);
                const int want = k < kNavicoSamplesPerSpoke ? fa.lines[j].spoke.samples[k] : 0;
                CHECK(fb.lines[j].spoke.samples[s] == want);
                (void)rho;
            }
        }
    }
    options.range_steps_m = {1e6};
    CHECK_THROWS_AS(rewrite_navico_capture(in, out, options), InputError);
}

TEST_CASE("yaw tool on the real 4G capture (gzip read directly): every spoke's angle follows the profile") {
    const auto gz = test::data_dir() / "navico-captures" / "4g-noheading.pcap.gz";
    if (!std::filesystem::exists(gz)) {
        MESSAGE("skipped: 4G capture not found at " << gz.string());
        return;
    }
    test::ScratchDir scratch("navico-yaw-4g");
    const std::string out = (scratch.path / "out.pcap").string();
    NavicoRewriteOptions options;
    options.yaw = parse_yaw_profile("zigzag:20", 40.0);
    options.ground_truth_path = (scratch.path / "out.tum").string();
    const NavicoRewriteReport r = rewrite_navico_capture(gz.string(), out, options);
    CHECK(r.spokes == 41664u);
    CHECK(r.headings_adjusted == 0u);  // the capture's heading word is invalid (0x8000) and stays so
    CHECK(r.max_abs_yaw_rad == doctest::Approx(20.0 * std::numbers::pi / 180).epsilon(0.01));
    PcapUdpReader original(gz.string());
    PcapUdpReader rewritten(out);
    const Trajectory gt = read_tum(options.ground_truth_path);
    // Independent of the tool's per-spoke interpolation: the shift must match psi at the packet's arrival time
    // within the packet's duration (32 spokes, 39 ms, 0.8 deg at the zigzag's largest rate: 5 spokes).
    std::optional<double> t0;
    std::size_t spokes = 0;
    int worst = 0;
    while (auto d = original.next()) {
        auto e = rewritten.next();
        REQUIRE(e);
        CHECK(e->time_s == doctest::Approx(d->time_s).epsilon(1e-15));
        const NavicoFrame fa = decode_navico_frame(d->payload.data(), d->payload.size());
        NavicoFrame fb = decode_navico_frame(e->payload.data(), e->payload.size());
        strip_fillers(fb);
        REQUIRE(fa.lines.size() == fb.lines.size());
        if (fa.lines.empty()) {
            CHECK(d->payload == e->payload);  // other traffic copied unchanged
            continue;
        }
        if (!t0) t0 = d->time_s - 31 * 2.514 / 2048;
        const double psi = options.yaw->yaw_rad(d->time_s - *t0);
        for (std::size_t j = 0; j < fa.lines.size(); ++j) {
            const int shift = (fb.lines[j].spoke.angle_index - fa.lines[j].spoke.angle_index + 2048) % 2048;
            const double expected = psi * 2048 / (2 * std::numbers::pi);
            const int error = static_cast<int>(std::lround(std::abs(std::remainder(shift - expected, 2048.0))));
            worst = std::max(worst, error);
            CHECK(fb.lines[j].spoke.samples == fa.lines[j].spoke.samples);
            CHECK(fb.lines[j].heading_raw == fa.lines[j].heading_raw);
            ++spokes;
        }
    }
    CHECK(!rewritten.next());
    CHECK(spokes == 41664u);
    CHECK(worst <= 5);
    REQUIRE(gt.size() > 100);
    for (std::size_t i = 0; i < gt.size(); i += 50)
        CHECK(gt[i].pose.yaw == doctest::Approx(options.yaw->yaw_rad(gt[i].stamp_s - r.first_spoke_s)).epsilon(1e-4));
    MESSAGE("4G zigzag: " << spokes << " spokes rewritten, worst angle error vs psi(arrival) " << worst
                          << " spokes, period " << r.rotation_period_s << " s");
}

TEST_CASE("heading of the spokes reaches the frames: the newest spoke's, turned with the boat") {
    test::ScratchDir scratch("navico-heading");
    const std::string in = (scratch.path / "in.pcap").string();
    const std::string out = (scratch.path / "out.pcap").string();
    const std::uint16_t heading = 0x4000 | 1024;  // 90 deg
    write_synthetic_capture(in, 5, 2.5, heading, 195.0);
    NavicoRewriteOptions options;
    options.yaw = parse_yaw_profile("constant:3");
    rewrite_navico_capture(in, out, options);
    StreamOptions stream;
    stream.assembler.image_size_px = 128;
    for (const std::string& path : {in, out}) {
        auto source = open_stream_source(path, stream);
        REQUIRE(source);
        std::size_t frames = 0;
        while (auto f = source->next()) {
            REQUIRE(f->heading_rad);
            const RadarFrame frame = decode_source_frame(std::move(*f));
            REQUIRE(frame.heading_rad);
            // Heading falls by psi(t) (the boat turns counter-clockwise), to the 4096-unit resolution.
            const double psi = path == in ? 0.0 : 3.0 * std::numbers::pi / 180 * (frame.stamp_s - 1.7e9);
            CHECK(std::abs(std::remainder(*frame.heading_rad - (std::numbers::pi / 2 - psi), 2 * std::numbers::pi)) <
                  2 * std::numbers::pi / 4096 + 1e-3);
            ++frames;
        }
        CHECK(frames >= 4);
    }
    // A stream without heading gives frames without one.
    const std::string none = (scratch.path / "none.pcap").string();
    write_synthetic_capture(none, 3, 2.5, 0x8000, 195.0);
    auto source = open_stream_source(none, stream);
    std::size_t frames = 0;
    while (auto f = source->next()) {
        CHECK(!f->heading_rad);
        ++frames;
    }
    CHECK(frames >= 2);
}
