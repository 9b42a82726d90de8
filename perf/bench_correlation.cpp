// The LodeStar circular correlation (Eq. 2) by FFT (DescriptorCorrelator) against the direct O(n^2) loop
// (correlate_direct), both on the same pair of descriptors.
//
//   bench_correlation [--bins N] [--json FILE]
//
// The descriptors are synthetic ray sums of N bins (default 3600): a sum of coastline-like bumps, the second a
// circular shift of the first by a known rotation plus noise. Times are per correlation in thread CPU time,
// best of several batches; the FFT figure is spectrum(curr) + correlate(prev, curr), i.e. what the pipeline
// spends per frame (the previous spectrum is reused), and separately correlate() alone. Both must find the same
// rotation; the program exits non-zero when they disagree.
#include <fmt/format.h>
#include <time.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "model/pose.hpp"
#include "stages/descriptor.hpp"

namespace {

double thread_cpu_s() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Best per-call time of `body` over batches of `calls` calls.
template <typename Body>
double best_seconds_per_call(int calls, int batches, Body&& body) {
    double best = 1e30;
    for (int b = 0; b < batches; ++b) {
        const double t0 = thread_cpu_s();
        for (int i = 0; i < calls; ++i) body();
        best = std::min(best, (thread_cpu_s() - t0) / calls);
    }
    return best;
}

}  // namespace

int main(int argc, char** argv) {
    using namespace lodestar;
    int bins = 3600;
    std::string json_path;
    for (int i = 1; i + 1 < argc; i += 2) {
        const std::string key = argv[i];
        if (key == "--bins") bins = std::max(16, std::atoi(argv[i + 1]));
        else if (key == "--json") json_path = argv[i + 1];
    }
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, 20.0);
    Descriptor prev, curr;
    prev.ray_sum.assign(static_cast<std::size_t>(bins), 0.0);
    for (int bump = 0; bump < 40; ++bump) {
        const double centre = uniform(rng) * bins, width = 2.0 + 30.0 * uniform(rng);
        const double height = 500.0 + 3000.0 * uniform(rng);
        for (int t = 0; t < bins; ++t) {
            double d = std::abs(t - centre);
            d = std::min(d, bins - d);
            prev.ray_sum[static_cast<std::size_t>(t)] += height * std::exp(-0.5 * d * d / (width * width));
        }
    }
    const int shift_bins = bins / 100;  // a 3.6 deg turn at 3600 bins
    curr.ray_sum.resize(prev.ray_sum.size());
    for (int t = 0; t < bins; ++t)
        curr.ray_sum[static_cast<std::size_t>(t)] =
            prev.ray_sum[static_cast<std::size_t>((t + shift_bins) % bins)] + noise(rng);

    DescriptorConfig config;
    const DescriptorCorrelator correlator(bins, config);
    const DescriptorSpectrum prev_spectrum = correlator.spectrum(prev);
    RotationEstimate fft{}, direct{};
    const double fft_s =
        best_seconds_per_call(200, 5, [&] { fft = correlator.correlate(prev_spectrum, correlator.spectrum(curr)); });
    const DescriptorSpectrum curr_spectrum = correlator.spectrum(curr);
    const double correlate_s =
        best_seconds_per_call(200, 5, [&] { fft = correlator.correlate(prev_spectrum, curr_spectrum); });
    const double direct_s = best_seconds_per_call(3, 3, [&] { direct = correlate_direct(prev, curr, config); });
    const double expected = 2.0 * M_PI * shift_bins / bins;
    fmt::print("correlation of {} bins (true rotation {:.3f} deg):\n", bins, rad_to_deg(expected));
    fmt::print("  FFT spectrum + correlate  {:10.4f} ms  theta {:.4f} deg, confidence {:.1f}\n", 1e3 * fft_s,
               rad_to_deg(fft.theta_rad), fft.confidence);
    fmt::print("  FFT correlate only        {:10.4f} ms\n", 1e3 * correlate_s);
    fmt::print("  direct O(n^2)             {:10.4f} ms  theta {:.4f} deg, confidence {:.1f}\n", 1e3 * direct_s,
               rad_to_deg(direct.theta_rad), direct.confidence);
    fmt::print("  speed-up direct / (spectrum + correlate) {:.0f}x, direct / correlate {:.0f}x\n", direct_s / fft_s,
               direct_s / correlate_s);
    const bool agree = std::abs(wrap_angle(fft.theta_rad - direct.theta_rad)) < 1e-6 &&
                       std::abs(wrap_angle(fft.theta_rad - expected)) < deg_to_rad(0.2);
    if (!json_path.empty()) {
        nlohmann::json out = {{"bins", bins},
                              {"fft_spectrum_plus_correlate_ms", 1e3 * fft_s},
                              {"fft_correlate_ms", 1e3 * correlate_s},
                              {"direct_ms", 1e3 * direct_s},
                              {"speedup", direct_s / fft_s},
                              {"agree", agree}};
        std::ofstream(json_path) << out.dump(1) << "\n";
    }
    if (!agree) {
        fmt::print(stderr, "bench_correlation: FFT and direct correlations disagree\n");
        return 1;
    }
    return 0;
}
