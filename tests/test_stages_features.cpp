// Marine features: contour, k-nearest, contour+k-nearest and the k-strongest baseline.
#include <doctest/doctest.h>

#include "test_support.hpp"

using lodestar::test::square_meta;

#include <algorithm>
#include <cmath>
#include <ctime>
#include <map>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <thread>

#include "model/config.hpp"
#include "stages/features.hpp"
#include "stages/overlap.hpp"

using namespace lodestar;

namespace {

FeatureConfig resolved_features(const RadarMeta& meta, FeatureMode mode, int k, int bins) {
    Config c;
    c.features.mode = mode;
    c.features.k = k;
    c.features.azimuth_bins = bins;
    return resolve(c, meta).features;
}

/// (col, row) of a body-frame point, rounded to the pixel.
cv::Point pixel_of(const RadarMeta& meta, const Eigen::Vector2d& p) {
    const Eigen::Vector2d px = meta.body_to_pixel(p);
    return {static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y()))};
}

std::set<std::pair<int, int>> pixels_of(const RadarMeta& meta, const PointCloud& cloud) {
    std::set<std::pair<int, int>> s;
    for (const auto& p : cloud) {
        const cv::Point q = pixel_of(meta, p.position_m);
        s.insert({q.x, q.y});
    }
    return s;
}

bool is_return(const cv::Mat& img, int c, int r, int threshold) {
    return c >= 0 && r >= 0 && c < img.cols && r < img.rows && img.at<std::uint8_t>(r, c) >= threshold;
}

/// Brute-force reference: every pixel, straight from the definitions in features.hpp.
PointCloud reference(const cv::Mat& img, const RadarMeta& meta, const FeatureConfig& cfg, const StaleSectors* stale) {
    struct C {
        float range;
        std::uint32_t index;
        std::uint8_t value;
        float azimuth;
    };
    std::vector<std::vector<C>> per(cfg.azimuth_bins);
    const int thr = std::max(cfg.return_threshold, 1);
    for (int r = 0; r < img.rows; ++r) {
        for (int c = 0; c < img.cols; ++c) {
            const int v = img.at<std::uint8_t>(r, c);
            if (v == 0) continue;
            bool ok = false;
            if (cfg.mode == FeatureMode::KStrongest) {
                ok = v >= cfg.kstrongest_z_min;
            } else if (cfg.mode == FeatureMode::KNearest) {
                ok = v >= thr;
            } else {
                const bool pass = meta.contour_rcs == ContourRcs::High ? v >= cfg.contour_high_threshold
                                                                       : v <= cfg.contour_low_threshold;
                const bool boundary = !is_return(img, c - 1, r, thr) || !is_return(img, c + 1, r, thr) ||
                                      !is_return(img, c, r - 1, thr) || !is_return(img, c, r + 1, thr);
                ok = v >= thr && pass && (boundary || !cfg.contour_boundary);
            }
            if (!ok) continue;
            const float range = pixel_range_m(meta, c, r);
            const float az = pixel_azimuth_rad(meta, c, r);
            if (range < static_cast<float>(cfg.min_range_m) || range > static_cast<float>(cfg.max_range_m)) continue;
            if (stale && stale->is_stale(az)) continue;
            per[azimuth_sector(az, cfg.azimuth_bins)].push_back(
                {range, static_cast<std::uint32_t>(r * img.cols + c), static_cast<std::uint8_t>(v), az});
        }
    }
    PointCloud out;
    for (auto& v : per) {
        auto near = [](const C& a, const C& b) { return a.range != b.range ? a.range < b.range : a.index < b.index; };
        if (cfg.mode == FeatureMode::KStrongest)
            std::sort(v.begin(), v.end(), [&](const C& a, const C& b) {
                return a.value != b.value ? a.value > b.value : near(a, b);
            });
        else
            std::sort(v.begin(), v.end(), near);
        if (cfg.mode != FeatureMode::Contour && static_cast<int>(v.size()) > cfg.k) v.resize(cfg.k);
        std::sort(v.begin(), v.end(), near);
        for (const auto& c : v) {
            RadarPoint p;
            p.position_m = meta.pixel_to_body(c.index % img.cols, c.index / img.cols);
            p.intensity = c.value;
            p.azimuth_rad = c.azimuth;
            p.range_m = c.range;
            out.push_back(p);
        }
    }
    return out;
}

