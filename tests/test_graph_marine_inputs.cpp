// `lodestar run` on one simulated voyage written three ways: lodestar's sequence layout, the Pohang Canal Dataset
// layout (no meta.yaml, navigation/baseline.txt in UTM) and the MOANA layout (<ns>.png, gt_pose.csv in WGS84).
// The trajectories must be identical, and the ground truth read from each layout must give the same evaluation.
#include <doctest/doctest.h>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/formats/geodetic.hpp"
#include "io/formats/sequence.hpp"
#include "io/formats/trajectory_io.hpp"
#include "jobs/simulate_job.hpp"
#include "model/config.hpp"
#include "cli_support.hpp"
#include "test_support.hpp"

using namespace lodestar;
namespace fs = std::filesystem;

namespace {

using Result = test::CliResult;
Result run(const std::string& args) { return test::run_lodestar(args); }

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

double ape_rmse(const fs::path& out) {
    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    REQUIRE(j.contains("evaluation"));
    return j["evaluation"]["ape"]["translation_m"]["rmse"].get<double>();
}

}  // namespace

TEST_CASE("one voyage in the sequence, Pohang and MOANA layouts: identical trajectories, the same evaluation") {
    test::ScratchDir dir("marine-layouts");
    const fs::path seq = dir.path / "seq";
    sim::ScenarioOptions o;
    o.scenario = "curved-outport";
    o.frames = test::sanitized_build() ? 12 : 24;
    o.size_px = 256;
    o.resolution_m = 10.84;
    graph::SimulateOutputOptions how;
    how.spoke_times = false;  // like the original Pohang data
    graph::simulate_to_sequence(o, seq, how);
    // The Pohang and MOANA layouts carry no rotation period or spoke count: the sequence of the comparison has none
    // either (meta.yaml rewritten without them), so that every layout says the same about the voyage.
    RadarMeta meta = io::SequenceReader(seq).meta();
    meta.spokes_per_revolution = 0;
    meta.rotation_period_s = 0.0;
    std::ofstream(seq / "radar" / "meta.yaml", std::ios::trunc) << io::sequence_meta_to_yaml(meta);
    const Trajectory truth = io::read_tum(seq / "groundtruth.tum");
    const std::vector<io::TimestampLine> lines =
        io::parse_timestamps(slurp(seq / "radar" / "timestamp.txt"), "timestamp.txt");
    REQUIRE(lines.size() == static_cast<std::size_t>(o.frames));

    const io::LocalTangentFrame frame({36.0, 129.4, 0.0});
    const Eigen::Vector2d t0 = truth.front().pose.translation();

    // Pohang: the same images and timestamp.txt (number first, as the file player reads the camera files),
    // no meta.yaml, the truth as navigation/baseline.txt in UTM zone 52 (north, east, quaternion of the heading).
    const fs::path pohang = dir.path / "pohang00";
    fs::create_directories(pohang / "radar");
    fs::copy(seq / "radar" / "images", pohang / "radar" / "images", fs::copy_options::recursive);
    {
        std::ofstream ts(pohang / "radar" / "timestamp.txt");
        for (const auto& l : lines) ts << l.number_text << '\t' << fmt::format("{:.6f}", l.stamp_s) << '\n';
        fs::create_directories(pohang / "navigation");
        std::ofstream nav(pohang / "navigation" / "baseline.txt");
        for (const StampedPose& p : truth) {
            double convergence = 0;
            const io::UtmPoint u =
                io::geodetic_to_utm(frame.to_geodetic(p.pose.translation() - t0), 52, &convergence);
            const double h = io::heading_from_yaw(p.pose.yaw) - convergence;
            nav << fmt::format("{:.6f}\t0\t0\t{:.17g}\t{:.17g}\t{:.9f}\t{:.9f}\t0\n", p.stamp_s, std::sin(h / 2),
                               std::cos(h / 2), u.northing_m, u.easting_m);
        }
    }
    // MOANA: the images renamed to their nanosecond stamps, the truth as WGS84 fixes (no heading).
    const fs::path moana = dir.path / "moana_port";
    fs::create_directories(moana / "sensor_data" / "X_band_radar");
    for (const auto& l : lines)
        fs::copy_file(seq / "radar" / "images" / (l.number_text + ".png"),
                      moana / "sensor_data" / "X_band_radar" / fmt::format("{}000.png", std::llround(l.stamp_s * 1e6)));
    {
        std::ofstream gnss(moana / "gt_pose.csv");
        for (const StampedPose& p : truth) {
            const io::GeodeticPoint g = frame.to_geodetic(p.pose.translation() - t0);
            gnss << fmt::format("{}000,{:.12f},{:.12f},0,0,0,0,0,0,0,0,0,0\n", std::llround(p.stamp_s * 1e6),
                                g.latitude_deg, g.longitude_deg);
        }
    }

    const std::string common = "--preset simulator --threads 2 --quiet";
    const std::string geometry = fmt::format("--resolution {} --center {} {} --contour-rcs {}",
                                             meta.resolution_m_per_px,
                                             meta.center_x_px, meta.center_y_px, to_string(meta.contour_rcs));
    const Result a = run(fmt::format("run {} --output {} {}", seq.string(), (dir.path / "out-seq").string(), common));
    REQUIRE_MESSAGE(a.status == 0, a.output);
    const Result b = run(fmt::format("run {} --output {} {} {}", pohang.string(), (dir.path / "out-pohang").string(),
                                     common, geometry));
    REQUIRE_MESSAGE(b.status == 0, b.output);
    const Result c = run(fmt::format("run {} --output {} {} {}", moana.string(), (dir.path / "out-moana").string(),
                                     common, geometry));
    REQUIRE_MESSAGE(c.status == 0, c.output);

    const std::string tum = slurp(dir.path / "out-seq" / "trajectory.tum");
    CHECK(!tum.empty());
    CHECK(slurp(dir.path / "out-pohang" / "trajectory.tum") == tum);
    CHECK(slurp(dir.path / "out-moana" / "trajectory.tum") == tum);
    // The Pohang baseline is the truth shifted into the local frame: after SE(2) alignment the same error.
    CHECK(ape_rmse(dir.path / "out-pohang") == doctest::Approx(ape_rmse(dir.path / "out-seq")).epsilon(1e-6));
    // MOANA has positions only (the yaw is the course over ground); the SE(2) alignment and the position error
    // depend on positions alone, so they are the same.
    CHECK(ape_rmse(dir.path / "out-moana") == doctest::Approx(ape_rmse(dir.path / "out-seq")).epsilon(1e-6));

    // `lodestar eval` takes the ground truth of an input directory as run finds it.
    const Result e = run(fmt::format("eval --estimate {} --groundtruth {}",
                                     (dir.path / "out-pohang" / "trajectory.tum").string(), pohang.string()));
    CHECK_MESSAGE(e.status == 0, e.output);
    CHECK(e.output.find(fmt::format("translation rmse {:.3f} m", ape_rmse(dir.path / "out-seq"))) != std::string::npos);

    // Without the geometry, the Pohang defaults (2048 px images) do not fit: one line naming what to give.
    const Result d =
        run(fmt::format("run {} --output {} {}", pohang.string(), (dir.path / "out-bad").string(), common));
    CHECK(d.status == 1);
    CHECK(d.output.find("--center") != std::string::npos);
}
