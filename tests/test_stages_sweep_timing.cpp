// Sweep timing of images without spoke times: derived times, the antenna azimuth from the refreshed arc, the
// rotation period from the frame interval.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "stages/motion_compensation.hpp"
#include "stages/sweep_timing.hpp"

using namespace lodestar;

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// A partial image's sectors: an arc [first, first + length) counter-clockwise was swept (changed), the rest is
/// stale, and every `blind`-th sector has too few returns to judge (neither).
StaleSectors arc_sectors(int n, int first, int length, int blind = 0) {
    StaleSectors s;
    s.stale.assign(n, 1);
    s.changed.assign(n, 0);
    for (int j = 0; j < length; ++j) {
        const int i = (first + j) % n;
        s.stale[i] = 0;
        s.changed[i] = 1;
    }
    if (blind > 0)
        for (int i = 0; i < n; i += blind) s.stale[i] = s.changed[i] = 0;
    return s;
}

double angle_error(double a, double b) { return std::abs(std::remainder(a - b, kTwoPi)); }

}  // namespace

TEST_CASE("derived times: the antenna's azimuth is swept at the stamp, a revolution behind it one period before") {
    const double stamp = 100.0, period = 2.5;
    const double antenna = 1.0;  // rad, counter-clockwise from the bow
    const AzimuthTimes t = derive_azimuth_times(3600, stamp, period, antenna);
    CHECK(t.derived);
    REQUIRE(t.size() == 3600);
    // Just counter-clockwise of the antenna: swept a moment ago; just clockwise: almost a revolution ago.
    CHECK(t.at(antenna + 0.01) == doctest::Approx(stamp - period * 0.01 / kTwoPi).epsilon(1e-3));
    CHECK(t.at(antenna - 0.01) == doctest::Approx(stamp - period * (1.0 - 0.01 / kTwoPi)).epsilon(1e-3));
    // Clockwise sweep: a quarter turn counter-clockwise of the antenna was swept a quarter period ago.
    CHECK(t.at(antenna + kTwoPi / 4) == doctest::Approx(stamp - period / 4).epsilon(1e-3));
    for (double v : t.time_s) {
        CHECK(v <= stamp);
        CHECK(v > stamp - period);
    }
    // With the antenna at the bow, the derived times equal the fall-back of acquisition_time.
    RadarMeta meta;
    meta.rotation_period_s = period;
    const AzimuthTimes at_bow = derive_azimuth_times(2048, stamp, period, 0.0);
    for (double a : {0.3, 1.7, 3.2, 6.0})
        CHECK(std::abs(at_bow.at(a) - *acquisition_time(a, AzimuthTimes{}, meta, stamp)) <= period / 2048);  // a bin
    CHECK_THROWS_AS(derive_azimuth_times(0, stamp, period, 0.0), std::invalid_argument);
    CHECK_THROWS_AS(derive_azimuth_times(16, stamp, 0.0, 0.0), std::invalid_argument);
}

TEST_CASE("antenna azimuth from the refreshed arc of a partial image") {
    const int n = 256;
    for (int first : {0, 17, 200, 250}) {
        for (int length : {40, 102, 180}) {
            const StaleSectors s = arc_sectors(n, first, length);
            const auto a = antenna_azimuth_from_refresh(s, static_cast<double>(length) / n);
            REQUIRE(a);
            // The clockwise end of the arc: its lower counter-clockwise edge.
            CHECK(angle_error(*a, kTwoPi * first / n) < kTwoPi / n);
        }
    }
    // Sectors without evidence inside the arc and outside it do not move the estimate by more than a sector.
    const StaleSectors blind = arc_sectors(n, 60, 102, 7);
    const auto a = antenna_azimuth_from_refresh(blind, 102.0 / n);
    REQUIRE(a);
    CHECK(angle_error(*a, kTwoPi * 60 / n) <= 1.5 * kTwoPi / n);
    // A longer fraction than the arc shows (sectors of empty sea next to it): the error is at most half the slack.
    const auto wide = antenna_azimuth_from_refresh(arc_sectors(n, 60, 102), 80.0 / n);
    REQUIRE(wide);
    CHECK(angle_error(*wide, kTwoPi * 60 / n) <= kTwoPi * 12 / n);
    // No evidence: nothing to say.
    StaleSectors none;
    none.stale.assign(n, 0);
    none.changed.assign(n, 0);
    CHECK_FALSE(antenna_azimuth_from_refresh(none, 0.4));
    CHECK_FALSE(antenna_azimuth_from_refresh(arc_sectors(n, 0, 100), 1.0));
    StaleSectors from_times = arc_sectors(n, 0, 100);
    from_times.changed.clear();  // stale_from_times gives no pixel evidence
    CHECK_FALSE(antenna_azimuth_from_refresh(from_times, 0.4));
}

TEST_CASE("refreshed fraction from the sectors that carry evidence; rotation period from the interval") {
    const StaleSectors s = arc_sectors(200, 10, 80, 5);  // 40 blind sectors, 16 of them inside the arc
    const auto f = refreshed_fraction_from_evidence(s);
    REQUIRE(f);
    CHECK(*f == doctest::Approx(64.0 / 160.0));
    StaleSectors empty;
    empty.stale.assign(8, 0);
    empty.changed.assign(8, 0);
    CHECK_FALSE(refreshed_fraction_from_evidence(empty));
    // Published every second, 40 % of the circle refreshed: a 2.5 s revolution.
    CHECK(*rotation_period_from_interval(1.0, 0.4) == doctest::Approx(2.5));
    CHECK(*rotation_period_from_interval(2.5, 1.0) == doctest::Approx(2.5));
    CHECK_FALSE(rotation_period_from_interval(0.0, 0.4));
    CHECK_FALSE(rotation_period_from_interval(1.0, 0.0));
}

TEST_CASE("rotation period over a voyage: the median of the recent intervals' estimates") {
    RotationPeriodEstimator estimator(5);
    CHECK_FALSE(estimator.period_s());
    estimator.add(1.0, 0.0);  // no estimate from this interval
    CHECK_FALSE(estimator.period_s());
    for (double f : {0.4, 0.41, 0.39, 0.1, 0.4}) estimator.add(1.0, f);  // one outlier (10 s)
    REQUIRE(estimator.period_s());
    CHECK(*estimator.period_s() == doctest::Approx(2.5));
    // Only the last five count: a radar that changed its rotation rate is followed.
    for (int i = 0; i < 5; ++i) estimator.add(2.0, 1.0);
    CHECK(*estimator.period_s() == doctest::Approx(2.0));
}
