// Properties of the marine radar simulator.
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>
#include <thread>

#include "sim/simulator.hpp"

using lodestar::PolarGeometry;
using lodestar::Pose2;
using lodestar::RadarMeta;
using lodestar::wrap_angle;
namespace sim = lodestar::sim;

namespace {

sim::ScenarioOptions small_options(const std::string& scenario, std::uint64_t seed = 1) {
    sim::ScenarioOptions o;
    o.scenario = scenario;
    o.seed = seed;
    o.size_px = 512;
    o.resolution_m = 5.42;  // same range as the default 1024 px at 2.71 m
    return o;
}

/// Warps `prev` into the body frame of the next image, given the rotation T_prev_next (pure yaw `delta`).
cv::Mat rotate_into_next(const cv::Mat& prev, const RadarMeta& meta, double delta) {
    cv::Mat map_x(prev.size(), CV_32FC1), map_y(prev.size(), CV_32FC1);
    const double c = std::cos(delta), s = std::sin(delta);
    for (int r = 0; r < prev.rows; ++r)
        for (int col = 0; col < prev.cols; ++col) {
            const Eigen::Vector2d q_next = meta.pixel_to_body(col, r);
            const Eigen::Vector2d q_prev(c * q_next.x() - s * q_next.y(), s * q_next.x() + c * q_next.y());
            const Eigen::Vector2d px = meta.body_to_pixel(q_prev);
            map_x.at<float>(r, col) = static_cast<float>(px.x());
            map_y.at<float>(r, col) = static_cast<float>(px.y());
        }
    cv::Mat out;
    cv::remap(prev, out, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
    return out;
}

/// Intersection over union of the return masks of two images.
double return_iou(const cv::Mat& a, const cv::Mat& b) {
    int inter = 0, uni = 0;
    for (int r = 0; r < a.rows; ++r)
        for (int c = 0; c < a.cols; ++c) {
            const bool x = a.at<std::uint8_t>(r, c) > 0, y = b.at<std::uint8_t>(r, c) > 0;
            inter += x && y;
            uni += x || y;
        }
    return uni ? static_cast<double>(inter) / uni : 0.0;
}

bool same_image(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

}  // namespace

TEST_CASE("scenarios are listed, described, and bad options are refused") {
    const auto names = sim::scenario_names();
    for (const char* required :
         {"linear-inport", "curved-outport", "steep-turn-harbour", "sparse-coastal", "overlap-steep-turn", "spin-in-place"})
        CHECK(std::find(names.begin(), names.end(), required) != names.end());
    for (const auto& n : names) CHECK(!sim::scenario_description(n).empty());
    CHECK_THROWS_AS(sim::scenario_description("atlantis"), std::invalid_argument);

    sim::ScenarioOptions bad = small_options("atlantis");
    CHECK_THROWS_AS(sim::Simulator{bad}, std::invalid_argument);
    bad = small_options("linear-inport");
    bad.frames = -3;
    CHECK_THROWS_AS(sim::Simulator{bad}, std::invalid_argument);
    bad = small_options("linear-inport");
    bad.resolution_m = 0.0;
    CHECK_THROWS_AS(sim::Simulator{bad}, std::invalid_argument);
    bad = small_options("linear-inport");
    bad.size_px = 4;
    CHECK_THROWS_AS(sim::Simulator{bad}, std::invalid_argument);

    // Both contour kinds occur, and the overlap scenario publishes faster than it turns.
    std::set<lodestar::ContourRcs> kinds;
    for (const auto& n : names) {
        sim::ScenarioOptions o = small_options(n);
        o.frames = 2;
        const sim::Simulator s(o);
        kinds.insert(s.meta().contour_rcs);
        CHECK(s.meta().spokes_per_revolution == 2048);
        CHECK(s.meta().rotation_period_s == doctest::Approx(2.5));
        CHECK(s.meta().center_x_px == doctest::Approx(255.5));
        if (n == "overlap-steep-turn") CHECK(s.publication_period_s() == doctest::Approx(1.0).epsilon(0.01));
        if (n == "sparse-coastal") CHECK(s.meta().contour_rcs == lodestar::ContourRcs::Low);
    }
    CHECK(kinds.size() == 2);
}

TEST_CASE("images are 4-bit quantised, stamped at the newest spoke, with per-azimuth times") {
    sim::ScenarioOptions o = small_options("linear-inport", 3);
    o.frames = 4;
    const sim::Simulator s(o);
    REQUIRE(s.frame_count() == 4);
    const auto f = s.render(2);
    REQUIRE(f.image.type() == CV_8UC1);
    REQUIRE(f.image.rows == 512);
    int returns = 0;
    for (int r = 0; r < f.image.rows; ++r)
        for (int c = 0; c < f.image.cols; ++c) {
            const int v = f.image.at<std::uint8_t>(r, c);
            CHECK_MESSAGE(v % 17 == 0, "pixel value " << v << " is not a 4-bit level");
            returns += v > 0;
        }
    CHECK(returns > 2000);
    CHECK(f.stamp_s > 1.7e9);
    CHECK(f.stamp_s == s.stamp_of(2));
    REQUIRE(f.azimuth_times.size() == 2048);
    double newest = -1e300, oldest = 1e300;
    int missing = 0;
    for (double t : f.azimuth_times.time_s) {
        if (std::isnan(t)) {
            ++missing;
            continue;
        }
        newest = std::max(newest, t);
        oldest = std::min(oldest, t);
    }
    CHECK(missing < 100);
    CHECK(newest <= f.stamp_s + 1e-9);
    CHECK(f.stamp_s - oldest < 2.5);
    CHECK(f.stamp_s - oldest > 2.4);
    // The antenna turns clockwise: the bin counter-clockwise of the newest spoke was acquired just before it,
    // the bin clockwise of it is the oldest (it is acquired next).
    std::size_t i_new = 0;
    for (std::size_t i = 0; i < 2048; ++i)
        if (f.azimuth_times.time_s[i] == newest) i_new = i;
    const double before = f.azimuth_times.time_s[(i_new + 1) % 2048];
    const double next = f.azimuth_times.time_s[(i_new + 2047) % 2048];
    if (!std::isnan(before)) CHECK(std::abs(before - (newest - 2.5 / 2048)) < 1e-5);
    if (!std::isnan(next)) CHECK(std::abs(next - (newest - 2.5 + 2.5 / 2048)) < 1e-5);
    // Blind zone: nothing within 20 m of the radar.
    const RadarMeta m = s.meta();
    for (int r = 0; r < 512; ++r)
        for (int c = 0; c < 512; ++c)
            if (m.pixel_to_body(c, r).norm() < 20.0) CHECK(f.image.at<std::uint8_t>(r, c) == 0);
}

TEST_CASE("pure rotation: consecutive images are rotated by the ground-truth yaw change") {
    sim::ScenarioOptions o = small_options("spin-in-place", 5);
    o.frames = 6;
    const sim::Simulator s(o);
    const RadarMeta meta = s.meta();
    for (int i = 0; i < 4; i += 2) {
        const auto a = s.render(i), b = s.render(i + 1);
        CHECK(std::hypot(b.T_world_body.x - a.T_world_body.x, b.T_world_body.y - a.T_world_body.y) < 1e-6);
        const double delta = wrap_angle(b.T_world_body.yaw - a.T_world_body.yaw);  // yaw of T_a_b
        CHECK(std::abs(lodestar::rad_to_deg(delta)) > 5.0);
        // Scan skew: the antenna sweeps clockwise at Omega = 2 pi / T relative to the hull while the hull turns at
        // omega, so a feature is seen at body azimuth phi with phi (1 - omega / Omega) = bearing - const; between
        // two images the apparent rotation is the yaw change divided by (1 - omega / Omega).
        const double omega = delta / (b.stamp_s - a.stamp_s);
        const double antenna_rate = 2 * M_PI / meta.rotation_period_s;
        const double apparent = delta / (1.0 - omega / antenna_rate);
        const double right = return_iou(rotate_into_next(a.image, meta, apparent), b.image);
        const double none = return_iou(a.image, b.image);
        const double opposite = return_iou(rotate_into_next(a.image, meta, -apparent), b.image);
        // Scan candidate rotations around it: the best must be the apparent rotation.
        double best_iou = -1.0, best_offset_deg = 99.0, iou_2deg_off = 0.0;
        for (double off_deg = -4.0; off_deg <= 4.01; off_deg += 0.125) {
            const double iou = return_iou(rotate_into_next(a.image, meta, apparent + lodestar::deg_to_rad(off_deg)), b.image);
            if (iou > best_iou) best_iou = iou, best_offset_deg = off_deg;
            if (std::abs(std::abs(off_deg) - 2.0) < 1e-6) iou_2deg_off = std::max(iou_2deg_off, iou);
        }
        MESSAGE("yaw change " << lodestar::rad_to_deg(delta) << " deg, apparent " << lodestar::rad_to_deg(apparent)
                              << " deg: IoU " << right << " (best offset " << best_offset_deg << " deg), 2 deg off "
                              << iou_2deg_off << ", no rotation " << none << ", opposite " << opposite);
        CHECK(std::abs(best_offset_deg) <= 0.125);
        CHECK(right > 0.5);
        CHECK(right > iou_2deg_off + 0.05);
        CHECK(right > none + 0.15);
        CHECK(right > opposite + 0.2);
    }
}

TEST_CASE("overlapping publication: stale sectors repeat pixel-identically, refreshed ones change") {
    sim::ScenarioOptions o = small_options("overlap-steep-turn", 2);
    o.frames = 5;
    const sim::Simulator s(o);
    const RadarMeta meta = s.meta();
    for (int i = 1; i + 1 < 5; ++i) {
        const auto a = s.render(i), b = s.render(i + 1);
        CHECK(b.stamp_s - a.stamp_s == doctest::Approx(1.0).epsilon(0.01));
        const auto& ta = a.azimuth_times.time_s;
        const auto& tb = b.azimuth_times.time_s;
        const std::size_t n = ta.size();
        REQUIRE(tb.size() == n);
        std::vector<char> stale(n, 0);
        int stale_bins = 0;
        for (std::size_t k = 0; k < n; ++k) {
            stale[k] = !std::isnan(ta[k]) && ta[k] == tb[k];
            stale_bins += stale[k];
        }
        // 1.0 s of a 2.5 s revolution is refreshed: about 60 % of the bins are stale.
        CHECK(stale_bins > 0.55 * n);
        CHECK(stale_bins < 0.65 * n);
        long stale_pixels = 0, stale_mismatch = 0, fresh_pixels = 0, fresh_differ = 0;
        for (int r = 0; r < a.image.rows; ++r)
            for (int c = 0; c < a.image.cols; ++c) {
                const Eigen::Vector2d p = meta.pixel_to_body(c, r);
                if (p.norm() < 1e-9) continue;
                const std::size_t k = a.azimuth_times.bin_of(std::atan2(p.y(), p.x()));
                const bool is_stale = stale[k] && stale[(k + 1) % n] && stale[(k + n - 1) % n];
                const bool is_fresh = !stale[k] && !stale[(k + 1) % n] && !stale[(k + n - 1) % n];
                const bool differ = a.image.at<std::uint8_t>(r, c) != b.image.at<std::uint8_t>(r, c);
                if (is_stale) {
                    ++stale_pixels;
                    stale_mismatch += differ;
                } else if (is_fresh) {
                    ++fresh_pixels;
                    fresh_differ += differ;
                }
            }
        CHECK(stale_pixels > 50000);
        CHECK(stale_mismatch == 0);
        CHECK(fresh_pixels > 30000);
        CHECK(fresh_differ > 500);
    }
}

TEST_CASE("determinism: same seed gives identical images, another seed another world") {
    sim::ScenarioOptions o = small_options("steep-turn-harbour", 11);
    o.frames = 8;
    const auto c0 = std::chrono::steady_clock::now();
    const sim::Simulator a(o);
    const auto c1 = std::chrono::steady_clock::now();
    const sim::Simulator b(o);
    o.seed = 12;
    const sim::Simulator c(o);
    MESSAGE("constructor " << std::chrono::duration<double>(c1 - c0).count() << " s");
    for (int i : {0, 5}) {
        const auto fa = a.render(i), fb = b.render(i), fc = c.render(i);
        CHECK(same_image(fa.image, fb.image));
        CHECK(fa.stamp_s == fb.stamp_s);
        CHECK(!same_image(fa.image, fc.image));
        CHECK(fa.stamp_s != fc.stamp_s);
        CHECK(a.render(i).image.data != nullptr);
        CHECK(same_image(a.render(i).image, fa.image));  // rendering twice is pure
    }
    const auto ga = a.ground_truth(), gc = c.ground_truth();
    CHECK(std::hypot(ga[0].pose.x - gc[0].pose.x, ga[0].pose.y - gc[0].pose.y) > 1.0);
}

TEST_CASE("ground truth is smooth, within speed and turn-rate limits, in water with land in range") {
    for (const auto& name : sim::scenario_names()) {
        CAPTURE(name);
        const sim::Simulator s(small_options(name, 4));
        const auto gt = s.ground_truth();
        REQUIRE(static_cast<int>(gt.size()) == s.frame_count());
        if (name != "spin-in-place") CHECK((std::abs(gt[0].pose.x) + std::abs(gt[0].pose.y)) > 1.0);
        double length = 0.0;
        for (std::size_t i = 1; i < gt.size(); ++i) {
            length += std::hypot(gt[i].pose.x - gt[i - 1].pose.x, gt[i].pose.y - gt[i - 1].pose.y);
            CHECK(gt[i].stamp_s > gt[i - 1].stamp_s);
        }
        if (name != "spin-in-place") {
            CHECK(length > 1000.0);
            CHECK(length < (name == "circuit-laps" ? 4200.0 : 3200.0));  // three laps of a 1.36 km circuit
        }
        // Continuous pose at 0.1 s: speed <= 8 m/s, yaw rate <= 6 deg/s, bounded acceleration (smooth).
        const double dt = 0.1;
        double max_speed = 0, max_rate = 0, max_accel = 0, max_yaw_accel = 0;
        Pose2 p0 = s.pose_at(gt.front().stamp_s), p1 = s.pose_at(gt.front().stamp_s + dt);
        for (double t = gt.front().stamp_s + 2 * dt; t < gt.back().stamp_s; t += dt) {
            const Pose2 p2 = s.pose_at(t);
            const double v1 = std::hypot(p1.x - p0.x, p1.y - p0.y) / dt;
            const double w1 = wrap_angle(p1.yaw - p0.yaw) / dt, w2 = wrap_angle(p2.yaw - p1.yaw) / dt;
            const double ax = (p2.x - 2 * p1.x + p0.x) / (dt * dt), ay = (p2.y - 2 * p1.y + p0.y) / (dt * dt);
            max_speed = std::max(max_speed, v1);
            max_rate = std::max(max_rate, std::abs(w1));
            max_accel = std::max(max_accel, std::hypot(ax, ay));
            max_yaw_accel = std::max(max_yaw_accel, std::abs(w2 - w1) / dt);
            p0 = p1;
            p1 = p2;
        }
        MESSAGE(name << ": " << gt.size() << " frames, " << length << " m, max speed " << max_speed
                     << " m/s, max yaw rate " << lodestar::rad_to_deg(max_rate) << " deg/s, max accel " << max_accel);
        CHECK(max_speed <= 8.05);
        CHECK(lodestar::rad_to_deg(max_rate) <= 6.05);
        CHECK(max_accel < 1.5);
        CHECK(lodestar::rad_to_deg(max_yaw_accel) < 2.0);
        if (name == "steep-turn-harbour" || name == "overlap-steep-turn")
            CHECK(lodestar::rad_to_deg(max_rate) > 3.5);
        // Always in water; land within 1.3 km most of the time.
        int with_land = 0;
        for (const auto& sp : gt) {
            CHECK(!s.is_land({sp.pose.x, sp.pose.y}));
            bool found = false;
            for (int k = 0; k < 180 && !found; ++k)
                for (double r = 50.0; r < 1300.0 && !found; r += 15.0)
                    found = s.is_land({sp.pose.x + r * std::cos(k * M_PI / 90), sp.pose.y + r * std::sin(k * M_PI / 90)});
            with_land += found;
        }
        CHECK(with_land >= 0.9 * gt.size());
    }
}

TEST_CASE("known landmarks and ships show up as returns where they are") {
    sim::ScenarioOptions o;  // default 1024 px at 2.71 m
    o.scenario = "linear-inport";
    o.seed = 7;
    o.frames = 60;
    const sim::Simulator s(o);
    const RadarMeta meta = s.meta();
    int checked = 0, hit = 0, ships_checked = 0, ships_hit = 0;
    for (int i : {10, 30, 50}) {
        const auto f = s.render(i);
        for (const auto& l : s.landmarks_at(f.stamp_s)) {
            // Where the spoke that looked at the landmark was, at the time it looked.
            Pose2 pose = f.T_world_body;
            double t = f.stamp_s;
            for (int iter = 0; iter < 3; ++iter) {
                const Eigen::Vector2d p_body = pose.inverse() * l.position_world;
                t = f.azimuth_times.at(std::atan2(p_body.y(), p_body.x()));
                if (std::isnan(t)) break;
                pose = s.pose_at(t);
            }
            if (std::isnan(t)) continue;
            Eigen::Vector2d position = l.position_world;
            if (l.kind == sim::Landmark::Kind::MovingShip) {
                for (const auto& m : s.landmarks_at(t))
                    if (m.kind == l.kind && m.half_length_m == l.half_length_m) position = m.position_world;
            }
            const Eigen::Vector2d p_body = pose.inverse() * position;
            const double range = p_body.norm();
            if (range < 60.0 || range > 1000.0) continue;
            const Eigen::Vector2d px = meta.body_to_pixel(p_body);
            int best = 0;
            for (int dr = -2; dr <= 2; ++dr)
                for (int dc = -2; dc <= 2; ++dc) {
                    const int r = static_cast<int>(std::lround(px.y())) + dr, c = static_cast<int>(std::lround(px.x())) + dc;
                    if (r >= 0 && c >= 0 && r < f.image.rows && c < f.image.cols)
                        best = std::max(best, static_cast<int>(f.image.at<std::uint8_t>(r, c)));
                }
            if (l.kind == sim::Landmark::Kind::Buoy) {
                ++checked;
                hit += best >= 200;
            } else {
                ++ships_checked;
                ships_hit += best >= 200;
            }
        }
    }
    MESSAGE(hit << " of " << checked << " buoys and " << ships_hit << " of " << ships_checked << " ships seen");
    REQUIRE(checked >= 10);
    CHECK(hit >= 0.8 * checked);
    REQUIRE(ships_checked >= 3);
    CHECK(ships_hit >= 0.7 * ships_checked);
}

TEST_CASE("contour RCS: high puts the strongest level on the shore face, low puts it inland") {
    for (const std::string name : {"linear-inport", "sparse-coastal"}) {
        CAPTURE(name);
        sim::ScenarioOptions o = small_options(name, 9);
        o.frames = 3;
        const sim::Simulator s(o);
        const auto p = s.render_polar(2);
        const auto& geometry = s.polar_geometry();
        const double rs = geometry.range_step_m;
        // Along each spoke, where the ray first meets the shore (known from the world), compare the image at the
        // shore face with the image further inland.
        std::vector<int> face, interior;
        for (int k = 0; k < p.polar.rows; k += 2) {
            const double t = p.spoke_time_s[k];
            if (std::isnan(t)) continue;
            const Pose2 pose = s.pose_at(t);
            const double theta = pose.yaw + geometry.azimuth_of(k);
            double shore = -1.0;
            for (double r = 60.0; r < geometry.max_range_m() - 20 * rs && shore < 0; r += 0.5)
                if (s.is_land({pose.x + r * std::cos(theta), pose.y + r * std::sin(theta)})) shore = r;
            if (shore < 0) continue;
            const std::uint8_t* row = p.polar.ptr<std::uint8_t>(k);
            const int b = static_cast<int>(std::lround(shore / rs));
            face.push_back(std::max({row[b - 1], row[b], row[b + 1]}));
            for (int q = b + 5; q < b + 15; ++q)
                if (row[q] > 0) interior.push_back(row[q]);
        }
        REQUIRE(face.size() > 200);
        REQUIRE(interior.size() > 200);
        std::nth_element(face.begin(), face.begin() + face.size() / 2, face.end());
        std::nth_element(interior.begin(), interior.begin() + interior.size() / 2, interior.end());
        const int face_median = face[face.size() / 2], interior_median = interior[interior.size() / 2];
        MESSAGE(name << ": " << face.size() << " shore crossings, shore-face median " << face_median
                     << ", interior median " << interior_median);
        if (s.meta().contour_rcs == lodestar::ContourRcs::High) {
            CHECK(face_median == 255);
            CHECK(interior_median < 200);
        } else {
            CHECK(face_median <= 120);
            CHECK(interior_median > 200);
        }
    }
}

TEST_CASE("render is thread-safe: two threads give the same images as one") {
    sim::ScenarioOptions o = small_options("overlap-steep-turn", 6);
    o.frames = 8;
    const sim::Simulator s(o);
    std::vector<cv::Mat> sequential(8), parallel(8);
    const std::clock_t c0 = std::clock();
    for (int i = 0; i < 8; ++i) sequential[i] = s.render(i).image;
    const double cpu_per_frame = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / 8;
    MESSAGE("render at 512 px: " << 1000 * cpu_per_frame << " ms CPU per frame");
    std::thread t1([&] {
        for (int i = 0; i < 8; i += 2) parallel[i] = s.render(i).image;
    });
    std::thread t2([&] {
        for (int i = 7; i >= 1; i -= 2) parallel[i] = s.render(i).image;
    });
    t1.join();
    t2.join();
    for (int i = 0; i < 8; ++i) CHECK(same_image(sequential[i], parallel[i]));
    const sim::Simulator copy = s;  // copies share the world
    CHECK(same_image(copy.render(3).image, sequential[3]));
}

namespace {

struct LandmarkHits {
    int buoys = 0, buoys_hit = 0;
};

/// Buoys in frames `indices` of `s`, looked up at the pixel meta.body_to_pixel puts them (at the acquisition time
/// of the spoke that saw them): how many are there, and how many show a saturated return within 2 pixels.
LandmarkHits buoys_at_their_pixels(const sim::Simulator& s, std::initializer_list<int> indices) {
    LandmarkHits out;
    for (int i : indices) {
        const auto f = s.render(i);
        const RadarMeta& meta = f.meta;
        for (const auto& l : s.landmarks_at(f.stamp_s)) {
            if (l.kind != sim::Landmark::Kind::Buoy) continue;
            Pose2 pose = f.T_world_body;
            double t = f.stamp_s;
            for (int iter = 0; iter < 3 && !std::isnan(t); ++iter) {
                const Eigen::Vector2d p_body = pose.inverse() * l.position_world;
                t = f.azimuth_times.at(std::atan2(p_body.y(), p_body.x()));
                if (!std::isnan(t)) pose = s.pose_at(t);
            }
            if (std::isnan(t)) continue;
            const Eigen::Vector2d p_body = pose.inverse() * l.position_world;
            const double range = p_body.norm();
            if (range < 60.0 || range > 0.95 * meta.inscribed_range_m()) continue;
            const Eigen::Vector2d px = meta.body_to_pixel(p_body);
            int best = 0;
            for (int dr = -2; dr <= 2; ++dr)
                for (int dc = -2; dc <= 2; ++dc) {
                    const int r = static_cast<int>(std::lround(px.y())) + dr, c = static_cast<int>(std::lround(px.x())) + dc;
                    if (r >= 0 && c >= 0 && r < f.image.rows && c < f.image.cols)
                        best = std::max(best, static_cast<int>(f.image.at<std::uint8_t>(r, c)));
                }
            ++out.buoys;
            out.buoys_hit += best >= 200;
        }
    }
    return out;
}

}  // namespace

TEST_CASE("an off-centre radar on an integer pixel: meta says so, landmarks are at their pixels") {
    sim::ScenarioOptions o;  // 1024 px at 2.71 m
    o.scenario = "linear-inport";
    o.seed = 7;
    o.frames = 40;
    o.center_px = Eigen::Vector2i(700, 400);
    const sim::Simulator s(o);
    const RadarMeta meta = s.meta();
    CHECK(meta.center_x_px == 700.0);
    CHECK(meta.center_y_px == 400.0);
    CHECK(meta.image_size_px == 1024);
    const auto f = s.render(20);
    REQUIRE(f.image.rows == 1024);
    REQUIRE(f.image.cols == 1024);
    // The blind zone (25 m) is around the radar pixel, not around the image centre.
    CHECK(cv::countNonZero(f.image(cv::Rect(700 - 6, 400 - 6, 13, 13))) == 0);
    CHECK(cv::countNonZero(f.image) > 1000);
    // The radar's range is the same as for a centred radar: nothing beyond it, returns up to near it.
    const double max_range_m = s.polar_geometry().max_range_m();
    int beyond = 0, far = 0;
    for (int r = 0; r < f.image.rows; ++r)
        for (int c = 0; c < f.image.cols; ++c) {
            if (!f.image.at<std::uint8_t>(r, c)) continue;
            const double range = meta.pixel_to_body(c, r).norm();
            beyond += range > max_range_m + 2 * meta.resolution_m_per_px;
            far += range > 0.8 * max_range_m;
        }
    CHECK(beyond == 0);
    CHECK(far > 0);
    // Buoys: the same ones at their pixels as with the radar at the image centre (some are in a ship's shadow).
    const LandmarkHits hits = buoys_at_their_pixels(s, {10, 20, 30});
    sim::ScenarioOptions centred_options = o;
    centred_options.center_px.reset();
    const LandmarkHits centred_hits = buoys_at_their_pixels(sim::Simulator(centred_options), {10, 20, 30});
    MESSAGE("off-centre radar at (700, 400): " << hits.buoys_hit << " of " << hits.buoys
                                               << " buoys at their pixel; centred radar: " << centred_hits.buoys_hit
                                               << " of " << centred_hits.buoys);
    REQUIRE(hits.buoys >= 5);
    CHECK(hits.buoys == centred_hits.buoys);
    CHECK(hits.buoys_hit == centred_hits.buoys_hit);
    CHECK(hits.buoys_hit >= 0.6 * hits.buoys);

    // A centre on the integer pixel (512, 512), as in the external sequences: the same image shifted by whole
    // pixels, exactly, wherever both images hold the radar's range.
    o.center_px = Eigen::Vector2i(512, 512);
    const sim::Simulator at_512(o);
    CHECK(at_512.meta().center_x_px == 512.0);
    const cv::Mat g = at_512.render(20).image;
    REQUIRE(g.rows == 1024);
    int compared = 0, differ = 0;
    for (int r = 0; r < 1024; ++r)
        for (int c = 0; c < 1024; ++c) {
            const int r2 = r - 400 + 512, c2 = c - 700 + 512;
            if (r2 < 0 || c2 < 0 || r2 >= 1024 || c2 >= 1024) continue;
            ++compared;
            differ += f.image.at<std::uint8_t>(r, c) != g.at<std::uint8_t>(r2, c2);
        }
    CHECK(compared > 400000);
    CHECK(differ == 0);
    o.center_px = Eigen::Vector2i(1024, 10);
    CHECK_THROWS_AS(sim::Simulator{o}, std::invalid_argument);
    o.center_px = Eigen::Vector2i(-1, 10);
    CHECK_THROWS_AS(sim::Simulator{o}, std::invalid_argument);
}

TEST_CASE("Pohang-like 2048 px images: full size, finer resolution, landmarks at their pixels") {
    sim::ScenarioOptions o;
    o.scenario = "linear-inport";
    o.seed = 7;
    o.frames = 40;
    o.size_px = 2048;
    o.resolution_m = 1.355;  // the default range (1.39 km) at twice the pixel density
    const sim::Simulator s(o);
    const RadarMeta meta = s.meta();
    CHECK(meta.image_size_px == 2048);
    CHECK(meta.center_x_px == doctest::Approx(1023.5));
    CHECK(meta.resolution_m_per_px == doctest::Approx(1.355));
    CHECK(s.polar_geometry().samples == 1025);
    const LandmarkHits hits = buoys_at_their_pixels(s, {10, 30});
    MESSAGE("2048 px: " << hits.buoys_hit << " of " << hits.buoys << " buoys at their pixel");
    REQUIRE(hits.buoys >= 5);
    CHECK(hits.buoys_hit >= 0.6 * hits.buoys);  // as at 1024 px, some buoys are in the shadow of a ship
}

TEST_CASE("publication period option: images overlap by the stale fraction") {
    sim::ScenarioOptions o = small_options("linear-inport", 4);
    o.frames = 3;
    o.publication_period_s = 1.25;
    const sim::Simulator s(o);
    CHECK(s.publication_period_s() == doctest::Approx(1.25).epsilon(0.001));
    CHECK(s.stamp_of(1) - s.stamp_of(0) == doctest::Approx(1.25).epsilon(0.001));
    // Half of each image's spokes are those of the previous image (same acquisition times).
    const auto a = s.render_polar(1), b = s.render_polar(2);
    int shared = 0, acquired = 0;
    for (std::size_t k = 0; k < a.spoke_time_s.size(); ++k) {
        if (std::isnan(b.spoke_time_s[k])) continue;
        ++acquired;
        shared += a.spoke_time_s[k] == b.spoke_time_s[k];
    }
    CHECK(shared == doctest::Approx(0.5 * acquired).epsilon(0.02));
    o.publication_period_s = 3.0;  // more than a revolution: spokes would never be published
    CHECK_THROWS_AS(sim::Simulator{o}, std::invalid_argument);
}

TEST_CASE("range steps: a new range changes the sample spacing, landmarks stay at their metric place") {
    sim::ScenarioOptions o = small_options("linear-inport", 7);
    o.resolution_m = 2.71;  // 512 px: 694 m of range, then 1389 m from frame 20 on
    o.frames = 40;
    o.range_steps = {{20, 5.42}};
    const sim::Simulator s(o);
    CHECK(s.range_step_of(19) == 2.71);
    CHECK(s.range_step_of(20) == 5.42);
    CHECK(s.polar_geometry_of(20).range_step_m == 5.42);
    CHECK(s.polar_geometry_of(20).samples == s.polar_geometry_of(19).samples);  // same samples per spoke
    CHECK(s.meta_of(19).resolution_m_per_px == 2.71);
    CHECK(s.meta_of(39).resolution_m_per_px == 5.42);
    const auto after = s.render(24);
    CHECK(after.meta.resolution_m_per_px == 5.42);
    CHECK(after.image.rows == 512);
    CHECK(same_image(s.render_polar(24).polar, s.render_polar(24, 5.42).polar));

    // The same revolution at both ranges: every buoy in range of both shows its strongest return at the same
    // metric range, i.e. at half the sample index in the coarse spokes.
    const PolarGeometry gf = s.polar_geometry_of(19), gc = s.polar_geometry_of(20);
    int buoys = 0, agree = 0, far_only = 0, beyond_short_range = 0;
    for (int index : {24, 30, 36}) {
        const auto fine = s.render_polar(index, 2.71), coarse = s.render_polar(index, 5.42);
        CHECK(coarse.range_step_m == 5.42);
        REQUIRE(fine.spoke_time_s.size() == coarse.spoke_time_s.size());  // same spokes, same times
        for (std::size_t k = 0; k < fine.spoke_time_s.size(); ++k)
            REQUIRE((fine.spoke_time_s[k] == coarse.spoke_time_s[k] ||
                     (std::isnan(fine.spoke_time_s[k]) && std::isnan(coarse.spoke_time_s[k]))));
        // The longer range sees beyond the shorter one.
        beyond_short_range += cv::countNonZero(coarse.polar.colRange(gf.samples / 2 + 2, gc.samples));
        for (const auto& l : s.landmarks_at(fine.stamp_s)) {
            if (l.kind != sim::Landmark::Kind::Buoy) continue;
            Pose2 pose = s.pose_at(fine.stamp_s);
            int spoke = 0;
            for (int iter = 0; iter < 3; ++iter) {
                const Eigen::Vector2d p = pose.inverse() * l.position_world;
                spoke = gf.spoke_of(std::atan2(p.y(), p.x()));
                if (std::isnan(fine.spoke_time_s[spoke])) break;
                pose = s.pose_at(fine.spoke_time_s[spoke]);
            }
            if (std::isnan(fine.spoke_time_s[spoke])) continue;
            const double range = (pose.inverse() * l.position_world).norm();
            if (range < 60.0 || range > gc.max_range_m() - 10.0) continue;
            // Range of the strongest return near the expected sample, in the spoke and its neighbours.
            auto peak_range = [&](const cv::Mat& polar, const PolarGeometry& g) {
                const int b0 = static_cast<int>(std::lround(range / g.range_step_m));
                int best = 0;
                double at = -1.0;
                for (int ds = -2; ds <= 2; ++ds) {
                    const std::uint8_t* row = polar.ptr<std::uint8_t>((spoke + ds + g.spokes) % g.spokes);
                    for (int b = std::max(0, b0 - 3); b <= std::min(g.samples - 1, b0 + 3); ++b)
                        if (row[b] > best) best = row[b], at = b * g.range_step_m;
                }
                return best >= 200 ? at : -1.0;
            };
            const double in_coarse = peak_range(coarse.polar, gc);
            if (range > gf.max_range_m() - 10.0) {
                far_only += in_coarse >= 0.0;  // beyond the short range: seen only after the step
                continue;
            }
            const double in_fine = peak_range(fine.polar, gf);
            if (in_fine < 0.0 || in_coarse < 0.0) continue;
            ++buoys;
            agree += std::abs(in_fine - in_coarse) <= 1.5 * gc.range_step_m;
        }
    }
    MESSAGE("range step 2.71 -> 5.42 m: " << agree << " of " << buoys << " buoys at the same range, " << far_only
                                          << " seen only at the longer range, " << beyond_short_range
                                          << " returns beyond the shorter range");
    REQUIRE(buoys >= 3);
    CHECK(agree == buoys);
    CHECK(beyond_short_range > 1000);

    o.range_steps = {{20, 5.42}, {10, 2.71}};  // not increasing
    CHECK_THROWS_AS(sim::Simulator{o}, std::invalid_argument);
    o.range_steps = {{3, -1.0}};
    CHECK_THROWS_AS(sim::Simulator{o}, std::invalid_argument);
}
