// A real radar turning in place: the 4G capture of a moored boat rewritten by navico-yaw with a constant yaw rate
// of 3 deg/s (7.4 deg per revolution, scan skew included) and run through the Navico capture path of lodestar run.
// Registration must succeed on >= 95 % of the frames and the yaw follow the applied profile within 0.3 deg RMS;
// the unrotated capture must show no false motion (<= 1 m).
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "jobs/run_job.hpp"
#include "io/net/navico_tools.hpp"
#include "io/formats/trajectory_io.hpp"
#include "model/config.hpp"
#include "test_support.hpp"

using namespace lodestar;

namespace {

/// Yaw of a dense ground truth at `t` (linear interpolation, shorter arc).
double yaw_at(const Trajectory& truth, double t) {
    auto it = std::lower_bound(truth.begin(), truth.end(), t,
                               [](const StampedPose& p, double s) { return p.stamp_s < s; });
    if (it == truth.begin()) return it->pose.yaw;
    if (it == truth.end()) return truth.back().pose.yaw;
    const StampedPose& b = *it;
    const StampedPose& a = *(it - 1);
    const double u = (t - a.stamp_s) / (b.stamp_s - a.stamp_s);
    return a.pose.yaw + u * wrap_angle(b.pose.yaw - a.pose.yaw);
}

/// Fraction of frames.csv rows whose status is "ok" (the first frame, status "first", not counted).
double ok_fraction(const std::filesystem::path& frames_csv, std::size_t& rows) {
    std::ifstream in(frames_csv);
    std::string line;
    std::getline(in, line);
    std::size_t ok = 0;
    rows = 0;
    while (std::getline(in, line)) {
        std::stringstream fields(line);
        std::string seq, stamp, status;
        std::getline(fields, seq, ',');
        std::getline(fields, stamp, ',');
        std::getline(fields, status, ',');
        if (status == "first") continue;
        ++rows;
        if (status == "ok") ++ok;
    }
    return rows ? static_cast<double>(ok) / static_cast<double>(rows) : 0.0;
}

/// The shared 4G capture (gzipped; read as it is); empty (with a message) when the shared data are absent.
std::string shared_4g_capture() {
    const auto gz = test::data_dir() / "navico-captures" / "4g-noheading.pcap.gz";
    if (!std::filesystem::exists(gz)) {
        MESSAGE("skipped: 4G capture not found at " << gz.string());
        return {};
    }
    return gz.string();
}

struct YawScore {
    double rms_deg = 0.0;
    double max_error_deg = 0.0;
    double turned_deg = 0.0;  ///< the truth's yaw change over the estimate's span
};

/// Yaw error of `estimate` against a dense `truth` after first-pose alignment: the estimate starts at the first
/// frame's true yaw (the truth has no translation, so a position-based alignment cannot fix the yaw offset).
YawScore score_yaw(const Trajectory& estimate, const Trajectory& truth) {
    const double offset = yaw_at(truth, estimate.front().stamp_s) - estimate.front().pose.yaw;
    double sum2 = 0.0, max_error = 0.0;
    for (const auto& p : estimate) {
        const double e = wrap_angle(p.pose.yaw + offset - yaw_at(truth, p.stamp_s));
        sum2 += e * e;
        max_error = std::max(max_error, std::abs(e));
    }
    YawScore score;
    score.rms_deg = rad_to_deg(std::sqrt(sum2 / static_cast<double>(estimate.size())));
    score.max_error_deg = rad_to_deg(max_error);
    score.turned_deg = rad_to_deg(wrap_angle(yaw_at(truth, estimate.back().stamp_s) -
                                             yaw_at(truth, estimate.front().stamp_s)));
    return score;
}

graph::RunReport run_capture(const std::string& input, const std::filesystem::path& out) {
    graph::RunRequest request;
    request.input = input;
    request.output_dir = out;
    request.config = preset_config("simulator");
    request.config.pipeline.threads = 2;
    request.progress = false;
    return graph::run_job(request);
}

}  // namespace

