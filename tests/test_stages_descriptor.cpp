// LodeStar descriptor (Eq. 1) and circular cross-correlation (Eq. 2).
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <thread>
#include <ctime>

#include "model/config.hpp"
#include "stages/descriptor.hpp"
#include "stages/polar_lookup.hpp"
#include "stages/scan_conversion.hpp"
#include "test_support.hpp"

using lodestar::test::square_meta;

using namespace lodestar;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

DescriptorConfig resolved_descriptor(const RadarMeta& meta, double max_rotation_deg = 180.0) {
    Config c;
    c.descriptor.max_rotation_deg = max_rotation_deg;
    return resolve(c, meta).descriptor;
}

double wrap_deg(double a) {
    a = std::fmod(a, 360.0);
    if (a <= -180.0) a += 360.0;
    if (a > 180.0) a -= 360.0;
    return a;
}

/// A harbour-like world (metres): islands and a stretch of coast, drawn anti-aliased from the body frame of a
/// vessel at the origin with heading `heading_rad` (counter-clockwise). Sea clutter near the vessel is random.
cv::Mat render_scene(const RadarMeta& meta, double heading_rad, unsigned clutter_seed, int clutter_points = 300) {
    cv::Mat image = cv::Mat::zeros(meta.image_size_px, meta.image_size_px, CV_8UC1);
    std::vector<std::vector<Eigen::Vector2d>> world;
    auto ellipse = [&](double cx, double cy, double a, double b, double rot, int n = 48) {
        std::vector<Eigen::Vector2d> poly;
        for (int i = 0; i < n; ++i) {
            const double t = 2 * kPi * i / n;
            // A little irregularity so that the shape is not symmetric.
            const double k = 1.0 + 0.15 * std::sin(3 * t + rot) + 0.07 * std::cos(5 * t);
            const Eigen::Vector2d p(a * k * std::cos(t), b * k * std::sin(t));
            poly.push_back({cx + std::cos(rot) * p.x() - std::sin(rot) * p.y(),
                            cy + std::sin(rot) * p.x() + std::cos(rot) * p.y()});
        }
        world.push_back(poly);
    };
    ellipse(420, 130, 60, 35, 0.4);
    ellipse(-250, 380, 90, 40, 1.3);
    ellipse(-480, -200, 50, 50, 0.0);
    ellipse(150, -520, 120, 30, -0.6);
    ellipse(700, -300, 40, 25, 2.0);
    // Coast: a band to the north-west with a ragged face.
    std::vector<Eigen::Vector2d> coast;
    for (int i = 0; i <= 30; ++i) {
        const double t = -0.2 + 1.4 * i / 30.0;
        const double r = 820 + 40 * std::sin(7 * t) + 25 * std::cos(13 * t);
        coast.push_back({r * std::cos(t + 1.6), r * std::sin(t + 1.6)});
    }
    for (int i = 30; i >= 0; --i) {
        const double t = -0.2 + 1.4 * i / 30.0;
        coast.push_back({960 * std::cos(t + 1.6), 960 * std::sin(t + 1.6)});
    }
    world.push_back(coast);

    const double c = std::cos(-heading_rad), s = std::sin(-heading_rad);
    constexpr int kShift = 8;
    for (const auto& poly : world) {
        std::vector<cv::Point> pts;
        for (const auto& pw : poly) {
            const Eigen::Vector2d pb(c * pw.x() - s * pw.y(), s * pw.x() + c * pw.y());
            const Eigen::Vector2d px = meta.body_to_pixel(pb);
            pts.emplace_back(static_cast<int>(std::lround(px.x() * (1 << kShift))),
                             static_cast<int>(std::lround(px.y() * (1 << kShift))));
        }
        const cv::Point* p = pts.data();
        const int n = static_cast<int>(pts.size());
        cv::fillPoly(image, &p, &n, 1, cv::Scalar(220), cv::LINE_AA, kShift);
    }
    std::mt19937 rng(clutter_seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int i = 0; i < clutter_points; ++i) {
        const double r = 10 + 150 * unit(rng);
        const double a = 2 * kPi * unit(rng);
        const Eigen::Vector2d px = meta.body_to_pixel({r * std::cos(a), r * std::sin(a)});
        image.at<std::uint8_t>(static_cast<int>(px.y()), static_cast<int>(px.x())) =
            static_cast<std::uint8_t>(40 + 100 * unit(rng));
    }
    return image;
}

