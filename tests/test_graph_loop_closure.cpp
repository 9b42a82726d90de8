// Loop closure end to end (issue 16, docs/loop-closure.md): simulated voyages that come back are corrected by the
// pose graph; a voyage that never revisits, through a marina of identical piers, closes no loop and keeps its
// odometry; the optimised trajectory does not depend on the thread count; a TCP stream gets it too.
#include <doctest/doctest.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "eval/metrics.hpp"
#include "io/formats/trajectory_io.hpp"
#include "jobs/run_job.hpp"
#include "jobs/simulate_job.hpp"
#include "stream_support.hpp"
#include "test_support.hpp"

using namespace lodestar;
namespace fs = std::filesystem;

namespace {

/// A simulated voyage at 512 px / 5.42 m (the test size), written once per scenario and frame count.
fs::path voyage(const std::string& scenario, int frames) {
    static test::ScratchDir dir("loop-closure");
    const fs::path seq = dir.path / fmt::format("{}-{}", scenario, frames);
    if (!fs::exists(seq / "groundtruth.tum")) {
        sim::ScenarioOptions o;
        o.scenario = scenario;
        o.frames = frames;
        o.size_px = 512;
        o.resolution_m = 5.42;
        graph::simulate_to_sequence(o, seq, 0, true, false);
    }
    return seq;
}

graph::RunReport run(const fs::path& seq, const fs::path& out, bool loop_closure, int threads = 2) {
    graph::RunRequest r;
    r.input = seq.string();
    r.output_dir = out;
    r.config = preset_config("simulator");
    r.config.loop_closure.enabled = loop_closure;
    r.config.pipeline.threads = threads;
    r.progress = false;
    return graph::run_job(r);
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// The ground-truth pose at a frame stamp (the nearest; a stream's frame numbers need not be the file's).
Pose2 truth_at(const Trajectory& truth, double stamp_s) {
    const auto it = std::lower_bound(truth.begin(), truth.end(), stamp_s,
                                     [](const StampedPose& p, double t) { return p.stamp_s < t; });
    if (it == truth.end()) return truth.back().pose;
    if (it != truth.begin() && stamp_s - std::prev(it)->stamp_s < it->stamp_s - stamp_s) return std::prev(it)->pose;
    return it->pose;
}

/// Accepted loops whose relative pose is more than 5 m or 2 degrees from the truth. `to_truth_time` maps a run's
/// stamps onto the truth's clock (a live stream stamps frames by arrival).
int false_loops(const LoopClosure& lc, const Trajectory& truth, int& accepted,
                const std::function<double(double)>& to_truth_time = [](double t) { return t; }) {
    int wrong = 0;
    accepted = 0;
    for (const LoopCandidateRecord& r : lc.candidates()) {
        if (r.decision != "accepted") continue;
        ++accepted;
        const LoopVerification& v = r.verification;
        const Pose2 t = truth_at(truth, to_truth_time(r.candidate_stamp_s)).inverse() *
                        truth_at(truth, to_truth_time(r.query_stamp_s));
        const bool right = std::hypot(t.x - v.T_candidate_query.x, t.y - v.T_candidate_query.y) < 5.0 &&
                           std::abs(wrap_angle(t.yaw - v.T_candidate_query.yaw)) < deg_to_rad(2.0);
        if (!right) ++wrong;
    }
    return wrong;
}

struct Scores {
    double odometry_ape = 0.0, optimised_ape = 0.0;
    int accepted = 0, wrong = 0;
    LoopClosureCounts counts;
};

Scores score(const graph::RunReport& report, const fs::path& seq) {
    REQUIRE(report.evaluation);
    REQUIRE(report.evaluation_optimised);
    REQUIRE(report.stats.loop_closure);
    REQUIRE(report.stats.loop_closure->loop_closure);
    CHECK(report.stats.loop_closure->error.empty());
    Scores s;
    s.odometry_ape = report.evaluation->ape_translation_m.rmse;
    s.optimised_ape = report.evaluation_optimised->ape_translation_m.rmse;
    const LoopClosure& lc = *report.stats.loop_closure->loop_closure;
    s.counts = lc.counts();
    s.wrong = false_loops(lc, io::read_tum(seq / "groundtruth.tum"), s.accepted);
    return s;
}

}  // namespace

TEST_CASE("loop closure: a circuit driven three times, APE of the optimised trajectory under 0.4 of the odometry's") {
    if (test::thread_sanitized_build()) {
        MESSAGE("skipped under ThreadSanitizer: an accuracy check; the 1-vs-2-thread and tcp:// cases run the same "
                "loop-closure threads");
        return;
    }
    // Three laps (410 frames, 4.1 km); under the sanitizers two laps, and there the improvement is checked, not its
    // size. The target is a third: met while the odometry drifted by 4.0 m RMS (0.79 m optimised, 0.20);
    // with keyframes 16 px apart (2026-12-24) the odometry gives 2.34 m and the optimised 0.82 m, 0.35: the loops'
    // own error (0.1-0.9 m at 100-145 m apart) is the floor, not the odometry.
    const int frames = test::sanitized_build() ? 280 : 410;
    const fs::path seq = voyage("circuit-laps", frames);
    test::ScratchDir out("lc-circuit");
    const graph::RunReport report = run(seq, out.path, true);
    const Scores s = score(report, seq);
    MESSAGE("circuit-laps, " << frames << " frames: APE " << s.odometry_ape << " m odometry, " << s.optimised_ape
                              << " m optimised; " << s.counts.candidates << " candidates, " << s.counts.verified
                              << " verified, " << s.counts.loops << " loops kept, " << s.wrong << " false");
    CHECK(s.wrong == 0);
    CHECK(s.counts.loops >= 5);
    if (!test::sanitized_build())
        CHECK(s.optimised_ape <= 0.4 * s.odometry_ape);
    else
        CHECK(s.optimised_ape < s.odometry_ape);
    // The outputs: the optimised trajectory (one pose per frame), every candidate in loops.csv, the counts.
    CHECK(io::read_tum(out.path / "trajectory.optimized.tum").size() == report.poses_written);
    CHECK(fs::exists(out.path / "trajectory.optimized.kitti"));
    CHECK(fs::file_size(out.path / "map.optimized.pcd") > 1000);
    std::ifstream csv(out.path / "loops.csv");
    std::string line;
    std::uint64_t rows = 0;
    std::getline(csv, line);
    CHECK(line.rfind("query_seq,candidate_seq,", 0) == 0);
    while (std::getline(csv, line)) ++rows;
    CHECK(rows == s.counts.candidates);
    CHECK(report.summary["loop_closure"]["loops"] == s.counts.loops);
    CHECK(report.summary["loop_closure"]["candidates"] == s.counts.candidates);
    CHECK(report.summary.contains("evaluation_optimized"));
}

TEST_CASE("loop closure: a ferry route there and back, the return leg closes loops with the opposite heading") {
    if (test::thread_sanitized_build()) {
        MESSAGE("skipped under ThreadSanitizer: an accuracy check; the 1-vs-2-thread and tcp:// cases run the same "
                "loop-closure threads");
        return;
    }
    const int frames = test::sanitized_build() ? 220 : 280;
    const fs::path seq = voyage("ferry-there-and-back", frames);
    test::ScratchDir out("lc-ferry");
    const Scores s = score(run(seq, out.path, true), seq);
    MESSAGE("ferry-there-and-back: APE " << s.odometry_ape << " m odometry, " << s.optimised_ape << " m optimised; "
                                         << s.counts.loops << " loops kept, " << s.wrong << " false");
    CHECK(s.wrong == 0);
    CHECK(s.counts.loops >= 3);
    CHECK(s.optimised_ape <= s.odometry_ape);
}

TEST_CASE("loop closure: a marina of identical piers, never revisited, closes no loop and keeps the odometry") {
    if (test::thread_sanitized_build()) {
        MESSAGE("skipped under ThreadSanitizer: an accuracy check; the 1-vs-2-thread and tcp:// cases run the same "
                "loop-closure threads");
        return;
    }
    const int frames = test::sanitized_build() ? 120 : 200;
    const fs::path seq = voyage("aliasing-marina", frames);
    test::ScratchDir on("lc-alias-on"), off("lc-alias-off");
    const graph::RunReport with = run(seq, on.path, true);
    const graph::RunReport without = run(seq, off.path, false);
    const Scores s = score(with, seq);
    MESSAGE("aliasing-marina: " << s.counts.candidates << " candidates, " << s.counts.verified << " verified, "
                                << s.accepted << " accepted; APE " << s.odometry_ape << " m -> " << s.optimised_ape);
    CHECK(s.counts.candidates > 0);  // the identical piers are retrieved as candidates ...
    CHECK(s.accepted == 0);          // ... and none is accepted
    CHECK(s.optimised_ape == doctest::Approx(s.odometry_ape).epsilon(1e-9));
    // Loop closure never touches the causal odometry: trajectory.tum is bit-identical with it off.
    CHECK(slurp(on.path / "trajectory.tum") == slurp(off.path / "trajectory.tum"));
    CHECK(without.summary["loop_closure"]["enabled"] == false);
    CHECK(!fs::exists(off.path / "trajectory.optimized.tum"));
}

TEST_CASE("loop closure: the optimised trajectory is bit-identical at 1 and 2 threads") {
    const int frames = test::sanitized_build() ? 160 : 200;
    const fs::path seq = voyage("circuit-laps", frames);
    test::ScratchDir one("lc-threads-1"), two("lc-threads-2");
    const graph::RunReport a = run(seq, one.path, true, 1);
    const graph::RunReport b = run(seq, two.path, true, 2);
    REQUIRE(a.stats.loop_closure);
    REQUIRE(a.stats.loop_closure->loop_closure);
    CHECK(a.stats.loop_closure->loop_closure->counts().loops > 0);
    CHECK(slurp(one.path / "trajectory.tum") == slurp(two.path / "trajectory.tum"));
    CHECK(slurp(one.path / "trajectory.optimized.tum") == slurp(two.path / "trajectory.optimized.tum"));
    CHECK(slurp(one.path / "loops.csv") == slurp(two.path / "loops.csv"));
}

TEST_CASE("loop closure on a tcp:// stream: the optimised trajectory is written at the end of the stream") {
    // 200 frames: at 160 the stream's odometry carries a ~3.5 m offset from its first frames, which true loops
    // spread over the lap (docs/loop-closure.md); under ThreadSanitizer 160 frames and no accuracy check.
    const int frames = test::thread_sanitized_build() ? 160 : 200;
    const fs::path seq = voyage("circuit-laps", frames);
    test::ScratchDir out("lc-tcp");
    test::StreamedRun streamed = test::replay_into_run(seq, out.path);
    const graph::RunReport& report = streamed.report;
    REQUIRE(report.stats.loop_closure);
    REQUIRE(report.stats.loop_closure->loop_closure);
    const Scores s = score(report, seq);
    MESSAGE("circuit-laps over TCP, " << report.stats.frames_read << " frames: APE " << s.odometry_ape << " m -> "
                                       << s.optimised_ape << " m, " << s.counts.loops << " loops");
    CHECK(s.wrong == 0);
    CHECK(s.counts.loops > 0);
    if (!test::thread_sanitized_build()) CHECK(s.optimised_ape < s.odometry_ape);
    CHECK(io::read_tum(out.path / "trajectory.optimized.tum").size() == report.poses_written);
    // The first frame's sweep is not de-skewed (no velocity yet): it is never a place keyframe (loops to it were
    // 3-5 m off along track, the false loop of this voyage at 160 frames).
    const auto keyframes = report.stats.loop_closure->loop_closure->keyframes();
    REQUIRE(!keyframes.empty());
    CHECK(keyframes.front().seq > 0);
}

TEST_CASE("loop closure on a live navico:// stream: the simulated circuit as Navico packets over UDP") {
    // The voyage's spokes as Navico packets (`lodestar simulate --format navico-pcap`), sent to a unicast
    // navico:// source on the loopback interface as a radar sends them. Live spoke times are arrival times, so the
    // 200 revolutions (500 s) are sent ten times faster than the capture's clock: every limit of the configuration
    // that is in seconds is scaled by the same factor (speeds and rates up, the candidates' time gap down), and the
    // frames' stamps are mapped back onto the capture's clock to be scored.
    if (test::thread_sanitized_build()) {
        MESSAGE("skipped under ThreadSanitizer: a paced live stream that the instrumented pipeline cannot keep up "
                "with; the tcp:// case runs the same loop-closure threads");
        return;
    }
    constexpr double speedup = 10.0;
    static test::ScratchDir dir("lc-navico");
    sim::ScenarioOptions o;
    o.scenario = "circuit-laps";
    o.frames = 200;
    const fs::path pcap = dir.path / "circuit.pcap";
    graph::simulate_to_navico_pcap(o, pcap, true, false);
    const Trajectory truth = io::read_tum(dir.path / "circuit.tum");

    Config config = preset_config("simulator");
    config.loop_closure.enabled = true;
    config.pipeline.threads = 2;
    RegistrationConfig& reg = config.registration;
    reg.max_speed_m_s *= speedup;
    reg.max_yaw_rate_deg_s *= speedup;
    reg.max_yaw_acceleration_deg_s2 *= speedup * speedup;
    reg.deskew_refine_speed_m_s *= speedup;
    reg.deskew_refine_yaw_rate_deg_s *= speedup;
    reg.partial_deskew_refine_yaw_rate_deg_s *= speedup;
    config.loop_closure.database.min_time_gap_s /= speedup;

    const std::uint16_t port = test::free_udp_port();
    test::ScratchDir out("lc-navico-out");
    graph::RunRequest request;
    request.input = fmt::format("navico://127.0.0.1:{}?idle_timeout=3", port);
    request.output_dir = out.path;
    request.config = config;
    request.source_options.stream.nominal_rotation_period_s = 2.5 / speedup;
    request.source_options.stream.udp_queue_datagrams = 4096;
    request.progress = false;
    auto running = std::async(std::launch::async, [&] { return graph::run_job(request); });
    REQUIRE(test::wait_until_udp_port_bound(port, 10.0));
    const test::SentCapture sent = test::send_capture_udp(pcap, port, speedup);
    const graph::RunReport report = running.get();

    REQUIRE(report.stats.loop_closure);
    REQUIRE(report.stats.loop_closure->loop_closure);
    CHECK(report.stats.loop_closure->error.empty());
    CHECK(report.accounting.reconciled);
    const auto map_stamps = [&](Trajectory t) {
        for (StampedPose& p : t) p.stamp_s = sent.capture_time(p.stamp_s);
        return t;
    };
    const Trajectory odometry = map_stamps(io::read_tum(out.path / "trajectory.tum"));
    const Trajectory optimised = map_stamps(io::read_tum(out.path / "trajectory.optimized.tum"));
    CHECK(optimised.size() == report.poses_written);
    eval::EvaluationOptions eo;
    eo.association.max_time_difference_s = 0.1;  // the truth is sampled every 10 ms; arrival jitter x 10
    const eval::EvaluationReport odometry_eval = eval::evaluate(odometry, truth, eo);
    const eval::EvaluationReport optimised_eval = eval::evaluate(optimised, truth, eo);
    const LoopClosure& lc = *report.stats.loop_closure->loop_closure;
    int accepted = 0;
    const int wrong = false_loops(lc, truth, accepted, [&](double t) { return sent.capture_time(t); });
    MESSAGE("circuit-laps over navico:// (" << sent.datagrams << " datagrams at x" << speedup << ", "
                                            << report.stats.frames_read << " frames): APE "
                                            << odometry_eval.ape_translation_m.rmse << " m -> "
                                            << optimised_eval.ape_translation_m.rmse << " m, " << lc.counts().loops
                                            << " loops of " << lc.counts().candidates << " candidates, " << wrong
                                            << " false");
    CHECK(report.stats.frames_read >= 195);
    CHECK(odometry_eval.association.matched >= 190);
    CHECK(wrong == 0);
    CHECK(lc.counts().loops >= 2);
    CHECK(optimised_eval.ape_translation_m.rmse < odometry_eval.ape_translation_m.rmse);
}