void check_same(const PointCloud& a, const PointCloud& b) {
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        CHECK(a[i].position_m == b[i].position_m);
        CHECK(a[i].intensity == b[i].intensity);
        CHECK(a[i].azimuth_rad == b[i].azimuth_rad);
        CHECK(a[i].range_m == b[i].range_m);
    }
}

/// Scattered returns of random intensity (a few % of the pixels) plus some blobs.
cv::Mat scattered(int size, unsigned seed, double fill) {
    cv::Mat img = cv::Mat::zeros(size, size, CV_8UC1);
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> pos(0, size - 1), val(1, 255);
    const int n = static_cast<int>(fill * size * size);
    for (int i = 0; i < n; ++i) img.at<std::uint8_t>(pos(rng), pos(rng)) = static_cast<std::uint8_t>(val(rng));
    for (int i = 0; i < 12; ++i)
        cv::circle(img, {pos(rng), pos(rng)}, 3 + i % 9, cv::Scalar(150 + 8 * i), cv::FILLED);
    return img;
}

}  // namespace

TEST_CASE("contour of a high-RCS island is its boundary, not its interior") {
    const RadarMeta meta = square_meta(401, 1.0, ContourRcs::High);
    cv::Mat img = cv::Mat::zeros(401, 401, CV_8UC1);
    const cv::Point centre(300, 140);
    cv::circle(img, centre, 25, cv::Scalar(230), cv::FILLED);
    FeatureConfig cfg = resolved_features(meta, FeatureMode::Contour, 20, 2048);
    cfg.contour_boundary = true;  // the boundary test of the return region (the default is the RCS filter alone)
    const PointCloud cloud = extract_features(img, meta, cfg, nullptr);
    const auto pixels = pixels_of(meta, cloud);
    // Independently: filled pixels with a 4-neighbour outside the disk.
    std::set<std::pair<int, int>> boundary;
    int filled = 0;
    for (int r = 0; r < 401; ++r)
        for (int c = 0; c < 401; ++c) {
            if (img.at<std::uint8_t>(r, c) == 0) continue;
            ++filled;
            if (!img.at<std::uint8_t>(r - 1, c) || !img.at<std::uint8_t>(r + 1, c) || !img.at<std::uint8_t>(r, c - 1) ||
                !img.at<std::uint8_t>(r, c + 1))
                boundary.insert({c, r});
        }
    CHECK(pixels == boundary);
    CHECK(cloud.size() < static_cast<std::size_t>(filled) / 4);
    CHECK(cloud.size() > 100);  // about the circumference 2 pi 25
    for (const auto& p : cloud) {
        const cv::Point q = pixel_of(meta, p.position_m);
        CHECK(std::hypot(q.x - centre.x, q.y - centre.y) > 22.0);  // nothing from the interior
        CHECK(p.intensity == 230.0f);
    }
    // Weak returns do not pass the high-pass filter.
    cv::Mat weak = img * 0.5;
    CHECK(extract_features(weak, meta, cfg, nullptr).empty());
    // Without the boundary test the whole island passes the filter.
    FeatureConfig filter_only = cfg;
    filter_only.contour_boundary = false;
    CHECK(static_cast<int>(extract_features(img, meta, filter_only, nullptr).size()) == filled);
}

TEST_CASE("contour of a low-RCS island is its weak outer rim") {
    const RadarMeta meta = square_meta(401, 1.0, ContourRcs::Low);
    cv::Mat img = cv::Mat::zeros(401, 401, CV_8UC1);
    const cv::Point centre(120, 260);
    cv::circle(img, centre, 30, cv::Scalar(100), cv::FILLED);  // weak coastal band ...
    cv::circle(img, centre, 26, cv::Scalar(250), cv::FILLED);  // ... around a saturated interior
    FeatureConfig cfg = resolved_features(meta, FeatureMode::Contour, 20, 2048);
    cfg.contour_boundary = true;  // the boundary test of the return region (the default is the RCS filter alone)
    const PointCloud cloud = extract_features(img, meta, cfg, nullptr);
    REQUIRE(cloud.size() > 100);
    std::set<std::pair<int, int>> outer;
    for (int r = 1; r < 400; ++r)
        for (int c = 1; c < 400; ++c)
            if (img.at<std::uint8_t>(r, c) &&
                (!img.at<std::uint8_t>(r - 1, c) || !img.at<std::uint8_t>(r + 1, c) ||
                 !img.at<std::uint8_t>(r, c - 1) || !img.at<std::uint8_t>(r, c + 1)))
                outer.insert({c, r});
    CHECK(pixels_of(meta, cloud) == outer);
    for (const auto& p : cloud) {
        CHECK(p.intensity == 100.0f);
        const cv::Point q = pixel_of(meta, p.position_m);
        CHECK(std::hypot(q.x - centre.x, q.y - centre.y) > 27.0);
    }
    // The same image seen as a high-RCS radar: the saturated interior is enclosed, no boundary at all.
    RadarMeta high = meta;
    high.contour_rcs = ContourRcs::High;
    CHECK(extract_features(img, high, cfg, nullptr).empty());
}