/// An Oxford polar scan: bins (spokes x samples) and the azimuth of its first row (counter-clockwise).
struct OxfordScan {
    cv::Mat bins;
    double first_azimuth_ccw_rad = 0.0;
};

OxfordScan load_oxford(const std::filesystem::path& png) {
    cv::Mat raw = cv::imread(png.string(), cv::IMREAD_GRAYSCALE);
    REQUIRE_MESSAGE(!raw.empty(), "cannot read " << png);
    REQUIRE(raw.cols > 11);
    OxfordScan scan;
    scan.bins = raw(cv::Rect(11, 0, raw.cols - 11, raw.rows)).clone();
    const std::uint8_t* row0 = raw.ptr<std::uint8_t>(0);
    const unsigned encoder = row0[8] | (static_cast<unsigned>(row0[9]) << 8);
    // Encoder azimuth runs clockwise from forward; ours is counter-clockwise.
    scan.first_azimuth_ccw_rad = -(encoder / 5600.0) * 2.0 * kPi;
    return scan;
}

std::filesystem::path first_oxford_scan() {
    const auto dir = lodestar::test::data_dir() / "oxford-radar-sample" / "radar";
    if (!std::filesystem::is_directory(dir)) return {};
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".png") files.push_back(e.path());
    if (files.empty()) return {};
    std::sort(files.begin(), files.end());
    return files.front();
}

double max_relative_difference(const Descriptor& a, const Descriptor& b) {
    double scale = 0.0, diff = 0.0;
    for (int i = 0; i < a.bins(); ++i) {
        scale = std::max(scale, std::abs(a.ray_sum[i]));
        diff = std::max(diff, std::abs(a.ray_sum[i] - b.ray_sum[i]));
    }
    return scale > 0 ? diff / scale : diff;
}

}  // namespace

TEST_CASE("sparse ray sums equal the dense bilinear polar resampling (Eq. 1)") {
    for (int size : {257, 1024}) {
        const RadarMeta meta = square_meta(size, 1024.0 / size * 2.0);
        const DescriptorConfig cfg = resolved_descriptor(meta);
        const DescriptorExtractor extractor(meta, cfg);
        cv::Mat image = render_scene(meta, 0.3, 7);
        // Returns right at the minimum range and the image border too.
        cv::circle(image, {size / 2, size / 2}, 5, cv::Scalar(90), 1);
        cv::rectangle(image, {0, 0}, {size - 1, size - 1}, cv::Scalar(50), 1);
        const Descriptor sparse = extractor.compute(image);
        const Descriptor dense = compute_descriptor_dense(image, meta, cfg);
        REQUIRE(sparse.bins() == 3600);
        CHECK(max_relative_difference(sparse, dense) < 1e-5);
        // Random dense image: every pixel.
        cv::Mat noise(size, size, CV_8UC1);
        cv::randu(noise, 0, 256);
        CHECK(max_relative_difference(extractor.compute(noise), compute_descriptor_dense(noise, meta, cfg)) < 1e-5);
    }
    // Non-default geometry: off-centre radar, explicit ranges, odd bin count.
    RadarMeta meta = square_meta(300, 1.5);
    meta.center_x_px = 120.25;
    meta.center_y_px = 171.5;
    DescriptorConfig cfg;
    cfg.azimuth_bins = 1001;
    cfg.min_range_m = 0.5;
    cfg.max_range_m = 170.0;
    cfg.range_step_m = 0.7;
    cv::Mat noise(300, 300, CV_8UC1);
    cv::randu(noise, 0, 256);
    const DescriptorExtractor extractor(meta, cfg);
    CHECK(max_relative_difference(extractor.compute(noise), compute_descriptor_dense(noise, meta, cfg)) < 1e-5);
}

