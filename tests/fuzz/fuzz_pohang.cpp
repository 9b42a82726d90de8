// libFuzzer target: the Pohang Canal Dataset's text files (io/formats/pohang.hpp). The first byte chooses the file:
//   0 radar/timestamp.txt (parse_pohang_timestamp_line, line by line as PohangSource::next reads it),
//   1 radar/timestamp_deg.txt (parse_sweep_sectors, then azimuth_times_from_sectors),
//   2 navigation/baseline.txt (UTM zone 52), 3 the same as local metres (zone 0, east first),
//   4 navigation/gps.txt (degrees), 5 gps.txt as NMEA ddmm.mmmm, 6 navigation/ahrs.txt (and combine_gps_ahrs).
// Results must be finite, stamps increasing, times inside their sectors' stamps.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_support.hpp"
#include "io/formats/pohang.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace lodestar;
    using fuzz::check_trajectory;
    if (size < 1) return 0;
    const int file = data[0] % 7;
    const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    io::PohangOptions options;
    std::optional<io::LocalTangentFrame> frame;
    try {
        switch (file) {
            case 0: {
                std::optional<double> previous;
                std::size_t pos = 0;
                int line = 0;
                while (pos <= text.size()) {
                    std::size_t end = text.find('\n', pos);
                    if (end == std::string::npos) end = text.size();
                    if (auto l = io::parse_pohang_timestamp_line(std::string_view(text).substr(pos, end - pos),
                                                                 "timestamp.txt:" + std::to_string(++line), previous)) {
                        LODESTAR_FUZZ_CHECK(std::isfinite(l->stamp_s));
                        LODESTAR_FUZZ_CHECK(!previous || l->stamp_s > *previous);
                        LODESTAR_FUZZ_CHECK(l->number_text.find_first_not_of("0123456789") == std::string::npos);
                        previous = l->stamp_s;
                    }
                    pos = end + 1;
                }
                break;
            }
            case 1: {
                const auto sectors = io::parse_sweep_sectors(text, "timestamp_deg.txt");
                double lo = INFINITY, hi = -INFINITY;
                for (std::size_t i = 0; i < sectors.size(); ++i) {
                    LODESTAR_FUZZ_CHECK(std::isfinite(sectors[i].stamp_s));
                    if (i > 0) LODESTAR_FUZZ_CHECK(sectors[i].stamp_s >= sectors[i - 1].stamp_s);
                    lo = std::min(lo, sectors[i].stamp_s);
                    hi = std::max(hi, sectors[i].stamp_s);
                }
                const AzimuthTimes t = io::azimuth_times_from_sectors(sectors, 64, 90.0);
                LODESTAR_FUZZ_CHECK(t.size() == 64);
                for (double v : t.time_s) LODESTAR_FUZZ_CHECK(std::isnan(v) || (v >= lo && v <= hi));
                break;
            }
            case 2:
            case 3:
                if (file == 3) options.baseline_utm_zone = 0, options.baseline_north_first = false;
                check_trajectory(io::parse_pohang_baseline(text, "baseline.txt", options, frame));
                break;
            case 4:
            case 5: {
                options.gps_nmea_format = file == 5;
                io::NavigationCounts counts;
                const Trajectory t = io::parse_pohang_gps(text, "gps.txt", options, frame, &counts);
                check_trajectory(t);
                LODESTAR_FUZZ_CHECK(t.size() + counts.skipped == counts.rows);
                break;
            }
            case 6: {
                const auto yaws = io::parse_pohang_ahrs(text, "ahrs.txt", options);
                Trajectory gps;
                for (const auto& y : yaws) {
                    LODESTAR_FUZZ_CHECK(std::isfinite(y.yaw_rad) && std::abs(y.yaw_rad) <= 3.2);
                    gps.push_back({y.stamp_s, {1.0, 2.0, 0.0}});  // fixes at the AHRS stamps: all bracketed
                }
                const Trajectory combined = io::combine_gps_ahrs(gps, yaws);
                check_trajectory(combined);
                LODESTAR_FUZZ_CHECK(yaws.size() < 2 || combined.size() == yaws.size());
                break;
            }
        }
    } catch (const io::InputError&) {
        return 0;
    }
    return 0;
}
