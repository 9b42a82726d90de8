// The LodeStar rotation as the odometry takes it (Eq. 2 scaled to the frame interval): full revolutions, partial
// images with measured or derived bin times, and partial images without any.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "stages/lodestar_rotation.hpp"
#include "stages/sweep_timing.hpp"

using namespace lodestar;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

/// A periodic descriptor with detail at every scale (60 harmonics), so that a 40 % sector still has a sharp peak; `shifted(d)` is the same scene with the body turned by d (counter-clockwise).
struct Scene {
    std::vector<double> c, s;
    explicit Scene(unsigned seed) : c(60), s(60) {
        std::mt19937 rng(seed);
        std::normal_distribution<double> g(0.0, 1.0);
        for (int k = 0; k < 60; ++k) {
            c[k] = g(rng) / (1 + 0.1 * k);
            s[k] = g(rng) / (1 + 0.1 * k);
        }
    }
    Descriptor shifted(int n, double d_rad) const {
        Descriptor out;
        out.ray_sum.resize(n);
        for (int i = 0; i < n; ++i) {
            const double mu = 2 * kPi * i / n + d_rad;
            double v = 5.0;
            for (int k = 0; k < 60; ++k) v += c[k] * std::cos((k + 1) * mu) + s[k] * std::sin((k + 1) * mu);
            out.ray_sum[i] = v;
        }
        return out;
    }
};

}  // namespace

TEST_CASE("full revolutions: the image rotation becomes the yaw change with the scan-skew correction") {
    const int n = 3600;
    DescriptorConfig cfg;
    const DescriptorCorrelator correlator(n, cfg);
    const Scene scene(5);
    const double T = 2.5;  // one image per revolution
    for (double omega_deg : {-5.5, -1.0, 0.0, 2.0, 5.5}) {
        const double omega = omega_deg * kDeg;
        const double image_rotation = omega * T / (1.0 - omega * T / (2 * kPi));  // src/sim/README.md
        DescriptorSpectrum prev = correlator.spectrum(scene.shifted(n, 0.0));
        DescriptorSpectrum curr = correlator.spectrum(scene.shifted(n, image_rotation));
        prev.stamp_s = 10.0;
        curr.stamp_s = 10.0 + T;
        CAPTURE(omega_deg);
        const LodestarRotation r = lodestar_rotation(correlator, prev, curr, T, cfg);
        REQUIRE(r.estimate.valid);
        REQUIRE(r.theta_L_rad);
        CHECK(*r.theta_L_rad == doctest::Approx(omega * T).epsilon(1e-3));
        CHECK_FALSE(r.span_s);
        // The same with derived bin times (no spoke times): the span is one frame, the result the same.
        prev.bin_times_s = descriptor_bin_times(n, derive_azimuth_times(2048, prev.stamp_s, T, 0.0));
        curr.bin_times_s = descriptor_bin_times(n, derive_azimuth_times(2048, curr.stamp_s, T, 0.0));
        const LodestarRotation d = lodestar_rotation(correlator, prev, curr, T, cfg);
        REQUIRE(d.theta_L_rad);
        CHECK(*d.theta_L_rad == doctest::Approx(*r.theta_L_rad).epsilon(1e-6));
        // The mean acquisition times of a full sweep ending at the stamp: half a revolution before it.
        CHECK_FALSE(r.mean_times_s);
        CHECK_FALSE(d.span_s);
        REQUIRE(d.mean_times_s);
        CHECK(d.mean_times_s->first == doctest::Approx(prev.stamp_s - 0.5 * T).epsilon(1e-3));
        CHECK(d.mean_times_s->second == doctest::Approx(curr.stamp_s - 0.5 * T).epsilon(1e-3));
    }
}

