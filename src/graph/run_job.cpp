#include "graph/run_job.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <fstream>

#include "eval/report.hpp"
#include "io/config_io.hpp"
#include "io/process_info.hpp"
#include "io/progress.hpp"
#include "io/run_outputs.hpp"
#include "io/sequence.hpp"
#include "io/trajectory_io.hpp"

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

}  // namespace

std::optional<Trajectory> find_ground_truth(const std::string& input) {
    const std::filesystem::path dir(input);
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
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
        ground_truth = find_ground_truth(request.input);

    const Config resolved_for_map = resolve(request.config, source->meta());
    io::RunOutputs outputs(request.output_dir, resolved_for_map.pipeline.map_voxel_m);

    io::Progress progress(fmt::format("lodestar run"), source->expected_frames(),
                          request.progress && io::stderr_is_terminal());
    std::ofstream skipped_log(outputs.path("skipped_frames.txt"), std::ios::trunc);
    // frames.csv: one line per frame, what the odometry did with it.
    std::ofstream frames_csv(outputs.path("frames.csv"), std::ios::trunc);
    frames_csv << "seq,stamp_s,status,x_m,y_m,yaw_rad,theta_L_rad,lodestar_confidence,lodestar_used,theta_P_rad,"
                  "input_points,surface_points,correspondences,keyframe,stale_sectors,registration_ms,message\n";
    std::map<std::string, std::uint64_t> status_counts;
    std::vector<std::string> skip_messages;
    std::uint64_t done = 0, skipped = 0;

    PipelineControl control;
    control.stop_requested = request.stop_requested;
    control.on_frame = [&](const FrameOutcome& o) {
        outputs.add_pose({o.stamp_s, o.odometry.T_world_body});
        outputs.add_map_points(o.odometry.map_points_world);
        const OdometryOutput& od = o.odometry;
        ++status_counts[to_string(od.status)];
        std::string message = od.message;
        for (char& ch : message)
            if (ch == ',' || ch == '\n') ch = ';';
        frames_csv << fmt::format("{},{:.6f},{},{:.4f},{:.4f},{:.6f},{:.6f},{:.3f},{},{:.6f},{},{},{},{},{},{:.3f},{}\n",
                                  o.seq, o.stamp_s, to_string(od.status), od.T_world_body.x, od.T_world_body.y,
                                  od.T_world_body.yaw, o.lodestar ? o.lodestar->theta_rad : 0.0,
                                  o.lodestar ? o.lodestar->confidence : 0.0, od.used_lodestar ? 1 : 0, od.theta_P_rad,
                                  od.input_points, od.surface_points, od.correspondences, od.keyframe ? 1 : 0,
                                  o.stale_sectors, od.registration_ms, message);
        ++done;
        if (!o.processed) {
            ++skipped;
            const std::string line = fmt::format("frame {}: {}", o.seq, o.skip_reason);
            skipped_log << line << '\n';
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
    if (request.progress) progress.finish(done, skipped);
    if (skipped > kSkipMessagesShown)
        std::fprintf(stderr, "lodestar: warning: %llu more frames skipped (see %s)\n",
                     static_cast<unsigned long long>(skipped - kSkipMessagesShown),
                     outputs.path("skipped_frames.txt").c_str());
    skipped_log.close();
    frames_csv.close();
    report.source_counters = source->counters();
    report.poses_written = outputs.trajectory().size();

    const Config& effective = report.stats.config_resolved ? report.stats.effective_config : resolved_for_map;
    if (ground_truth && outputs.trajectory().size() >= 2) {
        try {
            report.evaluation = eval::evaluate(outputs.trajectory(), *ground_truth);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "lodestar: warning: evaluation against the ground truth failed: %s\n", e.what());
        }
    }

    nlohmann::json& s = report.summary;
    s["input"] = request.input;
    s["source"] = source->describe();
    s["frames"] = {{"read", report.stats.frames_read},
                   {"processed", report.stats.frames_processed},
                   {"skipped", report.stats.frames_skipped},
                   {"skipped_by_reason", report.stats.skipped},
                   {"source_skipped", report.source_counters.skipped},
                   {"source_dropped", report.source_counters.dropped},
                   {"source_other", report.source_counters.other},
                   {"skip_messages", skip_messages}};
    s["poses_written"] = report.poses_written;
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
    if (!report.fatal_error.empty()) s["fatal_error"] = report.fatal_error;
    if (report.evaluation) s["evaluation"] = eval::to_json(*report.evaluation);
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
    outputs.finish(ground_truth ? &*ground_truth : nullptr, std::move(plot), s, config_yaml);
    return report;
}

}  // namespace lodestar::graph