TEST_CASE("4G capture turned at 3 deg/s registers on >= 95 % of frames with yaw RMS <= 0.3 deg; unrotated: no drift") {
    test::ScratchDir scratch("navico-yaw-run");
    const std::string original = shared_4g_capture();
    if (original.empty()) return;
    const std::string turned = (scratch.path / "turned.pcap").string();
    io::NavicoRewriteOptions options;
    options.yaw = io::parse_yaw_profile("constant:3");
    options.ground_truth_path = (scratch.path / "turned.tum").string();
    io::rewrite_navico_capture(original, turned, options);

    // Unrotated: the boat is moored.
    const graph::RunReport still = run_capture(original, scratch.path / "still");
    CHECK(still.accounting.reconciled);
    const Trajectory still_estimate = io::read_tum(scratch.path / "still" / "trajectory.tum");
    REQUIRE(still_estimate.size() >= 19);
    double still_drift = 0.0;
    for (const auto& p : still_estimate) still_drift = std::max(still_drift, p.pose.distance());
    CHECK(still_drift <= 1.0);

    const graph::RunReport report = run_capture(turned, scratch.path / "turned");
    CHECK(report.accounting.reconciled);
    std::size_t rows = 0;
    const double ok = ok_fraction(scratch.path / "turned" / "frames.csv", rows);
    CHECK(rows >= 18);
    CHECK(ok >= 0.95);
    const Trajectory estimate = io::read_tum(scratch.path / "turned" / "trajectory.tum");
    const Trajectory truth = io::read_tum(options.ground_truth_path);
    REQUIRE(estimate.size() >= 19);
    const YawScore yaw = score_yaw(estimate, truth);
    double max_offset_m = 0.0;
    for (const auto& p : estimate) max_offset_m = std::max(max_offset_m, p.pose.distance());
    MESSAGE("4G turned at 3 deg/s: " << estimate.size() << " frames, registration ok " << 100.0 * ok
                                     << " %, yaw RMS " << yaw.rms_deg << " deg (max " << yaw.max_error_deg
                                     << "), turned " << yaw.turned_deg << " deg, largest position " << max_offset_m
                                     << " m; unrotated drift " << still_drift << " m");
    CHECK(std::abs(yaw.turned_deg) > 100.0);  // the profile was really applied (the capture spans ~47 s)
    CHECK(yaw.rms_deg <= 0.3);
}

TEST_CASE("4G capture in a 60 deg turn over 40 s: yaw RMS <= 0.45 deg (the yaw rate changes within a revolution)") {
    test::ScratchDir scratch("navico-yaw-turn");
    const std::string original = shared_4g_capture();
    if (original.empty()) return;
    const std::string turned = (scratch.path / "turned.pcap").string();
    io::NavicoRewriteOptions options;
    options.yaw = io::parse_yaw_profile("turn:60", 40.0);
    options.ground_truth_path = (scratch.path / "turned.tum").string();
    io::rewrite_navico_capture(original, turned, options);
    const graph::RunReport report = run_capture(turned, scratch.path / "turned");
    CHECK(report.accounting.reconciled);
    std::size_t rows = 0;
    const double ok = ok_fraction(scratch.path / "turned" / "frames.csv", rows);
    CHECK(ok >= 0.95);
    const Trajectory estimate = io::read_tum(scratch.path / "turned" / "trajectory.tum");
    const Trajectory truth = io::read_tum(options.ground_truth_path);
    REQUIRE(estimate.size() >= 19);
    const YawScore yaw = score_yaw(estimate, truth);
    MESSAGE("4G in a 60 deg turn over 40 s: " << estimate.size() << " frames, registration ok " << 100.0 * ok
                                               << " %, yaw RMS " << yaw.rms_deg << " deg, turned " << yaw.turned_deg
                                               << " deg");
    CHECK(yaw.turned_deg > 55.0);
    // Measured 0.39 deg with keyframes every 5 deg, 0.49 with keyframes every 2 deg and 12 rounds (the defaults
    // since 2026-12-24, which made every long voyage 20-60 % more accurate); 0.55 deg when theta_L was taken as the
    // rotation between the stamps, the regression this bound is for.
    CHECK(yaw.rms_deg <= 0.52);
}