TEST_CASE("k-nearest: at most k per azimuth, exactly the nearest, minimum range applied before counting") {
    const RadarMeta meta = square_meta(512, 2.0);
    const cv::Mat img = scattered(512, 11, 0.03);
    for (int k : {1, 3, 10}) {
        const FeatureConfig cfg = resolved_features(meta, FeatureMode::KNearest, k, 360);
        const PointCloud cloud = extract_features(img, meta, cfg, nullptr);
        check_same(cloud, reference(img, meta, cfg, nullptr));
        std::map<int, int> count;
        for (const auto& p : cloud) {
            ++count[azimuth_sector(p.azimuth_rad, cfg.azimuth_bins)];
            CHECK(p.range_m >= cfg.min_range_m);
            CHECK(p.range_m <= cfg.max_range_m);
        }
        for (const auto& [s, c] : count) CHECK(c <= k);
        CHECK(count.size() > 300);
    }
    // Returns inside the minimum range must not use up the k.
    cv::Mat ring = cv::Mat::zeros(512, 512, CV_8UC1);
    cv::circle(ring, {255, 255}, 4, cv::Scalar(200), cv::FILLED);  // radar's own clutter, < 8 px
    cv::circle(ring, {255, 255}, 60, cv::Scalar(100), 1);
    cv::circle(ring, {255, 255}, 90, cv::Scalar(100), 1);
    FeatureConfig cfg = resolved_features(meta, FeatureMode::KNearest, 1, 64);
    const PointCloud cloud = extract_features(ring, meta, cfg, nullptr);
    REQUIRE(!cloud.empty());
    for (const auto& p : cloud) {
        CHECK(p.range_m > 55 * 2.0);
        CHECK(p.range_m < 65 * 2.0);
    }
    cfg.min_range_m = 75 * 2.0;
    for (const auto& p : extract_features(ring, meta, cfg, nullptr)) CHECK(p.range_m > 85 * 2.0);
    cfg.max_range_m = 80 * 2.0;
    CHECK(extract_features(ring, meta, cfg, nullptr).empty());
}

TEST_CASE("contour+knearest takes the k nearest contour pixels per azimuth") {
    for (ContourRcs rcs : {ContourRcs::High, ContourRcs::Low}) {
        const RadarMeta meta = square_meta(512, 2.0, rcs);
        const cv::Mat img = scattered(512, 12, 0.04);
        const FeatureConfig cfg = resolved_features(meta, FeatureMode::ContourKNearest, 4, 512);
        const PointCloud cloud = extract_features(img, meta, cfg, nullptr);
        CHECK(cloud.size() > 200);
        check_same(cloud, reference(img, meta, cfg, nullptr));
        FeatureConfig all = cfg;
        all.mode = FeatureMode::Contour;
        const PointCloud contour = extract_features(img, meta, all, nullptr);
        CHECK(contour.size() > cloud.size());
        check_same(contour, reference(img, meta, all, nullptr));
    }
}

TEST_CASE("k-strongest returns the k strongest above z_min") {
    const RadarMeta meta = square_meta(512, 2.0);
    const cv::Mat img = scattered(512, 13, 0.05);
    for (int k : {1, 5, 40}) {
        FeatureConfig cfg = resolved_features(meta, FeatureMode::KStrongest, k, 400);
        cfg.kstrongest_z_min = 60;
        const PointCloud cloud = extract_features(img, meta, cfg, nullptr);
        check_same(cloud, reference(img, meta, cfg, nullptr));
        for (const auto& p : cloud) CHECK(p.intensity >= 60.0f);
    }
    // One azimuth, explicit: the strongest wins over the nearest.
    cv::Mat line = cv::Mat::zeros(512, 512, CV_8UC1);
    for (int r = 20; r < 240; r += 10) line.at<std::uint8_t>(r, 255) = static_cast<std::uint8_t>(50 + r / 2);
    FeatureConfig cfg = resolved_features(meta, FeatureMode::KStrongest, 2, 64);
    const PointCloud two = extract_features(line, meta, cfg, nullptr);
    REQUIRE(two.size() == 2);
    // The strongest are the two nearest the bow end of the line (rows 230 and 220); output ordered by range.
    CHECK(two[0].intensity == 50 + 230 / 2);
    CHECK(two[1].intensity == 50 + 220 / 2);
    CHECK(two[0].range_m < two[1].range_m);
}

