// The command line: exit status 0 / 1 / 2 and one-line messages naming what is wrong.
#include <doctest/doctest.h>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "cli_support.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace {

using Result = lodestar::test::CliResult;
Result run(const std::string& args) { return lodestar::test::run_lodestar(args); }

}  // namespace

TEST_CASE("usage errors exit with 2") {
    CHECK(run("").status == 2);
    CHECK(run("frobnicate").status == 2);
    CHECK(run("run").status == 2);  // INPUT and --output missing
    const Result bad_features = run("run /nonexistent --output /tmp/x --features sideways");
    CHECK(bad_features.status == 2);
    CHECK(bad_features.output.find("sideways") != std::string::npos);
    CHECK(run("run /nonexistent --output /tmp/x --lodestar maybe").status == 2);
}

TEST_CASE("bad input exits with 1 and names it") {
    lodestar::test::ScratchDir dir("cli-bad");
    const Result missing = run(fmt::format("run {}/nope --output {}/out --quiet", dir.path.string(), dir.path.string()));
    CHECK(missing.status == 1);
    CHECK(missing.output.find("nope") != std::string::npos);

    // A sequence whose timestamp file is malformed on line 2.
    const fs::path seq = dir.path / "seq";
    fs::create_directories(seq / "radar" / "images");
    std::ofstream(seq / "radar" / "timestamp.txt") << "1700000000.000000\t000000\nnot a line\n";
    std::ofstream(seq / "radar" / "meta.yaml") << "resolution: 2.71\ncenter: [511.5, 511.5]\norientation: head-up\n"
                                                  "contour_rcs: high\n";
    const Result malformed = run(fmt::format("run {} --output {}/out2 --quiet", seq.string(), dir.path.string()));
    CHECK(malformed.status == 1);
    CHECK(malformed.output.find("timestamp.txt") != std::string::npos);
}

TEST_CASE("simulate, run and eval end to end on a short voyage") {
    lodestar::test::ScratchDir dir("cli-e2e");
    const std::string seq = (dir.path / "seq").string();
    const std::string out = (dir.path / "out").string();
    REQUIRE(run(fmt::format("simulate --scenario curved-outport --frames 25 --size 512 --resolution 5.42 "
                            "--output {} --quiet",
                            seq))
                .status == 0);
    const Result r = run(fmt::format("run {} --output {} --quiet", seq, out));
    CHECK(r.status == 0);
    CHECK(r.output.find("APE") != std::string::npos);
    const Result e = run(fmt::format("eval --estimate {}/trajectory.tum --groundtruth {}/groundtruth.tum --json "
                                     "{}/eval.json --plot {}/eval.png",
                                     out, seq, out, out));
    CHECK(e.status == 0);
    CHECK(fs::exists(fs::path(out) / "eval.json"));
    CHECK(fs::exists(fs::path(out) / "eval.png"));
    // KITTI estimate with its times file gives the same figures as the TUM one.
    const Result k = run(fmt::format("eval --estimate {}/trajectory.kitti --estimate-times {}/trajectory.times.txt "
                                     "--groundtruth {}/groundtruth.tum",
                                     out, out, seq));
    CHECK(k.status == 0);
    const auto ape_line = [](const std::string& text) { return text.substr(text.find("APE")); };
    CHECK(ape_line(k.output).substr(0, 60) == ape_line(e.output).substr(0, 60));
}

TEST_CASE("an Oxford input chooses the Oxford preset; a run whose frames mostly fail is never silent") {
    const fs::path sample = lodestar::test::data_dir() / "oxford-radar-sample";
    if (!fs::exists(sample / "radar.timestamps")) {
        MESSAGE("skipped: Oxford Radar RobotCar sample not found at " << sample.string() << " (set LODESTAR_DATA_DIR)");
        return;
    }
    lodestar::test::ScratchDir dir("cli-preset");
    const std::string out_auto = (dir.path / "auto").string(), out_named = (dir.path / "named").string();
    const Result automatic = run(fmt::format("run {} --output {} --quiet --threads 1", sample.string(), out_auto));
    CHECK(automatic.status == 0);
    CHECK(automatic.output.find("preset 'oxford'") != std::string::npos);
    const Result named =
        run(fmt::format("run {} --output {} --quiet --threads 1 --preset oxford", sample.string(), out_named));
    CHECK(named.status == 0);
    CHECK(named.output.find("preset '") == std::string::npos);  // nothing to announce
    // The same configuration, so the same trajectory, byte for byte.
    auto slurp = [](const fs::path& p) {
        std::ifstream in(p);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    CHECK(slurp(fs::path(out_auto) / "trajectory.tum") == slurp(fs::path(out_named) / "trajectory.tum"));
    CHECK(slurp(fs::path(out_auto) / "summary.json").find("\"preset_chosen_by\": \"input kind 'oxford'\"") !=
          std::string::npos);

    // The marine preset on Navtech power images finds no surface points: every frame fails. That must say so,
    // mark the run degraded and exit with 5.
    const std::string out_wrong = (dir.path / "wrong").string();
    const Result wrong =
        run(fmt::format("run {} --output {} --quiet --threads 1 --preset simulator", sample.string(), out_wrong));
    CHECK(wrong.status == 5);
    CHECK(wrong.output.find("warning: 10 of 11 frames") != std::string::npos);
    CHECK(wrong.output.find("surface points") != std::string::npos);
    const std::string summary = slurp(fs::path(out_wrong) / "summary.json");
    CHECK(summary.find("\"degraded\": true") != std::string::npos);
}
