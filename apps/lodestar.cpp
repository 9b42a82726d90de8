// lodestar: radar-only odometry for ships. A thin command-line front end over src/graph and src/io.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/core/utility.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>

#include "eval/report.hpp"
#include "jobs/run_job.hpp"
#include "jobs/replay_job.hpp"
#include "jobs/simulate_job.hpp"
#include "io/config_io.hpp"
#include "io/net/navico_tools.hpp"
#include "io/outputs/plot.hpp"
#include "io/formats/trajectory_io.hpp"
#include "sim/simulator.hpp"

namespace fs = std::filesystem;
using namespace lodestar;

namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_stop_signal{0};

/// Exit statuses of `lodestar run` (documented in docs/reliability.md).
constexpr int kExitInputError = 1;     ///< bad input, before or during the run
constexpr int kExitOutputError = 3;    ///< an output could not be written (disk full, ...)
constexpr int kExitUnreconciled = 4;   ///< the frame accounting does not add up (a defect)
constexpr int kExitMostFramesFailed = 5;  ///< more than half of the frames failed registration (summary "health")
constexpr int kExitSignalBase = 128;   ///< stopped by a signal: 128 + its number (130 SIGINT, 143 SIGTERM)

extern "C" void on_signal(int signo) {
    if (g_stop.exchange(true)) std::_Exit(kExitSignalBase + signo);  // a second signal ends at once
    g_stop_signal.store(signo);
}

void install_signal_handlers() {
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    // A file over RLIMIT_FSIZE makes write() fail with EFBIG (reported, the file left whole) instead of killing us;
    // a closed socket makes send() fail with EPIPE.
    std::signal(SIGXFSZ, SIG_IGN);
    std::signal(SIGPIPE, SIG_IGN);
}

/// A usage error: exit status 2.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

bool parse_on_off(const std::string& flag, const std::string& value) {
    if (value == "on" || value == "true" || value == "1") return true;
    if (value == "off" || value == "false" || value == "0") return false;
    throw UsageError(fmt::format("{} takes on or off, not '{}'", flag, value));
}

/// "FRAME:METRES" of simulate --range-step.
sim::ScenarioOptions::RangeStep parse_range_step(const std::string& text) {
    sim::ScenarioOptions::RangeStep step;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%d:%lf%c", &step.first_frame, &step.resolution_m, &tail) != 2)
        throw UsageError(fmt::format("--range-step takes FRAME:METRES (e.g. 40:5.42), not '{}'", text));
    return step;
}

/// Options that override the configuration, as given on the command line.
struct ConfigFlags {
    std::string preset;  ///< empty: implied by the input kind (run), else "simulator"
    std::string config_file;
    int threads = -1;
    std::string features, lodestar, overlap, cost, loss, solver, motion_compensation, loop_closure;
    int k = -1;
    int submap = -1;
    int max_in_flight = -1;

    void add_to(CLI::App& cmd) {
        cmd.add_option("--preset", preset,
                       "radar preset: simulator, pohang, oxford (default: implied by the input: oxford for Oxford "
                       "polar scans, simulator otherwise)");
        cmd.add_option("--config", config_file, "YAML configuration (overrides the preset)");
        cmd.add_option("--threads", threads, "worker threads (0 = all cores)");
        cmd.add_option("--features", features, "kstrongest | contour | knearest | contour+knearest");
        cmd.add_option("--lodestar", lodestar, "LodeStar rotation prior: on | off");
        cmd.add_option("--overlap", overlap, "overlap elimination: on | off");
        cmd.add_option("--k", k, "points per azimuth for k-nearest / k-strongest");
        cmd.add_option("--cost", cost, "registration residual: p2l | p2p | p2d");
        cmd.add_option("--loss", loss, "robust loss: cauchy | huber | none");
        cmd.add_option("--solver", solver, "registration solver: ceres | ceres-robust | gauss-newton");
        cmd.add_option("--motion-compensation", motion_compensation, "de-skew with per-spoke times: on | off");
        cmd.add_option("--loop-closure", loop_closure,
                       "place recognition, verified loops and a pose graph (trajectory.optimized.tum, loops.csv): "
                       "on | off (default on; thresholds in the YAML sections loop_closure, place_descriptor, "
                       "place_database, loop_verification, pose_graph, docs/loop-closure.md)");
        cmd.add_option("--submap", submap, "keyframes in the registration submap");
        cmd.add_option("--max-in-flight", max_in_flight, "frames in flight in the pipeline (0 = 4 x threads)");
    }

