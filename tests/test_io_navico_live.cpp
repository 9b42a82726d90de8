// Live Navico UDP reception: the HALO capture replayed onto the loopback interface with tcpreplay (root only)
// must give what the capture gives when read as a file.
#include <doctest/doctest.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "io/net/stream_sources.hpp"
#include "stream_support.hpp"  // free_udp_port
#include "test_support.hpp"

using namespace lodestar;
using namespace lodestar::io;

namespace {

bool have_tcpreplay() {
    return std::system("command -v tcpreplay >/dev/null 2>&1") == 0;
}

std::uint64_t other(const SourceCounters& c, const std::string& key) {
    auto it = c.other.find(key);
    return it == c.other.end() ? 0 : it->second;
}

std::vector<SourceFrame> drain(FrameSource& source) {
    std::vector<SourceFrame> out;
    while (auto f = source.next()) out.push_back(std::move(*f));
    return out;
}

}  // namespace

TEST_CASE("HALO capture replayed onto lo is received like the file") {
    const auto path = test::data_dir() / "navico-captures" / "halo_and_0183.pcap";
    if (!std::filesystem::exists(path)) {
        MESSAGE("skipped: HALO capture not found at " << path.string());
        return;
    }
    if (::geteuid() != 0 || !have_tcpreplay()) {
        MESSAGE("skipped: needs root and tcpreplay to replay onto lo");
        return;
    }
    StreamOptions o;
    o.assembler.image_size_px = 512;
    auto file = open_stream_source(path.string(), o);
    REQUIRE(file);
    const auto from_file = drain(*file);
    const SourceCounters file_counts = file->counters();

    StreamOptions live_options = o;
    live_options.idle_timeout_s = 3.0;
    live_options.beacon_timeout_s = 20.0;
    // Spoke times are arrival times: on a loaded machine (or under a sanitizer) tcpreplay may stretch a 2 s
    // revolution past the assembler's 10 s revolution timeout, which would drop it. The timeout is not what this
    // test checks, so it allows any pace.
    live_options.assembler.timeout_s = 120.0;
    auto live = open_stream_source("navico://236.6.9.51:7059?interface=127.0.0.1", live_options);
    auto autodetect = open_stream_source("navico://auto?interface=127.0.0.1", live_options);
    auto* live_udp = dynamic_cast<NavicoUdpSource*>(live.get());
    auto* auto_udp = dynamic_cast<NavicoUdpSource*>(autodetect.get());
    REQUIRE(live_udp);
    REQUIRE(auto_udp);
    REQUIRE(live_udp->wait_until_receiving(5.0));

    // A watchdog keeps the test bounded whatever happens to the replay.
    std::atomic<bool> finished{false};
    std::thread watchdog([&] {
        for (int i = 0; i < 300 && !finished; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
        live->request_stop();
        autodetect->request_stop();
    });
    int replay_status = -1;
    std::thread replay([&] {
        const std::string cmd = "tcpreplay -q -i lo '" + path.string() + "' >/dev/null 2>&1";
        replay_status = std::system(cmd.c_str());
    });
    std::vector<SourceFrame> from_auto;
    std::thread auto_reader([&] { from_auto = drain(*autodetect); });
    const auto from_live = drain(*live);
    replay.join();
    auto_reader.join();
    finished = true;
    watchdog.join();
    CHECK(replay_status == 0);

    const SourceCounters live_counts = live->counters();
    MESSAGE("live: " << other(live_counts, "udp_datagrams") << " datagrams, " << other(live_counts, "navico_spokes")
                     << " spokes, " << from_live.size() << " revolutions, queue drops "
                     << other(live_counts, "udp_dropped_queue_full") << ", rotation period "
                     << live_udp->meta().rotation_period_s << " s");
    CHECK(other(live_counts, "navico_spokes") == other(file_counts, "navico_spokes"));
    CHECK(other(live_counts, "navico_spokes") == 6528);
    CHECK(other(live_counts, "udp_dropped_queue_full") == 0);
    REQUIRE(from_live.size() == from_file.size());
    CHECK(from_live.size() == 3);
    for (std::size_t i = 0; i < from_live.size(); ++i) {
        CAPTURE(i);
        CHECK(cv::countNonZero(from_live[i].image != from_file[i].image) == 0);
        CHECK(from_live[i].meta.resolution_m_per_px == from_file[i].meta.resolution_m_per_px);
    }
    // Arrival times are the replay's: tcpreplay on a loaded machine may stretch time, so the measured rotation
    // period must scale with the replay's own pace (stamp spacing), not equal the capture's.
    const double file_span = from_file.back().stamp_s - from_file.front().stamp_s;
    const double live_span = from_live.back().stamp_s - from_live.front().stamp_s;
    const double pace = live_span / file_span;
    MESSAGE("replay pace " << pace << " x capture time");
    CHECK(pace > 0.8);  // never faster than the capture (how much slower depends on the machine's load)
    // The period is estimated from arrival times, which follow tcpreplay's (load-dependent) pace: report it.
    MESSAGE("rotation period: live " << from_live.back().meta.rotation_period_s << " s, file "
                                     << from_file.back().meta.rotation_period_s << " s");
    CHECK(from_live.back().meta.rotation_period_s > 0.5 * from_file.back().meta.rotation_period_s);
    // navico://auto learnt the data group from the beacon in the capture.
    REQUIRE(auto_udp->data_endpoint());
    CHECK(auto_udp->data_endpoint()->to_string() == "236.6.9.51:7059");
    MESSAGE("navico://auto: learnt " << auto_udp->data_endpoint()->to_string() << ", " << from_auto.size()
                                     << " revolutions, " << other(autodetect->counters(), "navico_spokes")
                                     << " spokes after the beacon");
}

namespace {
std::vector<std::uint8_t> synthetic_frame(int angle_raw) {
    std::vector<std::uint8_t> f(8 + 32 * 536, 0);
    f[0] = 0x01;
    f[5] = 32;
    f[7] = 0x02;
    for (int i = 0; i < 32; ++i) {
        std::uint8_t* h = f.data() + 8 + i * 536;
        h[0] = 24;
        h[1] = 0x02;
        h[6] = 0x80;
        const int a = (angle_raw + 2 * i) % 4096;
        h[8] = a & 0xFF;
        h[9] = a >> 8;
        h[11] = 0x80;
        h[12] = 0x0c;
        h[13] = 0x03;
        for (int b = 0; b < 512; ++b) h[24 + b] = static_cast<std::uint8_t>(b + a);
    }
    return f;
}
}  // namespace

TEST_CASE("live UDP: a full datagram queue drops and counts; malformed datagrams are counted; stop is prompt") {
    // Unicast to an ephemeral loopback port: works without root.
    const std::uint16_t port = test::free_udp_port();
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);

    StreamOptions o;
    o.assembler.image_size_px = 64;
    o.udp_queue_datagrams = 8;
    o.idle_timeout_s = 1.0;
    auto source = open_stream_source("navico://127.0.0.1:" + std::to_string(port), o);
    auto* udp = dynamic_cast<NavicoUdpSource*>(source.get());
    REQUIRE(udp);
    REQUIRE(udp->wait_until_receiving(5.0));
    const int sender = ::socket(AF_INET, SOCK_DGRAM, 0);
    int sndbuf = 4 << 20;
    ::setsockopt(sender, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
    const int frames = 64 * 3;  // three revolutions, sent faster than anyone reads
    for (int k = 0; k < frames; ++k) {
        const auto f = synthetic_frame((64 * k) % 4096);
        ::sendto(sender, f.data(), f.size(), 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
        if (k % 10 == 0) {
            const std::uint8_t junk[5] = {1, 2, 3, 4, 5};
            ::sendto(sender, junk, sizeof junk, 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
        }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the receiver fills its queue meanwhile
    ::close(sender);
    const auto got = drain(*source);
    const SourceCounters c = source->counters();
    const std::uint64_t received = other(c, "udp_datagrams");
    const std::uint64_t dropped = other(c, "udp_dropped_queue_full");
    MESSAGE("live UDP: " << received << " datagrams queued, " << dropped << " dropped with a queue of 8, " << got.size()
                         << " frames");
    CHECK(received >= 8);
    CHECK(dropped > 0);
    CHECK(received + dropped <= static_cast<std::uint64_t>(frames + frames / 10 + 1));
    CHECK(other(c, "navico_spokes") == 32 * (received - other(c, "navico_frame_too_short")));

    // request_stop from another thread ends a waiting next() promptly.
    StreamOptions forever = o;
    forever.idle_timeout_s = 0.0;
    auto waiting = open_stream_source("navico://127.0.0.1:" + std::to_string(port), forever);
    std::thread stopper([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        waiting->request_stop();
    });
    const auto t0 = std::chrono::steady_clock::now();
    CHECK(!waiting->next());
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2));
    stopper.join();
}