TEST_CASE("partial image: the rotation over one revolution is scaled to the publication interval") {
    const int n = 3600;
    DescriptorConfig cfg;
    const DescriptorCorrelator correlator(n, cfg);
    const Scene scene(9);
    const double T = 2.5, dt = 1.0;  // published every second, 40 % of the circle refreshed
    const double omega = 3.0 * kDeg;
    // The refreshed azimuths were last seen one revolution before: the image rotation is over T, with skew.
    const double image_rotation = omega * T / (1.0 - omega * T / (2 * kPi));
    const double stamp = 50.0, antenna = 2.0;
    StaleSectors stale;
    stale.stale.assign(256, 1);
    for (int j = 0; j < 102; ++j) stale.stale[(static_cast<int>(std::lround(antenna / (2 * kPi) * 256)) + j) % 256] = 0;
    const std::vector<std::uint8_t> mask = refreshed_bins(n, stale);
    DescriptorSpectrum prev = correlator.spectrum(scene.shifted(n, 0.0));
    DescriptorSpectrum curr = correlator.masked_spectrum(scene.shifted(n, image_rotation), mask);
    prev.stamp_s = stamp - dt;
    curr.stamp_s = stamp;

    SUBCASE("without bin times: the span is the rotation period") {
        const LodestarRotation r = lodestar_rotation(correlator, prev, curr, T, cfg);
        CAPTURE(r.estimate.confidence);
        CAPTURE(r.estimate.theta_rad);
        REQUIRE(r.theta_L_rad);
        CHECK(*r.theta_L_rad == doctest::Approx(omega * dt).epsilon(2e-3));
        CHECK_FALSE(r.span_s);
    }
    SUBCASE("with derived bin times: the rotation over the span, anchored one revolution apart") {
        const double prev_antenna = antenna + 2 * kPi * dt / T;  // the antenna turns clockwise
        prev.bin_times_s = descriptor_bin_times(n, derive_azimuth_times(2048, prev.stamp_s, T, prev_antenna));
        curr.bin_times_s = descriptor_bin_times(n, derive_azimuth_times(2048, curr.stamp_s, T, antenna));
        const LodestarRotation r = lodestar_rotation(correlator, prev, curr, T, cfg);
        REQUIRE(r.theta_L_rad);
        REQUIRE(r.span_s);
        CHECK(r.span_s->second - r.span_s->first == doctest::Approx(T).epsilon(1e-2));
        CHECK(r.span_s->second <= stamp);
        CHECK(r.span_s->second >= stamp - dt);
        CHECK(*r.theta_L_rad == doctest::Approx(omega * T).epsilon(1e-2));
        CHECK(r.estimate.theta_rad == doctest::Approx(omega * dt).epsilon(1e-2));
    }
}

TEST_CASE("an untrusted correlation gives no rotation prior") {
    const int n = 3600;
    DescriptorConfig cfg;
    const DescriptorCorrelator correlator(n, cfg);
    Descriptor flat;
    flat.ray_sum.assign(n, 1.0);
    DescriptorSpectrum prev = correlator.spectrum(flat), curr = correlator.spectrum(flat);
    prev.stamp_s = 0.0;
    curr.stamp_s = 2.5;
    const LodestarRotation r = lodestar_rotation(correlator, prev, curr, 2.5, cfg);
    CHECK_FALSE(r.estimate.valid);
    CHECK_FALSE(r.theta_L_rad);
    // A rotation beyond max_rotation_deg is refused too.
    const Scene scene(2);
    DescriptorConfig strict = cfg;
    strict.max_rotation_deg = 5.0;
    DescriptorSpectrum a = correlator.spectrum(scene.shifted(n, 0.0));
    DescriptorSpectrum b = correlator.spectrum(scene.shifted(n, 20.0 * kDeg));
    a.stamp_s = 0.0;
    b.stamp_s = 2.5;
    CHECK_FALSE(lodestar_rotation(correlator, a, b, 0.0, strict).theta_L_rad);
    CHECK(lodestar_rotation(correlator, a, b, 0.0, cfg).theta_L_rad);
}
