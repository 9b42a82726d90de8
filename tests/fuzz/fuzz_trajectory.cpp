// libFuzzer target: trajectory files (io/formats/trajectory_io.hpp). The first byte chooses the format:
//   0 TUM (parse_tum), 1 KITTI poses + times (parse_times, then parse_kitti; the two texts are separated by the
//   first NUL byte), 2 a times file alone, 3 Oxford radar_odometry.csv (parse_oxford_radar_odometry, both frames).
// Every result must have finite poses and strictly increasing stamps.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "io/formats/trajectory_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace lodestar;
    using fuzz::check_trajectory;
    if (size < 1) return 0;
    const int format = data[0] % 4;
    const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    try {
        switch (format) {
            case 0:
                check_trajectory(io::parse_tum(text, "fuzz.tum"));
                break;
            case 1: {
                const auto nul = text.find('\0');
                const std::string poses = text.substr(0, nul);
                const std::string times = nul == std::string::npos ? std::string() : text.substr(nul + 1);
                const std::vector<double> stamps = io::parse_times(times, "times.txt");
                check_trajectory(io::parse_kitti(poses, "poses.txt", stamps));
                break;
            }
            case 2:
                for (double t : io::parse_times(text, "times.txt")) LODESTAR_FUZZ_CHECK(std::isfinite(t));
                break;
            default: {
                const Trajectory a = io::parse_oxford_radar_odometry(text, "radar_odometry.csv");
                const Trajectory b = io::parse_oxford_radar_odometry(text, "radar_odometry.csv", io::OxfordFrame::Sdk);
                check_trajectory(a);
                check_trajectory(b);
                LODESTAR_FUZZ_CHECK(a.size() == b.size());
                break;
            }
        }
    } catch (const io::InputError&) {
    }
    return 0;
}
