// ROS1 bags through `lodestar run`: a simulated sequence and the Oxford sample written as bags with the same library
// (rosbag::Bag in write mode) give the directory run's trajectory.tum, byte for byte; the command line finds the
// topic, takes the Cartesian metadata and refuses a truncated bag in one line.
#include <doctest/doctest.h>
#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "io/formats/rosbag_binding.hpp"
#include "jobs/run_job.hpp"
#include "jobs/simulate_job.hpp"
#include "cli_support.hpp"
#include "test_support.hpp"

using namespace lodestar;
namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// A mono8 message of a decoded 8-bit image file, stamped `sec`.`nsec`.
io::rosbag_binding::ImageMessage message_of_png(const fs::path& png, std::uint32_t sec, std::uint32_t nsec) {
    const cv::Mat image = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    REQUIRE(image.type() == CV_8UC1);
    REQUIRE(image.isContinuous());
    io::rosbag_binding::ImageMessage m;
    m.stamp_sec = sec;
    m.stamp_nsec = nsec;
    m.frame_id = "radar";
    m.height = static_cast<std::uint32_t>(image.rows);
    m.width = static_cast<std::uint32_t>(image.cols);
    m.encoding = "mono8";
    m.step = static_cast<std::uint32_t>(image.cols);
    m.data.assign(image.data, image.data + image.total());
    return m;
}

/// Writes the images of a sequence (the authors' layout: /radar_image_inrange, stamps from timestamp.txt's text).
void sequence_to_bag(const fs::path& seq, const fs::path& bag) {
    io::rosbag_binding::BagWriter writer(bag.string(), true);
    std::ifstream timestamps(seq / "radar" / "timestamp.txt");
    std::string stamp, number;
    while (timestamps >> stamp >> number) {
        const auto dot = stamp.find('.');
        REQUIRE(dot != std::string::npos);
        std::uint32_t sec = 0, nsec = 0;
        std::from_chars(stamp.data(), stamp.data() + dot, sec);
        std::string fraction = stamp.substr(dot + 1);
        fraction.resize(9, '0');
        std::from_chars(fraction.data(), fraction.data() + 9, nsec);
        writer.write_image("/radar_image_inrange",
                           message_of_png(seq / "radar" / "images" / (number + ".png"), sec, nsec));
    }
    writer.close();
}

/// The first `scans` scans of an Oxford directory (PNGs linked, not copied), without its ground truth.
void oxford_head(const fs::path& oxford, const fs::path& target, int scans) {
    fs::create_directories(target / "radar");
    std::ifstream in(oxford / "radar.timestamps");
    std::ofstream out(target / "radar.timestamps");
    std::string line;
    for (int i = 0; i < scans && std::getline(in, line); ++i) {
        out << line << '\n';
        const std::string png = line.substr(0, line.find(' ')) + ".png";
        fs::create_symlink(fs::absolute(oxford / "radar" / png), target / "radar" / png);
    }
}

/// Writes an Oxford directory's scans as CFEAR reads them: /Navtech/Polar, header stamp = radar.timestamps.
void oxford_to_bag(const fs::path& oxford, const fs::path& bag) {
    io::rosbag_binding::BagWriter writer(bag.string(), true);
    std::ifstream timestamps(oxford / "radar.timestamps");
    std::int64_t us = 0;
    int valid = 0;
    while (timestamps >> us >> valid) {
        REQUIRE(valid == 1);
        writer.write_image("/Navtech/Polar",
                           message_of_png(oxford / "radar" / fmt::format("{}.png", us),
                                          static_cast<std::uint32_t>(us / 1000000),
                                          static_cast<std::uint32_t>(us % 1000000) * 1000u));
    }
    writer.close();
}

graph::RunReport run(const std::string& input, const fs::path& out, const Config& config,
                     const io::SourceOptions& options = {}) {
    graph::RunRequest request;
    request.input = input;
    request.output_dir = out;
    request.config = config;
    request.source_options = options;
    request.progress = false;
    return graph::run_job(request);
}

/// Runs the lodestar binary; `output` is its standard error, or both streams when `with_stdout`.
test::CliResult lodestar_cli(const std::string& args, bool with_stdout = false) {
    return test::run_lodestar(args, with_stdout ? test::CliOutput::both_streams : test::CliOutput::stderr_only);
}

