#pragma once
// `lodestar replay SEQ --listen tcp://127.0.0.1:0 --rate max` into `lodestar run tcp://127.0.0.1:PORT`, in-process:
// the streamed run of a sequence that the graph-level tests compare with its file run.
#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <future>
#include <stdexcept>
#include <thread>

#include "io/net/pcap_source.hpp"
#include "io/net/socket.hpp"
#include "jobs/replay_job.hpp"
#include "jobs/run_job.hpp"

namespace lodestar::test {

struct StreamedRun {
    graph::RunReport report;     ///< the client's run
    graph::ReplayReport replay;  ///< the server's count of what it sent
};

/// Serves `seq` on an ephemeral loopback port and runs `config` on the stream, evaluated against
/// `seq/groundtruth.tum`; the outputs go to `out`.
inline StreamedRun replay_into_run(const std::filesystem::path& seq, const std::filesystem::path& out,
                                   const Config& config = preset_config("simulator")) {
    std::promise<std::uint16_t> listening;
    graph::ReplayRequest replay;
    replay.input = seq.string();
    replay.listen = "tcp://127.0.0.1:0";
    replay.rate = io::SpokeRate::Max;
    replay.client_wait_s = 30.0;
    replay.on_listening = [&](std::uint16_t port) { listening.set_value(port); };
    auto served = std::async(std::launch::async, [&] { return graph::replay_to_tcp(replay); });
    const std::uint16_t port = listening.get_future().get();
    graph::RunRequest request;
    request.input = fmt::format("tcp://127.0.0.1:{}", port);
    request.output_dir = out;
    request.config = config;
    request.ground_truth = seq / "groundtruth.tum";
    request.progress = false;
    StreamedRun r;
    r.report = graph::run_job(request);
    r.replay = served.get();
    return r;
}

/// A UDP port on the loopback interface that nobody has bound (probed, so another process could take it between
/// the probe and its use; tests only).
inline std::uint16_t free_udp_port() {
    const int probe = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (probe < 0 || ::bind(probe, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
        throw std::runtime_error("free_udp_port: cannot bind a probe socket");
    socklen_t len = sizeof a;
    ::getsockname(probe, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(probe);
    return ntohs(a.sin_port);
}

/// Waits until some socket has bound UDP `port` (a probe bind without SO_REUSEADDR fails with EADDRINUSE).
inline bool wait_until_udp_port_bound(std::uint16_t port, double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < deadline) {
        const int probe = ::socket(AF_INET, SOCK_DGRAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(port);
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        const bool bound = ::bind(probe, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 && errno == EADDRINUSE;
        ::close(probe);
        if (bound) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

struct SentCapture {
    std::uint64_t datagrams = 0;
    double first_capture_s = 0.0;  ///< capture time of the first datagram
    double first_wall_s = 0.0;     ///< io::wall_time_s() when it was sent (the clock of live spoke times)
    double speedup = 1.0;
    /// The capture time of a live stamp: the sender kept datagram k at first_wall_s + (t_k - t_0) / speedup.
    double capture_time(double wall_s) const { return first_capture_s + (wall_s - first_wall_s) * speedup; }
};

/// Sends every UDP datagram of a capture to 127.0.0.1:port, paced by the capture's times divided by `speedup`
/// (on an absolute schedule, so a late send does not delay the rest): a radar's multicast stream, as unicast,
/// time-compressed.
inline SentCapture send_capture_udp(const std::filesystem::path& pcap, std::uint16_t port, double speedup) {
    io::PcapUdpReader reader(pcap.string());
    const int sender = ::socket(AF_INET, SOCK_DGRAM, 0);
    if (sender < 0) throw std::runtime_error("send_capture_udp: socket failed");
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    SentCapture sent;
    sent.speedup = speedup;
    const auto start = std::chrono::steady_clock::now();
    while (auto d = reader.next()) {
        if (sent.datagrams == 0) {
            sent.first_capture_s = d->time_s;
            sent.first_wall_s = io::wall_time_s();
        }
        std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                  std::chrono::duration<double>((d->time_s - sent.first_capture_s) / speedup)));
        ::sendto(sender, d->payload.data(), d->payload.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
        ++sent.datagrams;
    }
    ::close(sender);
    return sent;
}

}  // namespace lodestar::test
