#pragma once
// The MOANA dataset (Jang et al., 2024: X-band and W-band marine radar with GNSS) as its file player reads it;
// see docs/inputs.md, "MOANA".
//
//   SEQ/sensor_data/X_band_radar/<unix ns>.png   X-band radar images (8-bit grey, square, head-up, Cartesian)
//   SEQ/sensor_data/W_band_radar/<unix ns>.png   W-band radar images (same)
//   SEQ/data_stamp.csv                           optional (the player's index: "<ns>,<sensor folder>"; not needed)
//   SEQ/gt_pose.csv                              optional GNSS: "<ns>,lat,lon,alt,9 covariance values"
// The images carry no metadata: range / resolution and centre come from MoanaOptions (documented defaults).
#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/formats/geodetic.hpp"
#include "io/formats/sequence.hpp"
#include "io/frame_source.hpp"
#include "model/pose.hpp"

namespace lodestar::io {

enum class MoanaRadar { XBand, WBand };
MoanaRadar parse_moana_radar(const std::string& text);  ///< x-band | w-band
const char* to_string(MoanaRadar radar);

struct MoanaOptions {
    /// The radar to read; default: X-band when its folder exists, else W-band.
    std::optional<MoanaRadar> radar;
    /// X-band metres per pixel: 2.44 is the MOANA site's re-calibrated value of the Port sequences (3.25 for
    /// Island), see docs/inputs.md.
    double x_band_resolution_m_per_px = 2.44;
    /// W-band metres per pixel: no published value was available to this reader, so none is assumed; the run
    /// refuses to start without it (or a range).
    std::optional<double> w_band_resolution_m_per_px;
    /// Range of the chosen radar (metres from the radar to the middle of an image edge): sets the resolution to
    /// range / (N / 2) for N x N images, instead of the per-radar resolution above.
    std::optional<double> range_m;
    ContourRcs contour_rcs = ContourRcs::High;  ///< coastlines are strong returns (assumption, as Seadronix X-band)
    std::filesystem::path gnss_file = "gt_pose.csv";  ///< relative to the sequence directory
    std::optional<GeodeticPoint> origin;  ///< of the local frame; default: the first GNSS fix
    /// The GNSS file has no heading: the ground-truth yaw is the course over ground between fixes at least this
    /// far apart (metres); where the vessel moved less, the last course is kept.
    double course_baseline_m = 2.0;
};

struct MoanaPaths {
    std::filesystem::path root;
    std::filesystem::path radar_dir(MoanaRadar r) const {
        return root / "sensor_data" / (r == MoanaRadar::XBand ? "X_band_radar" : "W_band_radar");
    }
};

/// True when `dir` holds sensor_data/X_band_radar or sensor_data/W_band_radar.
bool is_moana_dir(const std::filesystem::path& dir);

/// The nanosecond stamp of an image file name "<digits>.png" (at most 19 digits, below 2^63); nothing otherwise.
std::optional<std::int64_t> parse_moana_image_name(std::string_view file_name);

/// One GNSS fix of gt_pose.csv.
struct MoanaFix {
    double stamp_s = 0.0;
    GeodeticPoint position;
};
/// Parses gt_pose.csv text (13 comma-separated values per line: nanoseconds, latitude, longitude, altitude and a
/// 3 x 3 covariance). Stamps must increase. Throws InputError "file:line: ...".
std::vector<MoanaFix> parse_moana_gnss(std::string_view text, const std::string& origin);
/// T_world_body in the local frame (x east, y north): positions of the fixes, yaw the course over ground (see
/// MoanaOptions::course_baseline_m). `frame` is set at the first fix (or options.origin) when empty.
Trajectory moana_ground_truth(const std::vector<MoanaFix>& fixes, const MoanaOptions& options,
                              std::optional<LocalTangentFrame>& frame);
/// The ground truth of a MOANA directory (options.gnss_file), nothing when that file is absent.
std::optional<Trajectory> read_moana_ground_truth(const std::filesystem::path& dir, const MoanaOptions& options);

/// Streams one radar of a MOANA sequence in time order (PNG bytes, decoded in the graph). The file list is read at
/// open (one name and stamp per image); files that are not "<ns>.png" are counted and ignored.
class MoanaSource : public FrameSource {
public:
    MoanaSource(std::filesystem::path dir, const MoanaOptions& options = {}, const MetaOverrides& overrides = {});
    std::optional<SourceFrame> next() override;
    RadarMeta meta() const override { return meta_; }
    SourceCounters counters() const override;
    std::string describe() const override;
    std::optional<std::uint64_t> expected_frames() const override { return images_.size(); }
    void request_stop() override { stop_.store(true); }
    MoanaRadar radar() const { return radar_; }

private:
    MoanaPaths paths_;
    MoanaRadar radar_ = MoanaRadar::XBand;
    RadarMeta meta_;
    std::vector<std::pair<std::int64_t, std::string>> images_;  ///< (ns, file name), by time
    std::size_t next_ = 0;
    SourceCounterBook counters_;
    std::atomic<bool> stop_{false};
};

}  // namespace lodestar::io