    /// `implied_preset`: the preset to start from when --preset was not given.
    Config build(const std::string& implied_preset = "simulator") const {
        Config c;
        try {
            c = preset_config(preset.empty() ? implied_preset : preset);
        } catch (const std::invalid_argument& e) {
            throw UsageError(e.what());
        }
        if (!config_file.empty()) c = io::load_config_yaml(config_file, c);
        try {
            if (!features.empty()) c.features.mode = parse_feature_mode(features);
            if (!cost.empty()) c.registration.cost = parse_cost_type(cost);
            if (!loss.empty()) c.registration.loss = parse_loss_type(loss);
            if (!solver.empty()) c.registration.solver = parse_solver_type(solver);
        } catch (const std::invalid_argument& e) {
            throw UsageError(e.what());
        }
        if (!lodestar.empty()) c.descriptor.enabled = parse_on_off("--lodestar", lodestar);
        if (!overlap.empty()) c.overlap.enabled = parse_on_off("--overlap", overlap);
        if (!loop_closure.empty()) c.loop_closure.enabled = parse_on_off("--loop-closure", loop_closure);
        if (!motion_compensation.empty())
            c.registration.motion_compensation = parse_on_off("--motion-compensation", motion_compensation);
        if (k >= 0) {
            if (k == 0) throw UsageError("--k must be at least 1");
            c.features.k = k;
        }
        if (submap >= 0) {
            if (submap == 0) throw UsageError("--submap must be at least 1");
            c.registration.submap_keyframes = submap;
        }
        if (threads >= 0) c.pipeline.threads = threads;
        if (max_in_flight >= 0) c.pipeline.max_frames_in_flight = max_in_flight;
        return c;
    }
};

/// Radar metadata for inputs without meta.yaml (original Pohang data, ROS bags) or to correct it, and the choice of
/// a bag's topic (docs/input-rosbag.md).
struct MetaFlags {
    double resolution = 0.0;
    std::vector<double> center;
    std::string contour_rcs;
    // Pohang and MOANA directories (docs/inputs.md).
    std::string pohang_ground_truth, rcs_inversion, pohang_sectors, moana_radar;
    double moana_range = 0.0;
    // ROS bags (docs/input-rosbag.md) and metadata a recording may lack.
    double rotation_period = 0.0;
    int spokes = 0;
    std::string topic, bag_layout;
    double range_resolution = 0.0;
    void add_to(CLI::App& cmd) {
        cmd.add_option("--resolution", resolution,
                       "metres per pixel, where the input has no meta.yaml (required for a Cartesian ROS bag)");
        cmd.add_option("--center", center,
                       "radar position in pixels: X Y (column row); a Cartesian bag's default is N/2 N/2")
            ->expected(2);
        cmd.add_option("--contour-rcs", contour_rcs, "high | low (a Cartesian bag's default: high)");
        cmd.add_option("--pohang-ground-truth", pohang_ground_truth,
                       "Pohang ground truth: auto | baseline | gps | gps-ahrs | none (default auto)");
        cmd.add_option("--rcs-inversion", rcs_inversion,
                       "Pohang: on (default: coastlines are weak returns, contour RCS low) | off (high)");
        cmd.add_option("--pohang-sectors", pohang_sectors,
                       "Pohang: read radar/timestamp_deg.txt sweep sectors: on (default) | off");
        cmd.add_option("--moana-radar", moana_radar, "MOANA: x-band (default when present) | w-band");
        cmd.add_option("--moana-range", moana_range, "MOANA: radar range in metres (half the image width)");
        cmd.add_option("--rotation-period", rotation_period, "antenna revolution in seconds (default: unknown)");
        cmd.add_option("--spokes", spokes, "spokes per revolution (default: unknown)");
        cmd.add_option("--topic", topic, "ROS bag: the sensor_msgs/Image topic (default: the bag's only one)");
        cmd.add_option("--bag-layout", bag_layout,
                       "ROS bag images: cartesian | polar (Navtech, Oxford rows) (default: polar for a topic named "
                       ".../Polar or non-square images, else cartesian)");
        cmd.add_option("--range-resolution", range_resolution,
                       "Navtech polar scans: metres per range bin (default: the dataset's; 0.0438 for Oxford and bags)");
    }
    void apply(io::SourceOptions& options) const {
        if (resolution > 0) options.meta.resolution_m_per_px = resolution;
        if (center.size() == 2) options.meta.center_px = Eigen::Vector2d(center[0], center[1]);
        if (rotation_period > 0) options.meta.rotation_period_s = rotation_period;
        if (spokes > 0) options.meta.spokes_per_revolution = spokes;
        options.rosbag.topic = topic;
        if (!bag_layout.empty()) {
            try {
                options.rosbag.layout = io::parse_bag_image_layout(bag_layout);
            } catch (const std::invalid_argument& e) {
                throw UsageError(fmt::format("--bag-layout: {}", e.what()));
            }
        }
        if (range_resolution > 0) options.oxford.range_resolution_m = range_resolution;
        try {
            if (!contour_rcs.empty()) options.meta.contour_rcs = parse_contour_rcs(contour_rcs);
            if (!pohang_ground_truth.empty())
                options.pohang.ground_truth = io::parse_pohang_ground_truth(pohang_ground_truth);
            if (!moana_radar.empty()) options.moana.radar = io::parse_moana_radar(moana_radar);
        } catch (const std::invalid_argument& e) {
            throw UsageError(e.what());
        }
        if (!rcs_inversion.empty()) options.pohang.rcs_inversion = parse_on_off("--rcs-inversion", rcs_inversion);
        if (!pohang_sectors.empty()) options.pohang.use_sectors = parse_on_off("--pohang-sectors", pohang_sectors);
        if (moana_range > 0) options.moana.range_m = moana_range;
    }
};

