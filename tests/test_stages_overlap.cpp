// Overlapping data elimination (Eq. 7): stale sectors from pixels and from acquisition times.
#include <doctest/doctest.h>

#include "test_support.hpp"

using lodestar::test::square_meta;

#include <cmath>
#include <ctime>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "model/config.hpp"
#include "stages/overlap.hpp"
#include "stages/polar_lookup.hpp"

using namespace lodestar;

namespace {

/// One acquisition of a fixed scene: islands with speckle and random sea clutter, a few % of the pixels.
cv::Mat acquire(const RadarMeta& meta, unsigned seed) {
    const int n = meta.image_size_px;
    cv::Mat structure = cv::Mat::zeros(n, n, CV_8UC1);
    cv::circle(structure, {n / 2 + 200, n / 2 - 150}, 40, cv::Scalar(1), cv::FILLED);
    cv::circle(structure, {n / 2 - 300, n / 2 + 60}, 25, cv::Scalar(1), cv::FILLED);
    cv::ellipse(structure, {n / 2 + 20, n / 2 + 380}, {120, 30}, 20, 0, 360, cv::Scalar(1), cv::FILLED);
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> speckle(120, 255), clutter(1, 90);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    cv::Mat img = cv::Mat::zeros(n, n, CV_8UC1);
    for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c) {
            if (structure.at<std::uint8_t>(r, c)) img.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(speckle(rng));
            else if (unit(rng) < 0.02) img.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(clutter(rng));
        }
    return img;
}

/// `curr` with the pixels of `sectors` copied from `prev`: an image published before the radar swept them.
cv::Mat with_copied_sectors(const cv::Mat& prev, cv::Mat curr, const RadarMeta& meta, const std::set<int>& sectors,
                            int n_sectors) {
    for (int r = 0; r < curr.rows; ++r)
        for (int c = 0; c < curr.cols; ++c)
            if (sectors.count(azimuth_sector(pixel_azimuth_rad(meta, c, r), n_sectors)))
                curr.at<std::uint8_t>(r, c) = prev.at<std::uint8_t>(r, c);
    return curr;
}

std::set<int> stale_set(const StaleSectors& s) {
    std::set<int> out;
    for (int i = 0; i < s.sectors(); ++i)
        if (s.stale[i]) out.insert(i);
    return out;
}

double cpu_ms() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

}  // namespace

TEST_CASE("overlapping pair: exactly the copied sectors are stale") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const OverlapConfig cfg;  // 256 sectors, min_returns 8
    const PixelSectorMap table(meta, cfg.sectors);
    const cv::Mat prev = acquire(meta, 1);
    std::set<int> copied;
    for (int s = 40; s < 96; ++s) copied.insert(s);  // a block not yet swept again
    for (int s : {250, 251, 252, 253, 254, 255, 0, 1, 2, 3, 177}) copied.insert(s);  // across the bow, and a lone one
    const cv::Mat curr = with_copied_sectors(prev, acquire(meta, 2), meta, copied, cfg.sectors);
    const StaleSectors stale = detect_stale_sectors(prev, curr, meta, cfg);
    CHECK(stale.sectors() == 256);
    CHECK(stale.count() == static_cast<int>(copied.size()));
    CHECK(stale_set(stale) == copied);
    CHECK(stale_set(detect_stale_sectors(prev, curr, table, cfg)) == copied);
    // is_stale follows the sector convention: sector 40 starts at 2 pi 40 / 256.
    const double w = 2 * std::numbers::pi / 256;
    CHECK(stale.is_stale(40.5 * w));
    CHECK_FALSE(stale.is_stale(39.5 * w));
    CHECK(stale.is_stale(-0.5 * w));  // sector 255, wrapped
    CHECK(stale.is_stale(2 * std::numbers::pi + 0.5 * w));
    // Disabled: nothing.
    OverlapConfig off = cfg;
    off.enabled = false;
    CHECK(detect_stale_sectors(prev, curr, meta, off).count() == 0);
}

TEST_CASE("full-revolution data: nothing is removed") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const OverlapConfig cfg;
    for (unsigned seed = 1; seed < 4; ++seed) {
        const StaleSectors stale = detect_stale_sectors(acquire(meta, seed), acquire(meta, seed + 10), meta, cfg);
        CHECK(stale.count() == 0);
    }
    // Empty sea in half of the circle, identical because empty: not stale either.
    cv::Mat a = acquire(meta, 5), b = acquire(meta, 6);
    a(cv::Rect(0, 0, 1024, 512)).setTo(0);  // everything ahead of the radar empty
    b(cv::Rect(0, 0, 1024, 512)).setTo(0);
    CHECK(detect_stale_sectors(a, b, meta, cfg).count() == 0);
    // Sectors with fewer returns than min_returns are not judged, even when identical.
    cv::Mat sparse_prev = cv::Mat::zeros(1024, 1024, CV_8UC1);
    for (int i = 0; i < 3; ++i) sparse_prev.at<std::uint8_t>(700 + i, 512) = 50;  // astern, 3 returns
    cv::Mat sparse_curr = sparse_prev.clone();
    CHECK(detect_stale_sectors(sparse_prev, sparse_curr, meta, cfg).count() == 0);
    OverlapConfig low = cfg;
    low.min_returns = 3;
    CHECK(detect_stale_sectors(sparse_prev, sparse_curr, meta, low).count() == 1);
}