TEST_CASE("stale sectors produce no points; order is by sector then range; table path is identical") {
    const RadarMeta meta = square_meta(512, 2.0);
    const cv::Mat img = scattered(512, 14, 0.03);
    StaleSectors stale;
    stale.stale.assign(16, 0);
    for (int s : {0, 3, 4, 5, 15}) stale.stale[s] = 1;
    const PixelPolarTable table(meta);
    for (FeatureMode mode : {FeatureMode::KStrongest, FeatureMode::Contour, FeatureMode::KNearest,
                             FeatureMode::ContourKNearest}) {
        const FeatureConfig cfg = resolved_features(meta, mode, 5, 720);
        const PointCloud with = extract_features(img, meta, cfg, &stale);
        const PointCloud without = extract_features(img, meta, cfg, nullptr);
        CHECK(with.size() < without.size());
        for (const auto& p : with) CHECK_FALSE(stale.is_stale(p.azimuth_rad));
        // Removing the stale sectors leaves the others untouched.
        PointCloud filtered;
        for (const auto& p : without)
            if (!stale.is_stale(p.azimuth_rad)) filtered.push_back(p);
        check_same(with, filtered);
        for (std::size_t i = 1; i < without.size(); ++i) {
            const int s0 = azimuth_sector(without[i - 1].azimuth_rad, cfg.azimuth_bins);
            const int s1 = azimuth_sector(without[i].azimuth_rad, cfg.azimuth_bins);
            CHECK((s0 < s1 || (s0 == s1 && without[i - 1].range_m <= without[i].range_m)));
        }
        check_same(extract_features(img, table, cfg, &stale), with);
        const FeatureExtractor extractor(meta, cfg);
        check_same(extractor.extract(img, nullptr), without);
    }
}

TEST_CASE("bad input is refused") {
    const RadarMeta meta = square_meta(128, 1.0);
    const FeatureConfig cfg = resolved_features(meta, FeatureMode::KNearest, 5, 64);
    CHECK_THROWS_AS(extract_features(cv::Mat::zeros(100, 128, CV_8UC1), meta, cfg, nullptr), std::invalid_argument);
    CHECK_THROWS_AS(extract_features(cv::Mat::zeros(128, 128, CV_32FC1), meta, cfg, nullptr), std::invalid_argument);
    CHECK_THROWS_AS(extract_features(cv::Mat::zeros(128, 128, CV_8UC1), meta, FeatureConfig{}, nullptr),
                    std::invalid_argument);  // unresolved
}

TEST_CASE("timing: features of a 1024 px image with a few % returns") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const cv::Mat img = scattered(1024, 15, 0.03);
    const double fill = cv::countNonZero(img) / static_cast<double>(img.total());
    auto cpu_ms = [] {
        timespec ts{};
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
        return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
    };
    std::string report;
    for (FeatureMode mode : {FeatureMode::KStrongest, FeatureMode::ContourKNearest}) {
        const FeatureConfig cfg = resolved_features(meta, mode, 20, 2048);
        double t0 = cpu_ms();
        const FeatureExtractor extractor(meta, cfg);
        const double build = cpu_ms() - t0;
        const int reps = 50;
        std::size_t points = 0;
        t0 = cpu_ms();
        for (int i = 0; i < reps; ++i) points = extractor.extract(img, nullptr).size();
        const double with_table = (cpu_ms() - t0) / reps;
        t0 = cpu_ms();
        for (int i = 0; i < reps; ++i) points = extract_features(img, meta, cfg, nullptr).size();
        const double on_the_fly = (cpu_ms() - t0) / reps;
        CHECK(points > 0);
        report += std::string(to_string(mode)) + ": " + std::to_string(with_table) + " ms with table (build " +
                  std::to_string(build) + " ms), " + std::to_string(on_the_fly) + " ms on the fly, " +
                  std::to_string(points) + " points; ";
    }
    MESSAGE("1024 px, " << 100 * fill << " % returns: " << report);
}