void print_run_result(const graph::RunReport& r, const fs::path& out) {
    std::printf("frames: %llu read, %llu processed, %llu skipped; %.1f frames/s on %d threads\n",
                static_cast<unsigned long long>(r.stats.frames_read),
                static_cast<unsigned long long>(r.stats.frames_processed),
                static_cast<unsigned long long>(r.stats.frames_skipped),
                r.stats.wall_time_s > 0 ? static_cast<double>(r.stats.frames_read) / r.stats.wall_time_s : 0.0,
                r.stats.threads);
    if (r.evaluation) std::printf("%s", eval::format_summary(*r.evaluation).c_str());
    if (r.evaluation_optimised)
        std::printf("optimised (loop closure, %llu loops):\n%s",
                    static_cast<unsigned long long>(r.summary["loop_closure"].value("loops", 0ULL)),
                    eval::format_summary(*r.evaluation_optimised).c_str());
    std::printf("outputs in %s: trajectory.tum trajectory.kitti trajectory.times.txt map.pcd trajectory.png "
                "summary.json config.yaml%s\n",
                out.string().c_str(),
                r.stats.loop_closure ? " trajectory.optimized.tum trajectory.optimized.kitti loops.csv map.optimized.pcd"
                                     : "");
}

int cmd_run(const std::string& input, const fs::path& output, const ConfigFlags& flags, const MetaFlags& meta,
            const std::string& ground_truth, bool quiet) {
    graph::RunRequest request;
    request.input = input;
    request.output_dir = output;
    // The input decides the preset unless the user named one (a config file may still override every value).
    std::string implied = "simulator";
    if (flags.preset.empty()) {
        const std::optional<io::SourceKind> kind = io::match_source_kind(input);
        if (kind && !kind->preset.empty()) implied = kind->preset;
        request.preset_reason = fmt::format("input kind '{}'", kind ? kind->name : std::string("unknown"));
        // On standard output with the results (standard error keeps to progress, warnings and errors).
        std::printf("lodestar: %s input: preset '%s' (choose another with --preset)\n",
                    kind ? kind->name.c_str() : "unknown", implied.c_str());
        std::fflush(stdout);
    }
    request.config = flags.build(implied);
    meta.apply(request.source_options);
    if (meta.resolution <= 0) {
        const std::optional<io::SourceKind> kind = io::match_source_kind(input);
        if (kind && kind->name == "pohang")
            std::fprintf(stderr, "lodestar: warning: %s: %.3f m/px is the unconfirmed Pohang default resolution "
                                 "(docs/inputs.md); give --resolution when the radar's is known\n",
                         input.c_str(), request.source_options.pohang.resolution_m_per_px);
    }
    if (!ground_truth.empty()) request.ground_truth = ground_truth;
    request.stop_requested = &g_stop;
    request.stop_signal = &g_stop_signal;
    request.progress = !quiet;
    const graph::RunReport report = graph::run_job(request);
    print_run_result(report, output);
    // One line per failure; the exit status is the first that applies in this order.
    int status = 0;
    if (!report.output_errors.empty()) {
        std::fprintf(stderr, "lodestar: %s\n", report.output_errors.front().c_str());
        if (report.output_errors.size() > 1)
            std::fprintf(stderr, "lodestar: %zu more outputs could not be written (see summary.json output_errors)\n",
                         report.output_errors.size() - 1);
        status = kExitOutputError;
    }
    if (!report.fatal_error.empty()) {
        std::fprintf(stderr, "lodestar: %s\n", report.fatal_error.c_str());
        if (status == 0) status = kExitInputError;
    }
    if (!report.accounting.reconciled) {
        std::fprintf(stderr, "lodestar: frame accounting does not reconcile: %s\n",
                     report.accounting.mismatches.empty() ? "?" : report.accounting.mismatches.front().c_str());
        if (status == 0) status = kExitUnreconciled;
    }
    for (const std::string& w : report.health.warnings) std::fprintf(stderr, "lodestar: warning: %s\n", w.c_str());
    if (report.health.most_frames_failed && status == 0) status = kExitMostFramesFailed;
    if (report.interrupted) {
        const int signo = g_stop_signal.load();
        std::fprintf(stderr, "lodestar: stopped by %s after %llu frames; outputs written\n",
                     signo == SIGTERM ? "SIGTERM" : "SIGINT",
                     static_cast<unsigned long long>(report.stats.frames_read));
        if (status == 0) status = kExitSignalBase + (signo != 0 ? signo : SIGINT);
    }
    return status;
}