TEST_CASE("stale sectors from acquisition times agree with the pixels") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const OverlapConfig cfg;
    const int bins = 2048;  // spokes, counter-clockwise bins from the bow
    const double period = 2.5;
    std::set<int> copied;
    for (int s = 100; s < 180; ++s) copied.insert(s);
    for (int s : {255, 0, 7}) copied.insert(s);
    AzimuthTimes prev, curr;
    prev.time_s.resize(bins);
    curr.time_s.resize(bins);
    for (int b = 0; b < bins; ++b) {
        prev.time_s[b] = 100.0 + period * b / bins;
        const double centre = 2 * std::numbers::pi * (b + 0.5) / bins;
        curr.time_s[b] = copied.count(azimuth_sector(centre, cfg.sectors)) ? prev.time_s[b] : prev.time_s[b] + period;
    }
    const StaleSectors from_times = stale_from_times(prev, curr, cfg.sectors);
    CHECK(stale_set(from_times) == copied);

    const cv::Mat prev_img = acquire(meta, 21);
    const cv::Mat curr_img = with_copied_sectors(prev_img, acquire(meta, 22), meta, copied, cfg.sectors);
    CHECK(detect_stale_sectors(prev_img, curr_img, meta, cfg).stale == from_times.stale);

    // Full revolution in time: nothing.
    AzimuthTimes next = prev;
    for (double& t : next.time_s) t += period;
    CHECK(stale_from_times(prev, next, cfg.sectors).count() == 0);
    // A sector refreshed in part is kept (like a sector whose pixels differ).
    AzimuthTimes partial = prev;
    partial.time_s[8 * 30 + 3] += 0.1;  // one of the 8 bins of sector 30
    const StaleSectors p = stale_from_times(prev, partial, cfg.sectors);
    CHECK(p.count() == cfg.sectors - 1);
    CHECK_FALSE(p.stale[30]);
    // Coarser times than sectors: each sector takes the bin holding its centre.
    AzimuthTimes coarse_prev, coarse_curr;
    coarse_prev.time_s.assign(128, 1.0);
    coarse_curr.time_s.assign(128, 2.0);
    coarse_curr.time_s[5] = 1.0;
    CHECK(stale_set(stale_from_times(coarse_prev, coarse_curr, 256)) == std::set<int>{10, 11});
    // Missing spokes: never acquired now although acquired before -> old data shown; never acquired -> fresh.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    AzimuthTimes gap_prev = coarse_prev, gap_curr = coarse_curr;
    gap_curr.time_s[5] = 2.0;
    gap_curr.time_s[9] = nan;
    gap_prev.time_s[20] = nan;
    gap_curr.time_s[20] = nan;
    gap_prev.time_s[21] = nan;
    CHECK(stale_set(stale_from_times(gap_prev, gap_curr, 256)) == std::set<int>{18, 19});
    CHECK_THROWS_AS(stale_from_times(prev, coarse_curr, 256), std::invalid_argument);
    CHECK_THROWS_AS(stale_from_times(prev, curr, 0), std::invalid_argument);
}

TEST_CASE("bad input is refused") {
    const RadarMeta meta = square_meta(256, 1.0);
    const cv::Mat a = cv::Mat::zeros(256, 256, CV_8UC1);
    CHECK_THROWS_AS(detect_stale_sectors(a, cv::Mat::zeros(255, 256, CV_8UC1), meta, OverlapConfig{}),
                    std::invalid_argument);
    OverlapConfig none;
    none.sectors = 0;
    CHECK_THROWS_AS(detect_stale_sectors(a, a, meta, none), std::invalid_argument);
    CHECK_THROWS_AS(detect_stale_sectors(a, a, PixelSectorMap(meta, 128), OverlapConfig{}), std::invalid_argument);
}

TEST_CASE("timing: stale-sector detection on a 1024 px image with a few % returns") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const OverlapConfig cfg;
    const cv::Mat prev = acquire(meta, 31);
    const cv::Mat curr = acquire(meta, 32);
    double t0 = cpu_ms();
    const PixelSectorMap table(meta, cfg.sectors);
    const double build = cpu_ms() - t0;
    const int reps = 50;
    int count = 0;
    t0 = cpu_ms();
    for (int i = 0; i < reps; ++i) count += detect_stale_sectors(prev, curr, table, cfg).count();
    const double with_table = (cpu_ms() - t0) / reps;
    t0 = cpu_ms();
    for (int i = 0; i < reps; ++i) count += detect_stale_sectors(prev, curr, meta, cfg).count();
    const double on_the_fly = (cpu_ms() - t0) / reps;
    CHECK(count == 0);
    MESSAGE("1024 px, " << 100.0 * cv::countNonZero(curr) / curr.total() << " % returns: " << with_table
                        << " ms with table (build " << build << " ms, " << table.memory_bytes() / 1048576.0
                        << " MiB), " << on_the_fly << " ms on the fly");
}
