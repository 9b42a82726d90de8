// Real data: the Oxford Radar RobotCar sample through the whole pipeline, evaluated against its ground truth.
#include <doctest/doctest.h>

#include <filesystem>

#include "graph/run_job.hpp"
#include "test_support.hpp"

using namespace lodestar;
namespace fs = std::filesystem;

TEST_CASE("Oxford sample: lodestar run with the Oxford preset follows the ground truth") {
    const fs::path sample = test::data_dir() / "oxford-radar-sample";
    if (!fs::exists(sample / "radar.timestamps")) {
        MESSAGE("skipped: Oxford Radar RobotCar sample not found at " << sample.string()
                                                                       << " (set LODESTAR_DATA_DIR)");
        return;
    }
    test::ScratchDir dir("oxford-run");
    graph::RunRequest request;
    request.input = sample.string();
    request.output_dir = dir.path / "out";
    request.config = preset_config("oxford");
    request.progress = false;
    const graph::RunReport report = graph::run_job(request);
    CHECK(report.stats.frames_read == 11);
    CHECK(report.stats.frames_processed == 11);
    REQUIRE(report.evaluation);
    const auto& ev = *report.evaluation;
    MESSAGE("Oxford sample: APE " << ev.ape_translation_m.rmse << " m / " << ev.ape_rotation_deg.rmse
                                  << " deg, final drift " << ev.final_position_drift_percent << " % of "
                                  << ev.ground_truth_path_length_m << " m");
    CHECK(ev.association.matched == 11);
    CHECK(ev.ground_truth_path_length_m == doctest::Approx(19.4).epsilon(0.02));
    // The car drove ~19.4 m forward: the estimate must get the distance to within 10 % and stay on the path.
    CHECK(ev.estimate_path_length_m == doctest::Approx(ev.ground_truth_path_length_m).epsilon(0.10));
    CHECK(ev.final_position_drift_percent < 10.0);
    CHECK(ev.ape_translation_m.rmse < 1.0);
    CHECK(ev.ape_rotation_deg.rmse < 2.0);
}