int cmd_simulate(const sim::ScenarioOptions& options, const fs::path& output, const graph::SimulateOutputOptions& how,
                 const std::string& format = "sequence") {
    if (format == "navico-pcap") {
        const graph::SimulateReport r = graph::simulate_to_navico_pcap(options, output, how.overwrite, how.progress);
        fs::path truth = output;
        truth.replace_extension(".tum");
        std::printf("simulated '%s': %d frames, %.0f m of path, in %.1f s -> %s (Navico spokes), %s\n",
                    options.scenario.c_str(), r.frames, r.path_length_m, r.wall_time_s, output.string().c_str(),
                    truth.string().c_str());
        return 0;
    }
    if (format != "sequence") throw UsageError(fmt::format("--format: '{}' (expected sequence or navico-pcap)", format));
    const graph::SimulateReport r = graph::simulate_to_sequence(options, output, how);
    std::printf("simulated '%s': %d frames, %.0f m of path, in %.1f s -> %s\n", options.scenario.c_str(), r.frames,
                r.path_length_m, r.wall_time_s, output.string().c_str());
    return 0;
}

int cmd_demo(const fs::path& output, const std::string& scenario, int frames, int threads) {
    std::fflush(stdout);
    std::printf("lodestar demo: simulating the '%s' voyage, estimating it with the full LodeStar method, and "
                "evaluating it against the simulator's ground truth\n",
                scenario.c_str());
    std::fflush(stdout);
    sim::ScenarioOptions sim_options;
    sim_options.scenario = scenario;
    sim_options.frames = frames;
    const fs::path sequence = output / "sequence";
    graph::SimulateOutputOptions how;
    how.threads = threads;
    how.overwrite = true;
    cmd_simulate(sim_options, sequence, how);
    ConfigFlags flags;
    flags.threads = threads;
    graph::RunRequest request;
    request.input = sequence.string();
    request.output_dir = output;
    request.config = flags.build();
    request.stop_requested = &g_stop;
    request.stop_signal = &g_stop_signal;
    const graph::RunReport report = graph::run_job(request);
    print_run_result(report, output);
    for (const auto& e : report.output_errors) std::fprintf(stderr, "lodestar: %s\n", e.c_str());
    if (!report.output_errors.empty()) return kExitOutputError;
    if (!report.evaluation) {
        std::fprintf(stderr, "lodestar: demo: no evaluation could be made\n");
        return 1;
    }
    return 0;
}