/// A simulated voyage without per-spoke times (a Cartesian bag carries none) and the same as a bag.
struct SimulatedPair {
    test::ScratchDir dir{"rosbag-sim"};
    fs::path seq = dir.path / "seq";
    fs::path bag = dir.path / "voyage.bag";
    RadarMeta meta;
    int frames = test::sanitized_build() ? 8 : 20;
    SimulatedPair() {
        sim::ScenarioOptions o;
        o.scenario = "curved-outport";
        o.frames = frames;
        o.size_px = 256;
        o.resolution_m = 10.84;
        graph::SimulateOutputOptions how;
        how.spoke_times = false;
        graph::simulate_to_sequence(o, seq, how);
        sequence_to_bag(seq, bag);
        meta = io::SequenceReader(seq).meta();
    }
    /// The sequence's meta.yaml as the user gives it for a bag (--resolution, --center, --contour-rcs, ...).
    io::SourceOptions bag_options() const {
        io::SourceOptions options;
        options.meta.resolution_m_per_px = meta.resolution_m_per_px;
        options.meta.center_px = Eigen::Vector2d(meta.center_x_px, meta.center_y_px);
        options.meta.contour_rcs = meta.contour_rcs;
        if (meta.spokes_per_revolution > 0) options.meta.spokes_per_revolution = meta.spokes_per_revolution;
        if (meta.rotation_period_s > 0) options.meta.rotation_period_s = meta.rotation_period_s;
        return options;
    }
};

}  // namespace

TEST_CASE("a simulated sequence written as a Cartesian bag gives the directory run's trajectory.tum") {
    SimulatedPair pair;
    REQUIRE_FALSE(fs::exists(pair.seq / "radar" / "azimuth_times.bin"));
    Config config = preset_config("simulator");
    config.pipeline.threads = 2;
    const graph::RunReport from_dir = run(pair.seq.string(), pair.dir.path / "out-dir", config);
    const graph::RunReport from_bag = run(pair.bag.string(), pair.dir.path / "out-bag", config, pair.bag_options());
    REQUIRE(from_dir.fatal_error.empty());
    REQUIRE(from_bag.fatal_error.empty());
    CHECK(from_bag.accounting.reconciled);
    CHECK(from_bag.stats.frames_read == from_dir.stats.frames_read);
    CHECK(from_bag.stats.frames_processed == from_dir.stats.frames_processed);
    CHECK(from_dir.stats.frames_processed > 0);
    const std::string dir_tum = slurp(pair.dir.path / "out-dir" / "trajectory.tum");
    const std::string bag_tum = slurp(pair.dir.path / "out-bag" / "trajectory.tum");
    CHECK(std::count(dir_tum.begin(), dir_tum.end(), '\n') >= static_cast<long>(from_dir.stats.frames_read));
    CHECK(bag_tum == dir_tum);
    // The voyage moved and was followed: equal trajectories are not two empty files.
    REQUIRE(from_dir.evaluation);
    MESSAGE("ground truth " << from_dir.evaluation->ground_truth_path_length_m << " m, estimate "
                            << from_dir.evaluation->estimate_path_length_m << " m");
    CHECK(from_dir.evaluation->ground_truth_path_length_m > 2 * pair.meta.resolution_m_per_px);
    CHECK(from_dir.evaluation->estimate_path_length_m > 0.5 * from_dir.evaluation->ground_truth_path_length_m);

    // A wrong resolution gives another trajectory: the metadata given are used.
    io::SourceOptions scaled = pair.bag_options();
    scaled.meta.resolution_m_per_px = pair.meta.resolution_m_per_px * 1.5;
    run(pair.bag.string(), pair.dir.path / "out-scaled", config, scaled);
    CHECK(slurp(pair.dir.path / "out-scaled" / "trajectory.tum") != dir_tum);
}