TEST_CASE("lookup tables are the same, bit for bit, built serially, with chunks reversed and on concurrent threads") {
    // Off-centre radar and an odd size, so that no chunk boundary lines up with a symmetry of the geometry.
    RadarMeta meta = square_meta(301, 3.0);
    meta.center_x_px = 140.25;
    meta.center_y_px = 163.5;
    const DescriptorConfig cfg = resolved_descriptor(meta);
    cv::Mat noise(301, 301, CV_8UC1);
    cv::randu(noise, 0, 256);
    const DescriptorExtractor serial(meta, cfg);
    const Descriptor expected = serial.compute(noise);
    const PixelPolarTable polar_serial(meta);
    const PixelSectorMap sectors_serial(meta, 256);
    const std::size_t pixels = 301 * 301;
    int calls = 0;
    for (const ParallelFor& parallel : {test::reversed_chunks(&calls), test::thread_per_chunk(&calls)}) {
        calls = 0;
        const DescriptorExtractor extractor(meta, cfg, parallel);
        CHECK(calls == 5);  // intervals, zeroing, ray samples, trimming, copying
        CHECK(extractor.entries() == serial.entries());
        CHECK(extractor.compute(noise).ray_sum == expected.ray_sum);  // every pixel non-zero: every entry used
        const PixelPolarTable polar(meta, parallel);
        CHECK(std::memcmp(polar.data(), polar_serial.data(), 2 * pixels * sizeof(float)) == 0);
        const PixelSectorMap sectors(meta, 256, parallel);
        CHECK(std::memcmp(sectors.data(), sectors_serial.data(), pixels * sizeof(std::uint16_t)) == 0);
        CHECK(calls == 7);
    }
}