Trajectory read_trajectory_file(const fs::path& path, const std::string& times) {
    // A directory: the ground truth `run` would find beside that input (a sequence's groundtruth.tum, Oxford's
    // radar_odometry.csv, a Pohang directory's navigation files, a MOANA sequence's gt_pose.csv).
    if (fs::is_directory(path)) {
        if (auto truth = graph::find_ground_truth(path.string())) return *truth;
        throw io::InputError(fmt::format("{}: a directory without ground truth lodestar reads (docs/inputs.md)",
                                         path.string()));
    }
    std::ifstream in(path);
    if (!in) throw io::InputError(fmt::format("{}: cannot open", path.string()));
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        break;
    }
    if (line.rfind("source_timestamp", 0) == 0) return io::read_oxford_radar_odometry(path);
    std::istringstream fields(line);
    int columns = 0;
    for (std::string f; fields >> f;) ++columns;
    if (columns == 8) return io::read_tum(path);
    if (columns == 12) {
        fs::path times_path = times;
        if (times_path.empty()) {
            times_path = path;
            times_path.replace_extension(".times.txt");
        }
        if (!fs::exists(times_path))
            throw io::InputError(fmt::format("{}: KITTI poses need a times file (--estimate-times / --groundtruth-times)"
                                             " or {} beside them",
                                             path.string(), times_path.string()));
        return io::read_kitti(path, times_path);
    }
    throw io::InputError(fmt::format("{}: not a TUM (8 columns), KITTI (12 columns) or Oxford radar_odometry.csv "
                                     "trajectory ({} columns on the first line)",
                                     path.string(), columns));
}

int cmd_eval(const std::string& estimate_path, const std::string& estimate_times, const std::string& gt_path,
             const std::string& gt_times, const std::string& json_path, const std::string& plot_path,
             const std::string& align, double max_dt) {
    // A run's output directory, or its trajectory.tum with trajectory.optimized.tum beside it (loop closure):
    // both are scored, the odometry and the optimised trajectory.
    fs::path odometry_path = estimate_path, optimised_path;
    if (fs::is_directory(odometry_path)) odometry_path /= "trajectory.tum";
    if (odometry_path.filename() == "trajectory.tum" && estimate_times.empty()) {
        const fs::path beside = odometry_path.parent_path() / "trajectory.optimized.tum";
        if (fs::exists(beside)) optimised_path = beside;
    }
    const Trajectory estimate = read_trajectory_file(odometry_path, estimate_times);
    const Trajectory truth = read_trajectory_file(gt_path, gt_times);
    eval::EvaluationOptions options;
    try {
        options.alignment = eval::parse_alignment_mode(align);
    } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
    }
    if (max_dt > 0) options.association.max_time_difference_s = max_dt;
    const eval::EvaluationReport report = eval::evaluate(estimate, truth, options);
    std::optional<Trajectory> optimised;
    std::optional<eval::EvaluationReport> optimised_report;
    if (!optimised_path.empty()) {
        optimised = read_trajectory_file(optimised_path, "");
        optimised_report = eval::evaluate(*optimised, truth, options);
        std::printf("odometry (%s):\n", odometry_path.string().c_str());
    }
    std::printf("%s", eval::format_summary(report).c_str());
    if (optimised_report) {
        std::printf("optimised, loop closure (%s):\n%s", optimised_path.string().c_str(),
                    eval::format_summary(*optimised_report).c_str());
        std::printf("APE translation RMSE: odometry %.3f m, optimised %.3f m (ratio %.3f)\n",
                    report.ape_translation_m.rmse, optimised_report->ape_translation_m.rmse,
                    report.ape_translation_m.rmse > 0
                        ? optimised_report->ape_translation_m.rmse / report.ape_translation_m.rmse
                        : 0.0);
    }
    if (!json_path.empty()) {
        std::ofstream out(json_path);
        nlohmann::json j = eval::to_json(report, true);
        if (optimised_report) j = {{"odometry", j}, {"optimized", eval::to_json(*optimised_report, true)}};
        out << j.dump(2) << '\n';
        if (!out) throw std::runtime_error(fmt::format("{}: cannot write", json_path));
    }
    if (!plot_path.empty()) {
        io::PlotOptions plot;
        plot.title = fmt::format("{} vs {}", odometry_path.filename().string(), fs::path(gt_path).filename().string());
        if (optimised_report) {
            plot.estimate_label = "odometry";
            plot.T_gt_est = report.T_gt_est;
            plot.optimised = *optimised;
            plot.T_gt_optimised = optimised_report->T_gt_est;
        }
        io::write_trajectory_plot(plot_path, estimate, &truth, plot);
    }
    return 0;
}

