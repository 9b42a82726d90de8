#include "jobs/run_job.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <thread>

#include "eval/report.hpp"
#include "eval/run_health.hpp"
#include "io/outputs/atomic_file.hpp"
#include "io/config_io.hpp"
#include "io/net/pcap_source.hpp"
#include "io/process_info.hpp"
#include "io/outputs/progress.hpp"
#include "io/outputs/loop_outputs.hpp"
#include "io/outputs/run_outputs.hpp"
#include "io/formats/sequence.hpp"
#include "io/formats/trajectory_io.hpp"

namespace lodestar::graph {

namespace {

constexpr std::size_t kSkipMessagesShown = 20;
constexpr std::size_t kSkipMessagesKept = 200;

nlohmann::json yaml_to_json(const YAML::Node& node) {
    switch (node.Type()) {
        case YAML::NodeType::Map: {
            nlohmann::json out = nlohmann::json::object();
            for (const auto& kv : node) out[kv.first.as<std::string>()] = yaml_to_json(kv.second);
            return out;
        }
        case YAML::NodeType::Sequence: {
            nlohmann::json out = nlohmann::json::array();
            for (const auto& item : node) out.push_back(yaml_to_json(item));
            return out;
        }
        case YAML::NodeType::Scalar: {
            const std::string text = node.Scalar();
            if (text == "true") return true;
            if (text == "false") return false;
            try {
                std::size_t used = 0;
                const long long i = std::stoll(text, &used);
                if (used == text.size()) return i;
                const double d = std::stod(text, &used);
                if (used == text.size()) return d;
            } catch (const std::exception&) {
            }
            return text;
        }
        default: return nullptr;
    }
}

nlohmann::json stage_json(const PipelineStats& stats) {
    nlohmann::json stages = nlohmann::json::object();
    for (int s = 0; s < kStageCount; ++s) {
        const LatencyHistogram& h = stats.stage_latency[s];
        stages[stage_name(static_cast<Stage>(s))] = {{"frames", h.count()},
                                                     {"mean_ms", h.mean_s() * 1e3},
                                                     {"p99_ms", h.quantile_s(0.99) * 1e3},
                                                     {"max_ms", h.max_s() * 1e3}};
    }
    return stages;
}

std::uint64_t sum(const std::map<std::string, std::uint64_t>& m) {
    return std::accumulate(m.begin(), m.end(), std::uint64_t{0}, [](std::uint64_t a, const auto& kv) {
        return a + kv.second;
    });
}

std::string signal_name(int signo) {
    switch (signo) {
        case 0: return "";
        case SIGINT: return "SIGINT";
        case SIGTERM: return "SIGTERM";
        default: return fmt::format("signal {}", signo);
    }
}

/// Watches the stop flag (and an output failure) from its own thread, so that a stop reaches a source that is
/// blocked waiting for data: it asks the source to stop and raises the pipeline's stop flag.
class StopWatcher {
public:
    StopWatcher(io::FrameSource& source, std::atomic<bool>* external, std::atomic<bool>& output_failed)
        : source_(source), external_(external), output_failed_(output_failed) {
        thread_ = std::thread([this] {
            while (!done_.load()) {
                if ((external_ && external_->load()) || output_failed_.load()) {
                    stop_ = true;
                    source_.request_stop();
                    return;
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(20));
            }
        });
    }
    ~StopWatcher() { join(); }
    void join() {
        done_ = true;
        if (thread_.joinable()) thread_.join();
    }
    std::atomic<bool>* flag() { return &stop_; }

private:
    io::FrameSource& source_;
    std::atomic<bool>* external_;
    std::atomic<bool>& output_failed_;
    std::atomic<bool> stop_{false};
    std::atomic<bool> done_{false};
    std::thread thread_;
};

/// The loop-closure part of summary.json.
nlohmann::json loop_closure_json(const LoopClosureRun& run, double path_length_m) {
    nlohmann::json j;
    j["enabled"] = true;
    j["error"] = run.error.empty() ? nlohmann::json() : nlohmann::json(run.error);
    j["place_keyframes_open_sea"] = run.place_keyframes_skipped;
    const LoopClosureCounts c = run.loop_closure ? run.loop_closure->counts() : LoopClosureCounts{};
    j["keyframes"] = c.keyframes;
    j["candidates"] = c.candidates;
    j["verified"] = c.verified;
    j["rejected"] = c.rejected_by_verification + c.rejected_by_pose_graph;
    j["rejected_by_verification"] = c.rejected_by_verification;
    j["rejected_by_pose_graph"] = c.rejected_by_pose_graph;
    j["loops"] = c.loops;
    j["optimisations"] = c.optimisations;
    const std::size_t bytes = run.loop_closure ? run.loop_closure->memory_bytes() : 0;
    j["memory_bytes"] = bytes;
    j["memory_bytes_per_keyframe"] = c.keyframes > 0 ? static_cast<double>(bytes) / c.keyframes : 0.0;
    j["memory_bytes_per_km"] = path_length_m > 0 ? bytes / (path_length_m / 1000.0) : 0.0;
    j["loop_closure_seconds"] = run.loop_closure ? run.loop_closure->seconds() : 0.0;
    j["place_descriptor_seconds"] = run.place_seconds;
    return j;
}

}  // namespace

std::string skip_reason_key(const FrameOutcome& o) {
    const std::string& category = o.skip_category.empty() ? std::string("unknown") : o.skip_category;
    if (category != "decode") return category;
    const std::string& m = o.skip_reason;
    auto has = [&](const char* text) { return m.find(text) != std::string::npos; };
    if (has("not a readable PNG") || has("cannot decode image")) return "decode: unreadable image";
    if (has("metadata says") || has("expected square")) return "decode: wrong image size";
    if (has("not 8-bit")) return "decode: wrong pixel type";
    if (has("no image data")) return "decode: no image data";
    return "decode: other";
}

FrameAccounting account_frames(const PipelineStats& stats, const io::SourceCounters& source,
                               const std::map<std::string, std::uint64_t>& sink_skip_reasons) {
    FrameAccounting a;
    const std::uint64_t source_skipped = sum(source.skipped);
    a.delivered = source.frames_read + source_skipped;
    a.processed = stats.frames_processed;
    a.skipped = stats.frames_skipped;
    a.dropped = sum(source.dropped);
    a.read = a.delivered + a.dropped;
    a.dropped_by_reason = source.dropped;
    for (const auto& [reason, n] : sink_skip_reasons)
        if (n > 0) a.skipped_by_reason[reason] += n;
    for (const auto& [reason, n] : source.skipped)
        if (n > 0) a.skipped_by_reason["source: " + reason] += n;

    auto check = [&](bool ok, std::string what) {
        if (!ok) a.mismatches.push_back(std::move(what));
    };
    check(a.delivered == stats.frames_received,
          fmt::format("the source counts {} frames handed over, the pipeline received {}", a.delivered,
                      stats.frames_received));
    check(stats.frames_received == stats.frames_read,
          fmt::format("the pipeline received {} frames, {} reached the output", stats.frames_received,
                      stats.frames_read));
    check(stats.frames_read == stats.frames_processed + stats.frames_skipped,
          fmt::format("{} frames reached the output, {} processed + {} skipped", stats.frames_read,
                      stats.frames_processed, stats.frames_skipped));
    const auto source_category = stats.skipped.find("source");
    const std::uint64_t sink_source_skips = source_category == stats.skipped.end() ? 0 : source_category->second;
    check(sink_source_skips == source_skipped,
          fmt::format("the source marked {} frames bad, the pipeline skipped {} for the source", source_skipped,
                      sink_source_skips));
    check(sum(sink_skip_reasons) + sink_source_skips == stats.frames_skipped,
          fmt::format("skip reasons of the pipeline stages sum to {}, expected {}", sum(sink_skip_reasons),
                      stats.frames_skipped - sink_source_skips));
    check(sum(a.skipped_by_reason) == a.skipped,
          fmt::format("skipped_by_reason sums to {}, skipped is {}", sum(a.skipped_by_reason), a.skipped));
    check(sum(a.dropped_by_reason) == a.dropped,
          fmt::format("dropped_by_reason sums to {}, dropped is {}", sum(a.dropped_by_reason), a.dropped));
    check(a.read == a.processed + a.skipped + a.dropped,
          fmt::format("read {} != processed {} + skipped {} + dropped {}", a.read, a.processed, a.skipped,
                      a.dropped));
    a.reconciled = a.mismatches.empty();
    return a;
}

nlohmann::json to_json(const FrameAccounting& a) {
    return {{"read", a.read},
            {"delivered", a.delivered},
            {"processed", a.processed},
            {"skipped", a.skipped},
            {"dropped", a.dropped},
            {"skipped_by_reason", a.skipped_by_reason},
            {"dropped_by_reason", a.dropped_by_reason},
            {"reconciled", a.reconciled},
            {"mismatches", a.mismatches}};
}

std::optional<Trajectory> find_ground_truth(const std::string& input, const io::SourceOptions& options) {
    const std::filesystem::path dir(input);
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
    if (io::is_pohang_dir(dir)) return io::read_pohang_ground_truth(dir, options.pohang);
    if (io::is_moana_dir(dir)) return io::read_moana_ground_truth(dir, options.moana);
    if (io::is_sequence_dir(dir)) {
        const io::SequencePaths paths{dir};
        if (std::filesystem::exists(paths.ground_truth())) return io::read_tum(paths.ground_truth());
        return std::nullopt;
    }
    for (const auto& candidate : {dir / "radar_odometry.csv", dir / "gt" / "radar_odometry.csv"})
        if (std::filesystem::exists(candidate)) return io::read_oxford_radar_odometry(candidate);
    return std::nullopt;
}

RunReport run_job(const RunRequest& request) {
    // Refuse a bad input or output directory before any work starts.
    std::unique_ptr<io::FrameSource> source = io::open_source(request.input, request.source_options);
    std::optional<Trajectory> ground_truth;
    if (request.ground_truth)
        ground_truth = io::read_tum(*request.ground_truth);
    else
        ground_truth = find_ground_truth(request.input, request.source_options);

    const Config resolved_for_map = resolve(request.config, source->meta());
    io::RunOutputs outputs(request.output_dir, resolved_for_map.pipeline.map_voxel_m);

    io::Progress progress(fmt::format("lodestar run"), source->expected_frames(),
                          request.progress && io::stderr_is_terminal());
    // frames.csv and skipped_frames.txt grow line by line during the run (whole lines only), so that memory does
    // not grow with the voyage and a reader sees the progress.
    std::optional<io::LineFile> skipped_log, frames_csv;
    try {
        skipped_log.emplace(outputs.path("skipped_frames.txt"));
        frames_csv.emplace(outputs.path("frames.csv"),
                           "seq,stamp_s,status,x_m,y_m,yaw_rad,theta_L_rad,lodestar_confidence,lodestar_used,"
                           "theta_P_rad,input_points,surface_points,correspondences,keyframe,stale_sectors,"
                           "registration_ms,heading_deg,message");
    } catch (const io::OutputError& e) {
        throw io::InputError(fmt::format("output directory {}: {}", outputs.dir().string(), e.what()));
    }
    std::map<std::string, std::uint64_t> status_counts;
    std::map<std::string, std::uint64_t> sink_skip_reasons;
    std::vector<std::string> skip_messages;
    std::vector<std::string> output_errors;
    std::atomic<bool> output_failed{false};
    std::uint64_t done = 0, skipped = 0;
    eval::RunHealthInput health_input;
    auto write_line = [&](io::LineFile& file, const std::string& line) {
        if (file.failed()) return;  // the first failure is reported; the file ends with its last complete line
        try {
            file.write_line(line);
        } catch (const io::OutputError& e) {
            output_errors.push_back(e.what());
            output_failed = true;  // disk full: stop reading, finish the frames in flight
        }
    };

    StopWatcher watcher(*source, request.stop_requested, output_failed);
    PipelineControl control;
    control.stop_requested = watcher.flag();
    control.on_frame = [&](const FrameOutcome& o) {
        outputs.add_pose({o.stamp_s, o.odometry.T_world_body});
        outputs.add_map_points(o.odometry.map_points_world);
        const OdometryOutput& od = o.odometry;
        ++status_counts[to_string(od.status)];
        if (od.status == OdometryOutput::Status::Failed) {
            ++health_input.failed_frames;
            ++health_input.failure_reasons[eval::failure_reason_key(od.message.empty() ? o.skip_reason : od.message)];
        }
        if (od.input_points > 0) ++health_input.frames_with_features;
        std::string message = od.message;
        for (char& ch : message)
            if (ch == ',' || ch == '\n' || ch == '\r') ch = ';';
        write_line(*frames_csv,
                   fmt::format("{},{:.6f},{},{:.4f},{:.4f},{:.6f},{:.6f},{:.3f},{},{:.6f},{},{},{},{},{},{:.3f},{},{}",
                               o.seq, o.stamp_s, to_string(od.status), od.T_world_body.x, od.T_world_body.y,
                               od.T_world_body.yaw, o.lodestar ? o.lodestar->theta_rad : 0.0,
                               o.lodestar ? o.lodestar->confidence : 0.0, od.used_lodestar ? 1 : 0, od.theta_P_rad,
                               od.input_points, od.surface_points, od.correspondences, od.keyframe ? 1 : 0,
                               o.stale_sectors, od.registration_ms,
                               o.heading_rad ? fmt::format("{:.3f}", rad_to_deg(*o.heading_rad)) : std::string(),
                               message));
        ++done;
        if (!o.processed) {
            ++skipped;
            if (o.skip_category != "source") ++sink_skip_reasons[skip_reason_key(o)];
            std::string line = fmt::format("frame {}: {}", o.seq, o.skip_reason);
            for (char& ch : line)
                if (ch == '\n' || ch == '\r') ch = ' ';
            write_line(*skipped_log, line);
            if (skip_messages.size() < kSkipMessagesKept) skip_messages.push_back(line);
            if (skipped <= kSkipMessagesShown) std::fprintf(stderr, "lodestar: warning: skipped %s\n", line.c_str());
        }
        if (request.progress) progress.update(done, skipped);
    };

    RunReport report;
    try {
        report.stats = run_pipeline(*source, request.config, control);
    } catch (const PipelineSourceError& e) {
        report.stats = e.stats;
        report.fatal_error = e.what();
    }
    watcher.join();
    report.interrupted = request.stop_requested && request.stop_requested->load();
    if (request.progress) progress.finish(done, skipped);
    if (skipped > kSkipMessagesShown)
        std::fprintf(stderr, "lodestar: warning: %llu more frames skipped (see %s)\n",
                     static_cast<unsigned long long>(skipped - kSkipMessagesShown),
                     outputs.path("skipped_frames.txt").c_str());
    for (io::LineFile* file : {&*skipped_log, &*frames_csv}) {
        try {
            file->close();
        } catch (const io::OutputError& e) {
            output_errors.push_back(e.what());
        }
    }
    report.frames_csv_rows = frames_csv->lines() > 0 ? frames_csv->lines() - 1 : 0;
    report.source_counters = source->counters();
    report.poses_written = outputs.trajectory().size();
    report.accounting = account_frames(report.stats, report.source_counters, sink_skip_reasons);
    if (report.poses_written != report.stats.frames_read) {
        report.accounting.mismatches.push_back(fmt::format("{} poses for {} frames that reached the output",
                                                           report.poses_written, report.stats.frames_read));
        report.accounting.reconciled = false;
    }

    health_input.frames = report.stats.frames_read;
    health_input.resolution_m = source->meta().resolution_m_per_px;
    {
        const Trajectory& poses = outputs.trajectory();
        for (std::size_t i = 1; i < poses.size(); ++i) {
            health_input.path_length_m += (poses[i].pose.translation() - poses[i - 1].pose.translation()).norm();
            health_input.max_excursion_m = std::max(
                health_input.max_excursion_m, (poses[i].pose.translation() - poses[0].pose.translation()).norm());
        }
    }
    report.health = eval::assess_run_health(health_input);
    // A capture that ends in a damaged record (cut short, or gzip data that do not inflate) is read up to it: the
    // revolutions before it stand, but the run must say that the file ended early.
    for (const char* key : {io::kPcapTruncatedFile, io::kGzipBadData}) {
        const auto it = report.source_counters.other.find(key);
        if (it == report.source_counters.other.end() || it->second == 0) continue;
        const auto packets = report.source_counters.other.find("pcap_packets");
        report.health.warnings.push_back(fmt::format(
            "{}: the capture ends in a damaged record ({}) after {} packets; only the revolutions before it were used",
            request.input, key, packets == report.source_counters.other.end() ? 0 : packets->second));
    }

    // Loop closure: the optimised trajectory (every frame corrected with its place keyframe), loops.csv and the
    // map from the optimised poses, written before summary.json (which counts them).
    const LoopClosureRun* loops = report.stats.loop_closure.get();
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> loop_lines;
    if (loops) {
        std::vector<LoopClosureKeyframe> keyframes;
        if (loops->loop_closure) keyframes = loops->loop_closure->keyframes();
        std::size_t hint = 0;
        const Trajectory& poses = outputs.trajectory();
        report.optimised.reserve(poses.size());
        for (std::size_t seq = 0; seq < poses.size(); ++seq)  // one pose per frame, in seq order (on_frame)
            report.optimised.push_back({poses[seq].stamp_s, correct_pose(keyframes, seq, poses[seq].pose, hint)});
        auto attempt = [&](auto&& write) {
            try {
                write();
            } catch (const std::exception& e) {
                output_errors.push_back(e.what());
            }
        };
        attempt([&] { io::write_tum(outputs.path("trajectory.optimized.tum"), report.optimised); });
        attempt([&] {
            io::write_kitti(outputs.path("trajectory.optimized.kitti"), report.optimised,
                            outputs.path("trajectory.optimized.times.txt"));
        });
        std::vector<LoopCandidateRecord> records;
        if (loops->loop_closure) records = loops->loop_closure->candidates();
        attempt([&] { io::write_loops_csv(outputs.path("loops.csv"), records); });
        attempt([&] {
            io::write_points_pcd(outputs.path("map.optimized.pcd"),
                                 loops->loop_closure ? loops->loop_closure->optimised_map_points()
                                                     : std::vector<Eigen::Vector2d>{});
        });
        std::map<std::uint64_t, Eigen::Vector2d> keyframe_position;
        for (const LoopClosureKeyframe& k : keyframes) keyframe_position[k.seq] = k.T_world_optimised.translation();
        for (const LoopCandidateRecord& r : records)
            if (r.decision == "accepted")
                loop_lines.emplace_back(keyframe_position[r.verification.candidate_seq],
                                        keyframe_position[r.verification.query_seq]);
    }

    const Config& effective = report.stats.config_resolved ? report.stats.effective_config : resolved_for_map;
    if (ground_truth && outputs.trajectory().size() >= 2) {
        try {
            report.evaluation = eval::evaluate(outputs.trajectory(), *ground_truth);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "lodestar: warning: evaluation against the ground truth failed: %s\n", e.what());
        }
        if (loops && report.optimised.size() >= 2) {
            try {
                report.evaluation_optimised = eval::evaluate(report.optimised, *ground_truth);
            } catch (const std::exception& e) {
                std::fprintf(stderr, "lodestar: warning: evaluation of the optimised trajectory failed: %s\n",
                             e.what());
            }
        }
    }

