#pragma once
// The Pohang Canal Dataset (Chung et al., IJRR 2023) as it is distributed; see docs/inputs.md, "Pohang".
//
//   SEQ/radar/images/NNNNNN.png      2048 x 2048 8-bit head-up Cartesian radar images
//   SEQ/radar/timestamp.txt          "<unix seconds>\t<6-digit number>" per image (either order, see below)
//   SEQ/radar/timestamp_deg.txt      optional: "<unix seconds>\t<number>\t<start deg>\t<end deg>": the sector of
//                                    image <number> swept up to that time (the dataset's file player)
//   SEQ/navigation/baseline.txt      optional: "<t>\tqx\tqy\tqz\tqw\tp1\tp2\tp3" reference trajectory
//   SEQ/navigation/gps.txt           optional: 11 values, lat/lon in degrees, heading in degrees
//   SEQ/navigation/ahrs.txt          optional: 11 values, quaternion x y z w first
// No meta.yaml: the radar metadata come from PohangOptions (documented defaults) and the command line. What the
// published sources confirm and what is an assumption (each an option here) is listed in docs/inputs.md.
#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/formats/geodetic.hpp"
#include "io/formats/sequence.hpp"
#include "io/frame_source.hpp"
#include "model/pose.hpp"

namespace lodestar::io {

/// Which navigation file becomes the ground truth.
enum class PohangGroundTruth {
    Auto,      ///< baseline.txt when present, else gps.txt, else none
    Baseline,  ///< navigation/baseline.txt (GPS + AHRS + LiDAR fused by the authors)
    Gps,       ///< navigation/gps.txt: positions and the GPS (dual-antenna) heading
    GpsAhrs,   ///< positions of gps.txt, yaw of ahrs.txt (interpolated at the GPS stamps)
    None,
};
PohangGroundTruth parse_pohang_ground_truth(const std::string& text);  ///< auto|baseline|gps|gps-ahrs|none

/// Everything about a Pohang directory that its files do not say. Defaults and their sources: docs/inputs.md.
struct PohangOptions {
    double resolution_m_per_px = 1.616;  ///< unconfirmed: a third-party loader's 1654.8 m over 1024 px
    Eigen::Vector2d center_px{1023.5, 1023.5};  ///< the file player's rotation centre of 2048 px images
    /// The "RCS inversion" the LodeStar launch script asks for on Pohang: coastlines are the weak returns, so the
    /// contour filter keeps the low end (contour_rcs low). Off: the high end, as the released code does.
    bool rcs_inversion = true;
    /// Read radar/timestamp_deg.txt (when present) into per-azimuth acquisition times of each image.
    bool use_sectors = true;
    int sector_bins = 360;          ///< azimuth bins of the times made from the sectors
    double max_sector_deg = 90.0;   ///< the file player copies at most 90 degrees of a sector line
    PohangGroundTruth ground_truth = PohangGroundTruth::Auto;
    /// baseline.txt positions are UTM in this zone (52: Pohang, 129.4 deg E); 0: local metres, used as they are.
    int baseline_utm_zone = 52;
    bool baseline_north_first = true;  ///< columns p1, p2 are (north, east); false: (east, north)
    /// Quaternion yaws of baseline.txt / ahrs.txt are headings (x north, y east, z down); false: yaw counter-
    /// clockwise from east (x east, y north, z up).
    bool baseline_yaw_ned = true;
    bool ahrs_yaw_ned = true;
    double ahrs_heading_offset_deg = 0.0;  ///< added to the AHRS heading (e.g. magnetic declination)
    bool gps_nmea_format = false;          ///< lat/lon as NMEA ddmm.mmmm instead of decimal degrees
    std::optional<GeodeticPoint> origin;   ///< of the local frame; default: the first ground-truth sample
};

/// Paths inside a Pohang directory.
struct PohangPaths {
    std::filesystem::path root;
    SequencePaths radar_paths() const { return SequencePaths{root}; }
    std::filesystem::path timestamps() const { return root / "radar" / "timestamp.txt"; }
    std::filesystem::path sectors() const { return root / "radar" / "timestamp_deg.txt"; }
    std::filesystem::path baseline() const { return root / "navigation" / "baseline.txt"; }
    std::filesystem::path gps() const { return root / "navigation" / "gps.txt"; }
    std::filesystem::path ahrs() const { return root / "navigation" / "ahrs.txt"; }
};

/// True when `dir` holds radar/timestamp.txt but no radar/meta.yaml (a lodestar sequence has one).
bool is_pohang_dir(const std::filesystem::path& dir);

/// One line of the dataset's timestamp.txt: two fields, stamp and image number in either order (the dataset's
/// site writes "<timestamp> <sequence>", its file player reads the camera files the other way round): the field
/// with a decimal point is the stamp; when both or neither have one, the first. Nothing for a blank line.
/// `where` names file and line; the stamp must exceed `previous_stamp_s`. Throws InputError.
std::optional<TimestampLine> parse_pohang_timestamp_line(std::string_view line, const std::string& where,
                                                         std::optional<double> previous_stamp_s = std::nullopt);

/// One line of radar/timestamp_deg.txt: the sector of image `number` swept from `start_deg` to `end_deg`
/// (clockwise from the image's up, i.e. from the bow) by `stamp_s`.
struct SweepSector {
    double stamp_s = 0.0;
    std::uint64_t number = 0;
    double start_deg = 0.0;
    double end_deg = 0.0;
};
/// Parses one line (4 fields); nothing for a blank line. Stamps must not decrease (`previous_stamp_s`); angles must
/// be finite and within [-720, 720]. Throws InputError naming `where`.
std::optional<SweepSector> parse_sweep_sector_line(std::string_view line, const std::string& where,
                                                   std::optional<double> previous_stamp_s = std::nullopt);
/// Parses a whole timestamp_deg.txt text; `origin` names the file.
std::vector<SweepSector> parse_sweep_sectors(std::string_view text, const std::string& origin);
/// Per-azimuth acquisition times (lodestar's bins: counter-clockwise from the bow) of an image from its sector
/// lines: a bin whose centre lies in a sector gets that line's stamp (the latest of several); the others are NaN
/// (not acquired in this image). A sector spans (end - start) mod 360 degrees clockwise, at most `max_sector_deg`.
AzimuthTimes azimuth_times_from_sectors(const std::vector<SweepSector>& sectors, int bins, double max_sector_deg);

/// What a navigation file held besides the poses returned.
struct NavigationCounts {
    std::uint64_t rows = 0;
    std::uint64_t skipped = 0;  ///< rows without a valid fix (GPS) or outside the AHRS span (gps-ahrs)
};

/// Parses navigation/baseline.txt into T_world_body in the local frame (x east, y north). `frame` is the local
/// frame; when empty it is set at the first row (or `options.origin`). Throws InputError "file:line: ...".
Trajectory parse_pohang_baseline(std::string_view text, const std::string& origin, const PohangOptions& options,
                                 std::optional<LocalTangentFrame>& frame);
/// Parses navigation/gps.txt: position (lat/lon, hemisphere letters applied) and heading. Rows the dataset's
/// player skips (latitude or longitude 0, heading exactly 180), with GPS quality 0 or an empty field are skipped
/// and counted. `frame` as above.
Trajectory parse_pohang_gps(std::string_view text, const std::string& origin, const PohangOptions& options,
                            std::optional<LocalTangentFrame>& frame, NavigationCounts* counts = nullptr);
/// One AHRS orientation: yaw in the local frame (counter-clockwise from east), options applied.
struct AhrsYaw {
    double stamp_s = 0.0;
    double yaw_rad = 0.0;
};
/// Parses navigation/ahrs.txt (11 values; the yaw of the quaternion x, y, z, w).
std::vector<AhrsYaw> parse_pohang_ahrs(std::string_view text, const std::string& origin, const PohangOptions& options);
/// GPS positions with the AHRS yaw interpolated (shorter arc) at their stamps; GPS rows outside the AHRS span are
/// dropped and counted.
Trajectory combine_gps_ahrs(const Trajectory& gps, const std::vector<AhrsYaw>& ahrs,
                            NavigationCounts* counts = nullptr);

/// The ground truth of a Pohang directory as `options.ground_truth` chooses; nothing when that file is absent
/// (Auto: when none is). Throws InputError on a malformed file, or when the chosen file is missing.
std::optional<Trajectory> read_pohang_ground_truth(const std::filesystem::path& dir, const PohangOptions& options);

/// Streams a Pohang directory: one frame per line of radar/timestamp.txt (PNG bytes, decoded in the graph), with
/// acquisition times from radar/timestamp_deg.txt where it has lines for the image. Metadata: `options`, then
/// `overrides` (the command line). Reads both text files line by line: memory does not grow with the length.
class PohangSource : public FrameSource {
public:
    PohangSource(std::filesystem::path dir, const PohangOptions& options = {}, const MetaOverrides& overrides = {});
    std::optional<SourceFrame> next() override;
    RadarMeta meta() const override { return meta_; }
    SourceCounters counters() const override;
    std::string describe() const override;
    std::optional<std::uint64_t> expected_frames() const override { return frame_count_; }
    void request_stop() override { stop_.store(true); }

private:
    std::vector<SweepSector> sectors_of(std::uint64_t number);

    PohangPaths paths_;
    PohangOptions options_;
    RadarMeta meta_;
    bool resolution_is_default_ = false;
    std::ifstream timestamps_;
    std::uint64_t line_number_ = 0;
    std::uint64_t frame_count_ = 0;
    std::uint64_t next_seq_ = 0;
    std::optional<double> last_stamp_s_;
    std::ifstream sectors_;
    bool has_sectors_ = false;
    std::uint64_t sector_line_ = 0;
    std::optional<SweepSector> pending_sector_;
    std::optional<double> last_sector_stamp_s_;
    SourceCounterBook counters_;
    std::atomic<bool> stop_{false};
};

}  // namespace lodestar::io
