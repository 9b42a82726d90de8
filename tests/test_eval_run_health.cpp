// A run that fails silently is refused: most frames failed, or an estimate that never moved.
#include <doctest/doctest.h>

#include "eval/run_health.hpp"

using namespace lodestar::eval;

TEST_CASE("failure reasons count together whatever their numbers") {
    CHECK(failure_reason_key("registration: only 0 surface points") == "registration: only N surface points");
    CHECK(failure_reason_key("registration: only 12 surface points") == "registration: only N surface points");
    CHECK(failure_reason_key("implausible motion: 36.4 m/s, 2.0 deg/s") == "implausible motion: N m/s, N deg/s");
    CHECK(failure_reason_key("end.") == "end.");
    CHECK(failure_reason_key("") == "unknown");
}

TEST_CASE("most frames failed: degraded, with the fraction and the main reason") {
    RunHealthInput in;
    in.frames = 11;
    in.failed_frames = 10;
    in.failure_reasons = {{"registration: only N surface points", 9}, {"implausible motion: N m/s, N deg/s", 1}};
    in.path_length_m = 0.0;
    in.resolution_m = 0.2;
    const RunHealth h = assess_run_health(in);
    CHECK(h.degraded);
    CHECK(h.most_frames_failed);
    CHECK(h.failed_fraction == doctest::Approx(10.0 / 11.0));
    CHECK(h.main_reason == "registration: only N surface points");
    CHECK(h.main_reason_frames == 9);
    REQUIRE_FALSE(h.warnings.empty());
    CHECK(h.warnings.front().find("91 %") != std::string::npos);
    CHECK(h.warnings.front().find("only N surface points") != std::string::npos);
    const auto j = to_json(h);
    CHECK(j["degraded"] == true);
    CHECK(j["main_failure_reason"] == "registration: only N surface points");
}

TEST_CASE("a healthy run is not degraded; a third failed is degraded without the exit status") {
    RunHealthInput in;
    in.frames = 100;
    in.failed_frames = 5;
    in.failure_reasons = {{"registration: no convergence", 5}};
    in.frames_with_features = 100;
    in.path_length_m = 800.0;
    in.max_excursion_m = 300.0;
    in.resolution_m = 2.71;
    RunHealth h = assess_run_health(in);
    CHECK_FALSE(h.degraded);
    CHECK_FALSE(h.never_moved);
    CHECK(h.warnings.empty());
    in.failed_frames = 34;
    in.failure_reasons = {{"registration: no convergence", 34}};
    h = assess_run_health(in);
    CHECK(h.degraded);
    CHECK_FALSE(h.most_frames_failed);
    CHECK(h.warnings.size() == 1);
}

TEST_CASE("an estimate that never moved although frames had features is never silent") {
    RunHealthInput in;
    in.frames = 40;
    in.frames_with_features = 40;
    in.path_length_m = 0.3;
    in.max_excursion_m = 0.2;
    in.resolution_m = 2.71;
    RunHealth h = assess_run_health(in);
    CHECK(h.never_moved);
    CHECK_FALSE(h.degraded);  // a moored vessel: warned, not degraded
    REQUIRE(h.warnings.size() == 1);
    CHECK(h.warnings.front().find("never moved") != std::string::npos);
    // The same with most frames failing: degraded.
    in.failed_frames = 30;
    in.failure_reasons = {{"registration: only N surface points", 30}};
    h = assess_run_health(in);
    CHECK(h.never_moved);
    CHECK(h.degraded);
    CHECK(h.most_frames_failed);
    // No features at all: the motion is unknown, not "never moved".
    in.frames_with_features = 0;
    CHECK_FALSE(assess_run_health(in).never_moved);
}