    nlohmann::json& s = report.summary;
    s["input"] = request.input;
    s["source"] = source->describe();
    s["frames"] = to_json(report.accounting);
    s["frames"]["source_events"] = report.source_counters.other;
    s["frames"]["skip_messages"] = skip_messages;
    s["reconciled"] = report.accounting.reconciled;
    s["preset"] = request.config.preset;
    s["preset_chosen_by"] = request.preset_reason.empty() ? nlohmann::json() : nlohmann::json(request.preset_reason);
    s["degraded"] = report.health.degraded;
    s["health"] = eval::to_json(report.health);
    s["interrupted"] = report.interrupted;
    s["stopped_by_output_error"] = output_failed.load();  // a file could not be written: reading stopped
    const int signo = request.stop_signal ? request.stop_signal->load() : 0;
    s["stop_signal"] = report.interrupted && signo != 0 ? nlohmann::json(signal_name(signo)) : nlohmann::json();
    s["poses_written"] = report.poses_written;
    s["frames_csv_rows"] = report.frames_csv_rows;
    s["odometry_status"] = status_counts;
    s["wall_time_s"] = report.stats.wall_time_s;
    s["frames_per_second"] =
        report.stats.wall_time_s > 0 ? static_cast<double>(report.stats.frames_read) / report.stats.wall_time_s : 0.0;
    s["threads"] = report.stats.threads;
    s["max_frames_in_flight"] = report.stats.max_frames_in_flight;
    s["peak_frames_in_flight"] = report.stats.peak_frames_in_flight;
    s["stages"] = stage_json(report.stats);
    s["frame_latency_ms"] = {{"mean", report.stats.frame_latency.mean_s() * 1e3},
                             {"p99", report.stats.frame_latency.quantile_s(0.99) * 1e3}};
    s["peak_memory_bytes"] = io::peak_rss_bytes();
    s["fatal_error"] = report.fatal_error.empty() ? nlohmann::json() : nlohmann::json(report.fatal_error);
    if (report.evaluation) s["evaluation"] = eval::to_json(*report.evaluation);
    s["loop_closure"] = loops ? loop_closure_json(*loops, health_input.path_length_m)
                              : nlohmann::json{{"enabled", false}};
    if (report.evaluation_optimised) s["evaluation_optimized"] = eval::to_json(*report.evaluation_optimised);
    const std::string config_yaml = io::config_to_yaml(effective);
    s["effective_config"] = yaml_to_json(YAML::Load(config_yaml));