TEST_CASE("the Oxford sample written as a /Navtech/Polar bag gives the directory run's trajectory.tum") {
    const fs::path sample = test::data_dir() / "oxford-radar-sample";
    if (!fs::exists(sample / "radar.timestamps")) {
        MESSAGE("skipped: Oxford Radar RobotCar sample not found at " << sample.string() << " (set LODESTAR_DATA_DIR)");
        return;
    }
    test::ScratchDir dir("rosbag-oxford");
    // All 11 scans; 5 under the sanitizers (several times slower).
    const int scans = test::sanitized_build() ? 5 : 11;
    const fs::path oxford = test::sanitized_build() ? dir.path / "oxford-head" : sample;
    if (test::sanitized_build()) oxford_head(sample, oxford, scans);
    const fs::path bag = dir.path / "oxford.bag";
    oxford_to_bag(oxford, bag);
    const auto kind = io::match_source_kind(bag.string());
    REQUIRE(kind);
    CHECK(kind->name == "rosbag-polar");
    CHECK(kind->preset == "oxford");
    Config config = preset_config("oxford");
    config.pipeline.threads = 2;
    const graph::RunReport from_dir = run(oxford.string(), dir.path / "out-dir", config);
    const graph::RunReport from_bag = run(bag.string(), dir.path / "out-bag", config);
    REQUIRE(from_bag.fatal_error.empty());
    CHECK(from_dir.stats.frames_read == static_cast<std::uint64_t>(scans));
    CHECK(from_bag.stats.frames_read == static_cast<std::uint64_t>(scans));
    CHECK(from_bag.stats.frames_processed == from_dir.stats.frames_processed);
    CHECK(from_bag.accounting.reconciled);
    const std::string dir_tum = slurp(dir.path / "out-dir" / "trajectory.tum");
    CHECK(std::count(dir_tum.begin(), dir_tum.end(), '\n') >= scans);
    CHECK(slurp(dir.path / "out-bag" / "trajectory.tum") == dir_tum);
}

TEST_CASE("lodestar run FILE.bag: the topic found, metadata from the command line, bad topics and bags refused") {
    SimulatedPair pair;
    const RadarMeta& m = pair.meta;
    // What the user types for the authors' bags; the directory run is the reference.
    const std::string meta_flags =
        fmt::format("--resolution {} --center {} {} --contour-rcs {} --spokes {} --rotation-period {}",
                    m.resolution_m_per_px, m.center_x_px, m.center_y_px, to_string(m.contour_rcs),
                    m.spokes_per_revolution, m.rotation_period_s);
    const fs::path out_dir = pair.dir.path / "cli-dir";
    const fs::path out_bag = pair.dir.path / "cli-bag";
    Config config = preset_config("simulator");
    config.pipeline.threads = 1;
    run(pair.seq.string(), out_dir, config);
    const test::CliResult bag_run = lodestar_cli(fmt::format("run {} --output {} --quiet --threads 1 {}",
                                                       pair.bag.string(), out_bag.string(), meta_flags),
                                           true);
    INFO(bag_run.output);
    REQUIRE(bag_run.status == 0);
    CHECK(bag_run.output.find("rosbag input: preset 'simulator'") != std::string::npos);
    CHECK(slurp(out_bag / "trajectory.tum") == slurp(out_dir / "trajectory.tum"));
    // A topic the bag does not have is refused, naming the ones it has.
    const test::CliResult wrong_topic = lodestar_cli(fmt::format("run {} --output {} --quiet --topic /Navtech/Polar {}",
                                                           pair.bag.string(), (pair.dir.path / "cli-wrong").string(),
                                                           meta_flags));
    CHECK(wrong_topic.status == 1);
    CHECK(wrong_topic.output == fmt::format("lodestar: {}: no topic /Navtech/Polar (the bag has: /radar_image_inrange "
                                            "(sensor_msgs/Image, {} messages))\n",
                                            pair.bag.string(), pair.frames));
    // A truncated bag: one line naming the file, exit status 1.
    const std::string bytes = slurp(pair.bag);
    const fs::path truncated = pair.dir.path / "truncated.bag";
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
    const test::CliResult refused = lodestar_cli(fmt::format("run {} --output {} --quiet {}", truncated.string(),
                                                       (pair.dir.path / "cli-trunc").string(), meta_flags));
    CHECK(refused.status == 1);
    CHECK(std::count(refused.output.begin(), refused.output.end(), '\n') == 1);
    CHECK(refused.output.find("lodestar: " + truncated.string() + ": ") == 0);
}