TEST_CASE("descriptor bins run counter-clockwise from the bow") {
    const RadarMeta meta = square_meta(201, 1.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    // One bright pixel 50 m to port (body +y): azimuth 90 degrees.
    cv::Mat image = cv::Mat::zeros(201, 201, CV_8UC1);
    const Eigen::Vector2d px = meta.body_to_pixel({0.0, 50.0});
    image.at<std::uint8_t>(static_cast<int>(px.y()), static_cast<int>(px.x())) = 255;
    const Descriptor d = extractor.compute(image);
    const auto peak = std::max_element(d.ray_sum.begin(), d.ray_sum.end()) - d.ray_sum.begin();
    CHECK(std::abs(peak * d.bin_width_rad() - kPi / 2) < 1.5 * kDeg);
}

TEST_CASE("invalid input is refused") {
    const RadarMeta meta = square_meta(64, 1.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    CHECK_THROWS_AS(extractor.compute(cv::Mat::zeros(65, 65, CV_8UC1)), std::invalid_argument);
    CHECK_THROWS_AS(extractor.compute(cv::Mat::zeros(64, 64, CV_16UC1)), std::invalid_argument);
    CHECK_THROWS_AS(DescriptorExtractor(meta, DescriptorConfig{}), std::invalid_argument);  // unresolved ranges
    const DescriptorCorrelator correlator(3600, cfg);
    Descriptor shorter;
    shorter.ray_sum.assign(100, 1.0);
    CHECK_THROWS_AS(correlator.spectrum(shorter), std::invalid_argument);
}

TEST_CASE("known descriptor shift: sign convention and sub-bin refinement") {
    // A smooth random periodic descriptor; curr(mu) = prev(mu + d) is a body turn of +d (counter-clockwise).
    const int n = 3600;
    std::mt19937 rng(3);
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> amp_c(12), amp_s(12);
    for (int k = 0; k < 12; ++k) {
        amp_c[k] = g(rng) / (1 + k);
        amp_s[k] = g(rng) / (1 + k);
    }
    auto eval = [&](double theta) {
        double v = 5.0;
        for (int k = 0; k < 12; ++k) v += amp_c[k] * std::cos((k + 1) * theta) + amp_s[k] * std::sin((k + 1) * theta);
        return v;
    };
    DescriptorConfig cfg;
    cfg.max_rotation_deg = 180;
    const DescriptorCorrelator correlator(n, cfg);
    for (double d_deg : {-179.37, -90.0, -12.34, -0.05, 0.0, 0.033, 3.0, 45.67, 120.01, 179.9}) {
        Descriptor prev, curr;
        prev.ray_sum.resize(n);
        curr.ray_sum.resize(n);
        for (int i = 0; i < n; ++i) {
            const double mu = 2 * kPi * i / n;
            prev.ray_sum[i] = eval(mu);
            curr.ray_sum[i] = eval(mu + d_deg * kDeg);
        }
        const RotationEstimate fft = correlator.correlate(correlator.spectrum(prev), correlator.spectrum(curr));
        CHECK(fft.valid);
        CHECK(std::abs(wrap_deg(fft.theta_rad / kDeg - d_deg)) < 0.01);
        const RotationEstimate direct = correlate_direct(prev, curr, cfg);
        CHECK(std::abs(direct.theta_rad - fft.theta_rad) < 1e-9);
    }
}

TEST_CASE("rotation of a synthetic harbour recovered over the full circle") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    const double heading0 = 0.37;
    const DescriptorSpectrum prev = correlator.spectrum(extractor.compute(render_scene(meta, heading0, 1)));
    double worst = 0.0;
    for (double d_deg = -179.0; d_deg <= 179.0; d_deg += 17.3 + 0.1 * std::abs(std::fmod(d_deg, 3.0))) {
        // Body turns counter-clockwise by d: positive theta expected.
        const cv::Mat curr_image = render_scene(meta, heading0 + d_deg * kDeg, 1000 + static_cast<unsigned>(d_deg + 200));
        const Descriptor curr = extractor.compute(curr_image);
        const RotationEstimate est = correlator.correlate(prev, correlator.spectrum(curr));
        CAPTURE(d_deg);
        CHECK(est.valid);
        CHECK(est.confidence > 2.0);
        const double err = std::abs(wrap_deg(est.theta_rad / kDeg - d_deg));
        worst = std::max(worst, err);
        CHECK(err < 0.05);
    }
    MESSAGE("synthetic harbour: worst rotation error " << worst << " deg");

    // Sign convention spelled out: a small counter-clockwise turn of the body gives a positive theta.
    const RotationEstimate ccw =
        correlator.correlate(prev, correlator.spectrum(extractor.compute(render_scene(meta, heading0 + 5 * kDeg, 9))));
    CHECK(ccw.theta_rad > 0.0);
    CHECK(std::abs(ccw.theta_rad / kDeg - 5.0) < 0.05);
}

TEST_CASE("rotation of a real Oxford scan recovered over the full circle") {
    const std::filesystem::path png = first_oxford_scan();
    if (png.empty()) {
        MESSAGE("skipped: Oxford radar sample not found at " << (lodestar::test::data_dir() / "oxford-radar-sample"));
        return;
    }
    const OxfordScan scan = load_oxford(png);
    PolarGeometry geometry;
    geometry.spokes = scan.bins.rows;
    geometry.samples = scan.bins.cols;
    geometry.range_step_m = 0.0438;
    geometry.first_sample_range_m = 0.0438 / 2;
    geometry.direction = -1;
    const int size = 1024;
    const double resolution = 0.25;
    geometry.azimuth_offset_rad = scan.first_azimuth_ccw_rad;
    const cv::Mat prev_image = ScanConverter(geometry, size, resolution).convert(scan.bins);
    const RadarMeta meta = ScanConverter(geometry, size, resolution).meta();
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    const Descriptor prev_d = extractor.compute(prev_image);
    const DescriptorSpectrum prev = correlator.spectrum(prev_d);
    double worst = 0.0;
    for (double world_deg : {-179.3, -151.7, -120.2, -87.91, -45.05, -13.37, -0.93, 0.0, 0.27, 7.77, 33.3, 64.9,
                             99.99, 133.7, 178.6}) {
        // The world appears rotated counter-clockwise by w in the rotated copy: the body turned by -w.
        PolarGeometry rotated = geometry;
        rotated.azimuth_offset_rad += world_deg * kDeg;
        const cv::Mat curr_image = ScanConverter(rotated, size, resolution).convert(scan.bins);
        const Descriptor curr_d = extractor.compute(curr_image);
        const RotationEstimate est = correlator.correlate(prev, correlator.spectrum(curr_d));
        CAPTURE(world_deg);
        CHECK(est.valid);
        const double err = std::abs(wrap_deg(est.theta_rad / kDeg + world_deg));
        worst = std::max(worst, err);
        CHECK(err < 0.05);
        if (world_deg == -45.05) {
            const RotationEstimate direct = correlate_direct(prev_d, curr_d, cfg);
            CHECK(std::abs(direct.theta_rad - est.theta_rad) < 1e-9);
            CHECK(std::abs(direct.confidence - est.confidence) < 1e-6 * est.confidence);
        }
    }
    MESSAGE("Oxford " << png.filename() << ": worst rotation error " << worst << " deg");
}

TEST_CASE("FFT correlation agrees with the direct O(n^2) correlation") {
    const RadarMeta meta = square_meta(512, 4.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    for (double d : {-2.5, 0.4, 31.0}) {
        const Descriptor a = extractor.compute(render_scene(meta, 0.1, 5));
        const Descriptor b = extractor.compute(render_scene(meta, 0.1 + d * kDeg, 6));
        const RotationEstimate fft = correlator.correlate(correlator.spectrum(a), correlator.spectrum(b));
        const RotationEstimate direct = correlate_direct(a, b, cfg);
        CHECK(std::abs(fft.theta_rad - direct.theta_rad) < 1e-9);
        CHECK(std::abs(fft.confidence - direct.confidence) < 1e-6 * std::max(1.0, direct.confidence));
        CHECK(fft.valid == direct.valid);
    }
}

TEST_CASE("featureless or ambiguous images give low confidence") {
    const RadarMeta meta = square_meta(512, 4.0);
    const DescriptorConfig cfg = resolved_descriptor(meta, 45.0);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    const cv::Mat empty = cv::Mat::zeros(512, 512, CV_8UC1);
    const RotationEstimate e = correlator.correlate(correlator.spectrum(extractor.compute(empty)),
                                                    correlator.spectrum(extractor.compute(empty)));
    CHECK_FALSE(e.valid);
    CHECK(e.confidence == 0.0);
    CHECK_FALSE(correlate_direct(extractor.compute(empty), extractor.compute(empty), cfg).valid);

    // Independent uniform noise in both frames (a featureless sea): no trustworthy peak.
    double worst = 0.0;
    for (unsigned seed = 0; seed < 6; ++seed) {
        cv::Mat a(512, 512, CV_8UC1), b(512, 512, CV_8UC1);
        cv::theRNG().state = 1000 + seed;
        cv::randu(a, 0, 256);
        cv::randu(b, 0, 256);
        const RotationEstimate n = correlator.correlate(correlator.spectrum(extractor.compute(a)),
                                                        correlator.spectrum(extractor.compute(b)));
        worst = std::max(worst, n.confidence);
        CHECK_FALSE(n.valid);
    }
    MESSAGE("uniform noise: highest confidence " << worst << " (threshold " << cfg.min_confidence << ")");

    // Two identical islands opposite each other: 0 and 180 degrees are equally likely.
    cv::Mat twin = cv::Mat::zeros(512, 512, CV_8UC1);
    cv::circle(twin, {356, 200}, 20, cv::Scalar(200), cv::FILLED);
    cv::circle(twin, {511 - 356, 511 - 200}, 20, cv::Scalar(200), cv::FILLED);
    const DescriptorSpectrum s = correlator.spectrum(extractor.compute(twin));
    const RotationEstimate t = correlator.correlate(s, s);
    CHECK(t.confidence < 1.1);
    CHECK_FALSE(t.valid);

    // A good scene is confident; the rotation limit is applied.
    const DescriptorSpectrum a = correlator.spectrum(extractor.compute(render_scene(meta, 0.0, 1)));
    const DescriptorSpectrum b = correlator.spectrum(extractor.compute(render_scene(meta, 60 * kDeg, 2)));
    const RotationEstimate big = correlator.correlate(a, b);
    CHECK(big.confidence > cfg.min_confidence);
    CHECK(std::abs(big.theta_rad / kDeg - 60.0) < 0.1);
    CHECK_FALSE(big.valid);  // |theta| > max_rotation_deg = 45
}

TEST_CASE("descriptor and correlator are safe to share between threads") {
    const RadarMeta meta = square_meta(512, 4.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    std::vector<cv::Mat> images;
    for (int i = 0; i < 8; ++i) images.push_back(render_scene(meta, 0.05 * i, 20 + i));
    auto run = [&](int first, int stride, std::vector<RotationEstimate>& out) {
        for (int i = first; i + 1 < static_cast<int>(images.size()); i += stride) {
            // Correlators made concurrently too (plan creation is guarded).
            const DescriptorCorrelator local(cfg.azimuth_bins, cfg);
            out[i] = local.correlate(correlator.spectrum(extractor.compute(images[i])),
                                     local.spectrum(extractor.compute(images[i + 1])));
        }
    };
    std::vector<RotationEstimate> serial(images.size()), parallel(images.size());
    run(0, 1, serial);
    std::thread t1([&] { run(0, 2, parallel); });
    std::thread t2([&] { run(1, 2, parallel); });
    t1.join();
    t2.join();
    for (std::size_t i = 0; i + 1 < images.size(); ++i) {
        CHECK(serial[i].theta_rad == parallel[i].theta_rad);
        CHECK(serial[i].confidence == parallel[i].confidence);
        CHECK(std::abs(serial[i].theta_rad / kDeg - 0.05 / kDeg) < 0.1);
    }
}

TEST_CASE("timing: descriptor, spectrum and correlation on a 1024 px image") {
    const RadarMeta meta = square_meta(1024, 2.0);
    const DescriptorConfig cfg = resolved_descriptor(meta);
    // Thread CPU time: the figures do not include time the thread waited for a core on a shared machine.
    struct clock {
        static double now() {
            timespec ts{};
            clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
            return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
        }
    };
    auto t0 = clock::now();
    const DescriptorExtractor extractor(meta, cfg);
    const double build_ms = (clock::now() - t0);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    const cv::Mat a = render_scene(meta, 0.0, 1, 3000);
    const cv::Mat b = render_scene(meta, 0.01, 2, 3000);
    const double fill = cv::countNonZero(a) / static_cast<double>(a.total());
    const int reps = 200;
    Descriptor da, db;
    t0 = clock::now();
    for (int i = 0; i < reps; ++i) extractor.compute(i % 2 ? a : b, i % 2 ? da : db);
    const double descriptor_ms = (clock::now() - t0) / reps;
    DescriptorSpectrum sa, sb;
    t0 = clock::now();
    for (int i = 0; i < reps; ++i) (i % 2 ? sa : sb) = correlator.spectrum(i % 2 ? da : db);
    const double spectrum_ms = (clock::now() - t0) / reps;
    RotationEstimate est;
    t0 = clock::now();
    for (int i = 0; i < reps; ++i) est = correlator.correlate(sa, sb);
    const double correlate_ms = (clock::now() - t0) / reps;
    t0 = clock::now();
    const RotationEstimate direct = correlate_direct(da, db, cfg);
    const double direct_ms = (clock::now() - t0);
    t0 = clock::now();
    const Descriptor dense = compute_descriptor_dense(a, meta, cfg);
    const double dense_ms = (clock::now() - t0);
    CHECK(std::abs(est.theta_rad - direct.theta_rad) < 1e-9);
    CHECK(dense.bins() == da.bins());
    MESSAGE("1024 px, " << 100.0 * fill << " % returns, " << cfg.azimuth_bins << " bins: table build " << build_ms
                        << " ms (" << extractor.entries() << " entries, " << extractor.memory_bytes() / 1048576.0
                        << " MiB); descriptor " << descriptor_ms << " ms (dense reference " << dense_ms
                        << " ms); spectrum " << spectrum_ms << " ms; correlate " << correlate_ms
                        << " ms (direct O(n^2) " << direct_ms << " ms)");
}

TEST_CASE("masked correlation recovers a rotation from a partial sector (overlapping publication)") {
    // The previous image is a full revolution at heading h0; the current one repeats the previous image in 60 %
    // of the azimuths (stale) and shows the body turned by d in the other 40 % (the refreshed sector).
    const RadarMeta meta = square_meta(1024, 2.0);
    const DescriptorConfig cfg = resolved_descriptor(meta, 45.0);
    const DescriptorExtractor extractor(meta, cfg);
    const DescriptorCorrelator correlator(cfg.azimuth_bins, cfg);
    const int n = cfg.azimuth_bins;
    const double heading0 = 0.37;
    const cv::Mat prev_image = render_scene(meta, heading0, 1, 0);
    const Descriptor prev = extractor.compute(prev_image);
    const DescriptorSpectrum prev_spec = correlator.spectrum(prev);
    const int sectors = 256;
    double plain_error = 0.0, masked_error = 0.0;
    for (double d_deg : {-9.3, -4.0, 2.5, 7.7}) {
        // Refreshed sectors that hold islands or coast (the south-east quarter of the scene is open sea).
        for (int start : {0, 20, 40}) {
            StaleSectors stale;
            stale.stale.assign(sectors, 1);
            for (int s = 0; s < sectors * 2 / 5; ++s) stale.stale[(start + s) % sectors] = 0;
            const Descriptor turned = extractor.compute(render_scene(meta, heading0 + d_deg * kDeg, 77, 0));
            // The current descriptor: stale bins copied from the previous one (pixel-identical sectors).
            const std::vector<std::uint8_t> mask = refreshed_bins(n, stale);
            Descriptor curr = prev;
            int refreshed = 0;
            for (int t = 0; t < n; ++t)
                if (mask[t]) {
                    curr.ray_sum[t] = turned.ray_sum[t];
                    ++refreshed;
                }
            CAPTURE(d_deg);
            CAPTURE(start);
            CHECK(std::abs(refreshed - n * 2 / 5) <= n / sectors + 1);
            // The plain correlation is pulled toward 0 by the stale 60 %.
            const RotationEstimate plain = correlator.correlate(prev_spec, correlator.spectrum(curr));
            plain_error += std::abs(plain.theta_rad / kDeg - d_deg);
            const RotationEstimate masked = correlator.correlate(prev_spec, correlator.masked_spectrum(curr, mask));
            CHECK(masked.valid);
            const double error = std::abs(masked.theta_rad / kDeg - d_deg);
            masked_error += error;
            CHECK(error < 0.1);
        }
    }
    MESSAGE("partial sector: summed error plain " << plain_error << " deg, masked " << masked_error << " deg");
    CHECK(masked_error * 10.0 < plain_error);
}

TEST_CASE("masked spectrum: all-ones mask equals the plain spectrum, too few bins give nothing") {
    const int n = 360;
    Descriptor d;
    d.ray_sum.resize(n);
    for (int i = 0; i < n; ++i) d.ray_sum[i] = 3.0 + std::sin(3.0 * i * 2 * kPi / n) + 0.2 * std::cos(7.0 * i * 2 * kPi / n);
    DescriptorConfig cfg;
    const DescriptorCorrelator correlator(n, cfg);
    const DescriptorSpectrum plain = correlator.spectrum(d);
    const DescriptorSpectrum all = correlator.masked_spectrum(d, std::vector<std::uint8_t>(n, 1));
    REQUIRE(plain.values.size() == all.values.size());
    for (std::size_t k = 0; k < plain.values.size(); ++k) CHECK(std::abs(plain.values[k] - all.values[k]) < 1e-9);
    CHECK(all.energy == doctest::Approx(plain.energy));
    std::vector<std::uint8_t> two(n, 0);
    two[5] = two[6] = 1;
    CHECK(correlator.masked_spectrum(d, two).energy == 0.0);
    CHECK_THROWS_AS(correlator.masked_spectrum(d, std::vector<std::uint8_t>(n - 1, 1)), std::invalid_argument);
    CHECK_THROWS_AS(refreshed_bins(0, StaleSectors{}), std::invalid_argument);
    CHECK(refreshed_bins(16, StaleSectors{}) == std::vector<std::uint8_t>(16, 1));
}

TEST_CASE("rotation over the acquisition span is scaled to the frame interval with the scan-skew correction") {
    // Bin times: the previous image's bins acquired one revolution (2.5 s) before the current ones.
    const int n = 64;
    AzimuthTimes prev_times, curr_times;
    prev_times.time_s.resize(128);
    curr_times.time_s.resize(128);
    for (int i = 0; i < 128; ++i) {
        curr_times.time_s[i] = 100.0 + 0.01 * i;
        prev_times.time_s[i] = curr_times.time_s[i] - 2.5;
    }
    prev_times.time_s[3] = std::numeric_limits<double>::quiet_NaN();  // a missing spoke is ignored
    const std::vector<double> pb = descriptor_bin_times(n, prev_times);
    const std::vector<double> cb = descriptor_bin_times(n, curr_times);
    REQUIRE(pb.size() == static_cast<std::size_t>(n));
    CHECK(cb[1] == doctest::Approx(100.02));
    CHECK(descriptor_bin_times(n, AzimuthTimes{}).empty());
    std::vector<std::uint8_t> mask(n, 0);
    for (int t = 0; t < n / 2; ++t) mask[t] = 1;
    CHECK(mean_acquisition_span(pb, cb, mask) == doctest::Approx(2.5));
    CHECK(std::isnan(mean_acquisition_span(pb, cb, std::vector<std::uint8_t>(n, 0))));
    CHECK(std::isnan(mean_acquisition_span({}, cb, {})));

    // A hull turning at omega while the antenna sweeps clockwise at Omega = 2 pi / T: the images of the same
    // azimuth slots one revolution apart are rotated by omega * T / (1 - omega / Omega) (src/sim/README.md).
    const double T = 2.5;
    for (double omega_deg : {-5.75, -2.0, 0.0, 3.0, 5.75}) {
        const double omega = omega_deg * kDeg;
        const double Omega = 2 * kPi / T;
        const double image_rotation = omega * T / (1.0 - omega / Omega);
        const double dt = 1.0;
        CAPTURE(omega_deg);
        CHECK(yaw_change_over_interval(image_rotation, T, dt, T) == doctest::Approx(omega * dt).epsilon(1e-9));
        // Without the rotation period, only the span is scaled (the skew bias remains).
        CHECK(yaw_change_over_interval(image_rotation, T, dt, 0.0) == doctest::Approx(image_rotation * dt / T));
    }
    // Unknown span or interval: unchanged.
    CHECK(yaw_change_over_interval(0.1, std::numeric_limits<double>::quiet_NaN(), 1.0, 2.5) == 0.1);
    CHECK(yaw_change_over_interval(0.1, 2.5, 0.0, 2.5) == 0.1);
}