    io::PlotOptions plot;
    plot.title = fmt::format("lodestar: {}", std::filesystem::path(request.input).filename().string());
    if (report.evaluation) {
        plot.T_gt_est = report.evaluation->T_gt_est;
        plot.estimate_error_m = eval::translation_error_by_estimate_pose(*report.evaluation, outputs.trajectory().size());
        plot.subtitle = fmt::format("APE {:.2f} m / {:.2f} deg RMSE over {:.0f} m", report.evaluation->ape_translation_m.rmse,
                                    report.evaluation->ape_rotation_deg.rmse,
                                    report.evaluation->ground_truth_path_length_m);
    }
    if (loops && !loop_lines.empty()) {
        // Odometry, optimised trajectory and the accepted loops (the colour by error would hide the comparison).
        plot.estimate_label = "odometry";
        plot.estimate_error_m.clear();
        plot.optimised = report.optimised;
        plot.loops_world = std::move(loop_lines);
        if (report.evaluation && report.evaluation_optimised) {
            plot.T_gt_optimised = report.evaluation_optimised->T_gt_est;
            plot.subtitle = fmt::format("APE {:.2f} m odometry, {:.2f} m optimised ({} loops) over {:.0f} m",
                                        report.evaluation->ape_translation_m.rmse,
                                        report.evaluation_optimised->ape_translation_m.rmse, plot.loops_world.size(),
                                        report.evaluation->ground_truth_path_length_m);
        }
    }
    const std::vector<std::string> final_errors =
        outputs.finish(ground_truth ? &*ground_truth : nullptr, std::move(plot), s, config_yaml, output_errors);
    output_errors.insert(output_errors.end(), final_errors.begin(), final_errors.end());
    report.output_errors = std::move(output_errors);
    report.summary["output_errors"] = report.output_errors;
    return report;
}

}  // namespace lodestar::graph
