#pragma once
// Rewriting real Navico captures (docs/navico-tools.md):
//  - a yaw profile psi(t) applied to the spoke angles, as if the moored boat turned in place: a landmark at body
//    azimuth phi (counter-clockwise from the bow) is seen at phi - psi(t_spoke), t_spoke being the spoke's own
//    time (packet arrival time, interpolated per spoke from the angle and the rotation period, as the reader
//    does), so the scan skew of a turning boat is real; the heading field turns with the boat where the capture
//    carries one. The applied profile is written as ground truth (TUM, yaw only, zero translation).
//  - range steps: the range fields step through a list of ranges, a step every few revolutions, the samples
//    resampled to the new range (nearest sample; beyond the recorded range: zero) so the scene keeps its metric
//    size, as a radar switching range would show it.
// Every other datagram (beacon, reports, NMEA) is copied unchanged, with its original time.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "io/net/navico.hpp"
#include "model/pose.hpp"

namespace lodestar::io {

/// A yaw profile psi(t): counter-clockwise yaw of the body, radians, t seconds from the start of the capture.
struct YawProfile {
    enum class Kind { Constant, Turn, Zigzag };
    Kind kind = Kind::Constant;
    double value_deg = 0.0;  ///< Constant: rate, deg/s; Turn: total turn, deg; Zigzag: amplitude, deg
    double period_s = 20.0;  ///< Turn: duration of the turn; Zigzag: period of one full swing
    double start_s = 5.0;    ///< Turn: start of the turn

    /// Constant: psi = r t. Turn: psi = A (1 - cos(pi u)) / 2, u = (t - start) / period clamped to [0, 1] (smooth:
    /// zero rate at both ends). Zigzag: psi = A sin(2 pi t / period).
    double yaw_rad(double t_s) const;
    std::string describe() const;
};

/// Parses "constant:RATE_DEG_S", "turn:ANGLE_DEG", "zigzag:AMPLITUDE_DEG"; `period_s` > 0 overrides the default
/// period (Turn 20 s, Zigzag 20 s). Throws std::invalid_argument naming what is wrong.
YawProfile parse_yaw_profile(const std::string& text, double period_s = 0.0);

/// Parses a comma-separated list of ranges in metres ("796,397,198"). Throws std::invalid_argument.
std::vector<double> parse_range_list(const std::string& text);

struct NavicoRewriteOptions {
    std::optional<YawProfile> yaw;
    std::vector<double> range_steps_m;  ///< empty: ranges unchanged
    int revolutions_per_step = 2;       ///< range steps: revolutions (angle wraps) at each range
    NavicoModel model = NavicoModel::Auto;
    std::optional<Ipv4Endpoint> data_group;  ///< default: the first destination carrying Navico spoke frames
    double nominal_rotation_period_s = 2.5;  ///< per-spoke times before the period is measured
    std::string ground_truth_path;           ///< TUM of the applied yaw (with `yaw`); empty: none
    double ground_truth_interval_s = 0.01;   ///< spacing of the ground-truth poses (spoke times)
    /// Yaw: an angle the shifted sweep skips (the boat turning against the antenna's sense, one spoke every
    /// 2048 / (shift per revolution) spokes) is sent too, as a copy of the next spoke: frames then carry 33 lines.
    bool fill_gaps = true;
};

struct NavicoRewriteReport {
    std::uint64_t datagrams = 0;        ///< written
    std::uint64_t navico_frames = 0;    ///< spoke frames rewritten
    std::uint64_t spokes = 0;           ///< lines rewritten
    std::uint64_t headings_adjusted = 0;
    std::uint64_t ranges_rewritten = 0;
    std::uint64_t gap_spokes_filled = 0;  ///< filler lines inserted (see fill_gaps)
    std::uint64_t revolutions = 0;      ///< angle wraps seen in the input
    std::uint64_t ground_truth_poses = 0;
    double first_spoke_s = 0.0, last_spoke_s = 0.0;
    double max_abs_yaw_rad = 0.0;
    double rotation_period_s = 0.0;  ///< measured from the input
    std::optional<Ipv4Endpoint> data_group;
    std::map<std::string, std::uint64_t> problems;  ///< decoding problems, reasons -> counts
};

/// Reads `input` (pcap / pcapng, or gzip-compressed: .gz), writes `output` (classic pcap, Ethernet) and the ground
/// truth. Throws InputError naming the file on an unreadable input, a capture without Navico spoke frames, or a
/// range the format cannot carry.
NavicoRewriteReport rewrite_navico_capture(const std::string& input, const std::string& output,
                                           const NavicoRewriteOptions& options);

}  // namespace lodestar::io