int cmd_navico_rewrite(const std::string& input, const std::string& output, const std::string& profile,
                       double period_s, double start_s, const std::string& range_steps, int revolutions_per_step,
                       const std::string& ground_truth, const std::string& model) {
    io::NavicoRewriteOptions options;
    try {
        if (!profile.empty()) {
            options.yaw = io::parse_yaw_profile(profile, period_s);
            if (start_s >= 0) options.yaw->start_s = start_s;
        }
        if (!range_steps.empty()) options.range_steps_m = io::parse_range_list(range_steps);
    } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
    }
    if (!options.yaw && options.range_steps_m.empty()) throw UsageError("navico-yaw needs --profile and/or --range-steps");
    const auto m = io::parse_navico_model(model);
    if (!m) throw UsageError(fmt::format("--model: unknown Navico model '{}' (auto, br24, 3g, 4g, halo)", model));
    options.model = *m;
    options.revolutions_per_step = revolutions_per_step;
    if (options.yaw) {
        options.ground_truth_path = ground_truth;
        if (options.ground_truth_path.empty()) {
            fs::path p = output;
            p.replace_extension(".tum");
            options.ground_truth_path = p.string();
        }
    }
    const io::NavicoRewriteReport r = io::rewrite_navico_capture(input, output, options);
    std::printf("navico-yaw: %llu datagrams written to %s, %llu spoke frames (%llu spokes, %llu revolutions, "
                "period %.3f s) from %s\n",
                static_cast<unsigned long long>(r.datagrams), output.c_str(),
                static_cast<unsigned long long>(r.navico_frames), static_cast<unsigned long long>(r.spokes),
                static_cast<unsigned long long>(r.revolutions), r.rotation_period_s,
                r.data_group ? r.data_group->to_string().c_str() : "?");
    if (options.yaw)
        std::printf("  yaw: %s, at most %.2f deg; %llu headings adjusted; ground truth (%llu poses) in %s\n",
                    options.yaw->describe().c_str(), rad_to_deg(r.max_abs_yaw_rad),
                    static_cast<unsigned long long>(r.headings_adjusted),
                    static_cast<unsigned long long>(r.ground_truth_poses), options.ground_truth_path.c_str());
    if (!options.range_steps_m.empty())
        std::printf("  ranges: %zu steps, %d revolutions each; %llu spokes rewritten\n", options.range_steps_m.size(),
                    options.revolutions_per_step, static_cast<unsigned long long>(r.ranges_rewritten));
    for (const auto& [reason, count] : r.problems)
        std::printf("  input problem: %s x %llu\n", reason.c_str(), static_cast<unsigned long long>(count));
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    // The flow graph (--threads) is the only source of parallelism: OpenCV runs its own operations on the
    // calling thread instead of a second thread pool that would oversubscribe the cores.
    cv::setNumThreads(0);
    CLI::App app{"lodestar: radar-only odometry for ships (LodeStar method)"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "lodestar 0.1.0");

    // run
    auto* run = app.add_subcommand("run", "estimate the trajectory and map of a recorded or streamed voyage");
    std::string run_input, run_output, run_gt;
    bool run_quiet = false;
    ConfigFlags run_flags;
    MetaFlags run_meta;
    run->add_option("INPUT", run_input,
                    "sequence, Pohang, MOANA, Oxford, Boreas or MulRan directory, ROS bag (.bag), capture file or "
                    "stream URI (docs/inputs.md)")
        ->required();
    run->add_option("--output", run_output, "output directory")->required();
    run->add_option("--ground-truth", run_gt, "TUM ground truth (default: the one beside the input)");
    run->add_flag("--quiet", run_quiet, "no progress display");
    run_flags.add_to(*run);
    run_meta.add_to(*run);

    // simulate
    auto* simulate = app.add_subcommand("simulate", "write a simulated voyage in the sequence format");
    sim::ScenarioOptions sim_options;
    std::string sim_output, sim_spoke_times = "on";
    std::vector<int> sim_center;
    std::vector<std::string> sim_range_steps;
    graph::SimulateOutputOptions sim_how;
    bool sim_list = false, sim_quiet = false, sim_no_image_size = false;
    simulate->add_option("--scenario", sim_options.scenario, "scenario name (see --list)")->capture_default_str();
    simulate->add_option("--output", sim_output, "sequence directory to write");
    simulate->add_option("--frames", sim_options.frames, "frames (0 = the scenario's default)");
    simulate->add_option("--seed", sim_options.seed, "random seed")->capture_default_str();
    simulate->add_option("--size", sim_options.size_px, "image size in pixels")->capture_default_str();
    double sim_resolution = 0.0;
    simulate->add_option("--resolution", sim_resolution,
                         "metres per pixel (default 2.71 x 1024 / size: the same 1.39 km of range at any size)");
    simulate->add_option("--publication-period", sim_options.publication_period_s,
                         "seconds between images (0 = the scenario's; below the 2.5 s revolution images overlap)");
    simulate->add_option("--center", sim_center, "radar pixel X Y (column row, integers; default the image centre)")
        ->expected(2);
    simulate->add_option("--spoke-times", sim_spoke_times, "on|off: write radar/azimuth_times.bin")
        ->capture_default_str();
    simulate->add_flag("--no-image-size", sim_no_image_size, "leave image_size out of meta.yaml");
    simulate->add_option("--range-step", sim_range_steps,
                         "FRAME:METRES: from frame FRAME on, METRES per pixel (repeatable; spoke stream outputs only)");
    simulate->add_option("--threads", sim_how.threads, "worker threads (0 = all cores)");
    simulate->add_flag("--overwrite", sim_how.overwrite, "replace an existing sequence");
    simulate->add_flag("--list", sim_list, "list the scenarios");
    std::string sim_format = "sequence";
    simulate->add_option("--format", sim_format,
                         "sequence (a directory) | navico-pcap (Navico spoke packets in a pcap, ground truth in .tum)")
        ->capture_default_str();
    simulate->add_flag("--quiet", sim_quiet, "no progress display");

    // demo
    auto* demo = app.add_subcommand("demo", "simulate a voyage, estimate it, evaluate it");
    std::string demo_output = "out/demo", demo_scenario = "steep-turn-harbour";
    int demo_frames = 0, demo_threads = 0;
    demo->add_option("--output", demo_output, "output directory")->capture_default_str();
    demo->add_option("--scenario", demo_scenario, "scenario")->capture_default_str();
    demo->add_option("--frames", demo_frames, "frames (0 = the scenario's default)");
    demo->add_option("--threads", demo_threads, "worker threads (0 = all cores)");

    // eval
    auto* evaluate = app.add_subcommand("eval", "compare a trajectory with ground truth (APE, KITTI drift)");
    std::string ev_est, ev_est_times, ev_gt, ev_gt_times, ev_json, ev_plot, ev_align = "se2";
    double ev_max_dt = 0.0;
    evaluate->add_option("--estimate", ev_est,
                         "estimated trajectory (TUM or KITTI), or a run's output directory: with loop closure, "
                         "trajectory.tum and trajectory.optimized.tum are both scored")
        ->required();
    evaluate->add_option("--estimate-times", ev_est_times, "times file of a KITTI estimate");
    evaluate->add_option("--groundtruth", ev_gt,
                         "ground truth (TUM, KITTI, Oxford radar_odometry.csv, or an input directory: its ground "
                         "truth as run finds it)")
        ->required();
    evaluate->add_option("--groundtruth-times", ev_gt_times, "times file of a KITTI ground truth");
    evaluate->add_option("--json", ev_json, "write the full report as JSON");
    evaluate->add_option("--plot", ev_plot, "write a PNG plot of both trajectories and the error");
    evaluate->add_option("--align", ev_align, "alignment: se2 | first-pose | none")->capture_default_str();
    evaluate->add_option("--max-dt", ev_max_dt, "largest stamp difference for association, s");

    // replay
    auto* replay = app.add_subcommand("replay", "serve a recorded voyage over the TCP spoke protocol, as a radar would");
    std::string rp_input, rp_listen = "tcp://127.0.0.1:6317", rp_rate = "realtime";
    int rp_spokes = 0, rp_samples = 0;
    replay->add_option("SEQUENCE", rp_input, "any supported input")->required();
    replay->add_option("--listen", rp_listen, "tcp://HOST:PORT (loopback by default; port 0 = any)")->capture_default_str();
    replay->add_option("--rate", rp_rate, "realtime | max | a speed-up factor")->capture_default_str();
    replay->add_option("--spokes", rp_spokes, "spokes per revolution (0 = the source's, else 2048)");
    replay->add_option("--samples", rp_samples, "samples per spoke (0 = the image's radius in pixels)");

    // navico-yaw
    auto* navico_yaw = app.add_subcommand(
        "navico-yaw", "rewrite a Navico capture as if the boat turned (yaw profile) and/or its range stepped");
    std::string ny_input, ny_output, ny_profile, ny_ranges, ny_truth, ny_model = "auto";
    double ny_period = 0.0, ny_start = -1.0;
    int ny_revs = 2;
    navico_yaw->add_option("--input", ny_input, "Navico capture (.pcap, .pcapng, optionally .gz)")->required();
    navico_yaw->add_option("--output", ny_output, "pcap to write")->required();
    navico_yaw->add_option("--profile", ny_profile, "constant:DEG_PER_S | turn:DEG | zigzag:DEG");
    navico_yaw->add_option("--period", ny_period, "turn: duration, zigzag: period, s (default 20)");
    navico_yaw->add_option("--start", ny_start, "turn: start, s from the first spoke (default 5)");
    navico_yaw->add_option("--range-steps", ny_ranges, "ranges to step through, metres: R1,R2,...");
    navico_yaw->add_option("--revolutions-per-step", ny_revs, "revolutions at each range")->capture_default_str();
    navico_yaw->add_option("--ground-truth", ny_truth, "TUM of the applied yaw (default: OUTPUT with .tum)");
    navico_yaw->add_option("--model", ny_model, "range formula: auto | br24 | 3g | 4g | halo")->capture_default_str();

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        std::fprintf(stderr, "lodestar: %s (see lodestar --help)\n", e.what());
        return 2;
    }

    install_signal_handlers();
    try {
        if (*run) return cmd_run(run_input, run_output, run_flags, run_meta, run_gt, run_quiet);
        if (*simulate) {
            if (sim_list) {
                for (const auto& name : sim::scenario_names())
                    std::printf("%-22s %s\n", name.c_str(), sim::scenario_description(name).c_str());
                return 0;
            }
            if (sim_output.empty()) throw UsageError("simulate needs --output DIR (or --list)");
            sim_options.resolution_m =
                simulate->count("--resolution") ? sim_resolution : 2.71 * 1024.0 / std::max(1, sim_options.size_px);
            sim_how.spoke_times = parse_on_off("--spoke-times", sim_spoke_times);
            sim_how.image_size = !sim_no_image_size;
            sim_how.progress = !sim_quiet;
            if (sim_center.size() == 2) sim_options.center_px = Eigen::Vector2i(sim_center[0], sim_center[1]);
            for (const auto& text : sim_range_steps) sim_options.range_steps.push_back(parse_range_step(text));
            return cmd_simulate(sim_options, sim_output, sim_how, sim_format);
        }
        if (*replay) {
            graph::ReplayRequest request;
            request.input = rp_input;
            request.listen = rp_listen;
            request.spokes = rp_spokes;
            request.samples = rp_samples;
            request.stop_requested = &g_stop;
            try {
                graph::parse_tcp_uri(rp_listen);
                graph::parse_rate(rp_rate, request.rate, request.rate_factor);
            } catch (const std::invalid_argument& e) {
                throw UsageError(e.what());
            }
            request.on_listening = [](std::uint16_t port) {
                std::printf("lodestar replay: listening on port %u\n", static_cast<unsigned>(port));
                std::fflush(stdout);
            };
            const graph::ReplayReport r = graph::replay_to_tcp(request);
            std::printf("replayed %llu frames (%llu skipped), %llu spokes sent to %llu client(s)\n",
                        static_cast<unsigned long long>(r.frames), static_cast<unsigned long long>(r.frames_skipped),
                        static_cast<unsigned long long>(r.spokes_sent), static_cast<unsigned long long>(r.clients));
            return 0;
        }
        if (*navico_yaw)
            return cmd_navico_rewrite(ny_input, ny_output, ny_profile, ny_period, ny_start, ny_ranges, ny_revs, ny_truth,
                                      ny_model);
        if (*demo) return cmd_demo(demo_output, demo_scenario, demo_frames, demo_threads);
        if (*evaluate) return cmd_eval(ev_est, ev_est_times, ev_gt, ev_gt_times, ev_json, ev_plot, ev_align, ev_max_dt);
    } catch (const UsageError& e) {
        std::fprintf(stderr, "lodestar: %s\n", e.what());
        return 2;
    } catch (const std::invalid_argument& e) {
        std::fprintf(stderr, "lodestar: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "lodestar: %s\n", e.what());
        return 1;
    }
    return 2;
}
