#pragma once
// Polar radar scans in the Oxford Radar RobotCar row layout (also Boreas, MulRan "polar_oxford_form"):
// one 8-bit PNG per revolution, one row per spoke; row bytes 0-7 int64 LE time stamp, 8-9 uint16 LE encoder
// count, 10 valid flag (255 = measured), then the range bins. Oxford azimuth counts clockwise from forward.
#include <atomic>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/frame_source.hpp"
#include "stages/scan_conversion.hpp"

namespace lodestar::io {

/// Parameters of the polar scans (dataset-specific; see docs/sequence-format.md and dataset notes).
struct OxfordPolarOptions {
    double range_resolution_m = 0.0438;  ///< metres per range bin (Oxford 0.0438, Boreas 0.0596/0.04381)
    int encoder_size = 5600;             ///< encoder counts per revolution
    int expected_bins = 0;               ///< range bins per row; 0 = any (a scan with another width is refused)
};

/// One decoded polar scan. Row i of `power` is spoke i.
struct OxfordPolarScan {
    std::vector<double> spoke_time_s;       ///< acquisition time of each spoke (UNIX seconds)
    std::vector<double> spoke_azimuth_rad;  ///< counter-clockwise from the bow, in [0, 2*pi)
    std::vector<bool> valid;                ///< valid flag == 255 (measured, not interpolated)
    std::vector<int> encoder;               ///< raw encoder counts
    cv::Mat power;                          ///< spokes x bins, CV_8UC1
    double range_resolution_m = 0.0;
};

/// Reads one polar PNG. Stamps are microseconds, or nanoseconds when their magnitude says so (> 1e17, MulRan).
/// Throws InputError naming the file (and row) for an unreadable/truncated PNG, a wrong type or width, an encoder
/// count outside [0, encoder_size) or spoke times that go backwards.
OxfordPolarScan read_oxford_polar(const std::filesystem::path& path, const OxfordPolarOptions& options = {});
/// Largest polar scan accepted (rows = spokes, columns = 11 metadata columns + range bins); Oxford is 400 x 3779.
inline constexpr int kMaxOxfordPolarRows = 16384;
inline constexpr int kMaxOxfordPolarColumns = 11 + 16384;
/// Same from the PNG bytes of the file (`origin` names it in messages). The PNG header is checked (8-bit grey,
/// at most kMaxOxfordPolarRows x kMaxOxfordPolarColumns) before decoding.
OxfordPolarScan decode_oxford_polar_png(const std::uint8_t* data, std::size_t size, const std::string& origin,
                                        const OxfordPolarOptions& options = {});
/// Same from an already decoded image (`origin` names it in messages).
OxfordPolarScan decode_oxford_polar(const cv::Mat& raw, const std::string& origin,
                                    const OxfordPolarOptions& options = {});

/// The directory layouts of Navtech polar scans OxfordSource reads (docs/inputs: ../shared/notes/dataset-formats.md):
///  - Oxford Radar RobotCar: `radar.timestamps` ("<µs> <valid>" lines) and `radar/<µs>.png`;
///  - Boreas: `radar/<µs>.png` without radar.timestamps (the scans are the PNGs, in name order);
///  - MulRan "polar_oxford_form": PNGs named by nanosecond stamps, in `radar/` or in the directory itself.
enum class PolarLayout { Oxford, Boreas, MulRan };
const char* to_string(PolarLayout layout);

/// Metres per range bin of a layout's radar: Oxford `oxford_default` (the dev-kit and CFEAR disagree: 0.0432 /
/// 0.0438), Boreas 0.0596 before 2021-09-21 (1632182400 s) and 0.04381 from then on (its dev-kit), MulRan 0.05952.
double layout_range_resolution_m(PolarLayout layout, double first_stamp_s, double oxford_default);

/// Parameters of OxfordSource.
struct OxfordSourceOptions {
    /// `polar.range_resolution_m` is used for the Oxford layout; Boreas and MulRan take their own
    /// (layout_range_resolution_m) unless `range_resolution_m` is set, which overrides every layout.
    OxfordPolarOptions polar;
    std::optional<double> range_resolution_m;
    int cartesian_size_px = 1024;               ///< N of the N x N head-up image
    double cartesian_resolution_m_per_px = 0.0;  ///< 0 = auto: the full polar range fits the inscribed circle
    ContourRcs contour_rcs = ContourRcs::High;
};

/// What OxfordSource does with each decoded scan, for every source of scans in the Oxford row layout (directories,
/// ROS bags): the azimuth grid is fixed by the first scan (spokes = encoder_size / the median encoder step between
/// rows, offset by the first encoder count), each scan is placed on it by its real encoder angles and
/// scan-converted to a head-up Cartesian image with its per-azimuth times.
class OxfordScanGrid {
public:
    /// `options.polar.range_resolution_m` is the resolution used (already chosen for the layout). Throws
    /// InputError naming `origin` when the scan has fewer than 2 spokes or its encoder counts do not advance.
    OxfordScanGrid(const OxfordPolarScan& first, const OxfordSourceOptions& options, const std::string& origin);

    /// Spokes that fell on an azimuth slot already filled (the later one is dropped) and slots no spoke filled.
    struct Counts {
        std::uint64_t duplicate_spokes = 0;
        std::uint64_t missing_spokes = 0;
    };
    /// Sets frame.image (size x size, CV_8UC1) and frame.azimuth_times from `scan`.
    Counts convert(const OxfordPolarScan& scan, SourceFrame& frame) const;

    /// Metadata of the Cartesian images (contour RCS from the options, rotation period from the first scan).
    const RadarMeta& meta() const { return meta_; }
    const PolarGeometry& polar() const { return converter_.polar(); }

private:
    static ScanConverter make_converter(const OxfordPolarScan& first, const OxfordSourceOptions& options,
                                        const std::string& origin);
    ScanConverter converter_;
    RadarMeta meta_;
};

/// A converted scan in a source's counts: read, and its duplicate and missing spokes under `other`.
void count_conversion(SourceCounterBook& counters, const OxfordScanGrid::Counts& counts);

/// True when `dir` holds radar.timestamps and a radar/ folder.
bool is_oxford_dir(const std::filesystem::path& dir);
/// The layout of a directory of Navtech polar scans, if it is one: Oxford (is_oxford_dir), else a radar/ folder
/// or the directory itself holding at least one PNG named by a 16-digit (µs: Boreas) or 19-digit (ns: MulRan)
/// stamp and nothing that says it is a sequence (radar/timestamp.txt).
std::optional<PolarLayout> polar_layout_of(const std::filesystem::path& dir);

/// Frames from an Oxford-style directory (`radar.timestamps` with "<µs> <valid>" lines, `radar/<µs>.png`).
/// Each scan is decoded in next(), placed on a uniform azimuth grid by its real encoder angles (the grid is
/// fixed by the first scan: spokes = encoder_size / encoder step), scan-converted to a head-up Cartesian image
/// and handed over with its per-azimuth times. Frames are stamped with the scan's file time (start of scan);
/// source_index is the scan's position in radar.timestamps (from 0). Missing or malformed scans are returned
/// with `error` set.
/// Not thread-safe except counters() and request_stop().
class OxfordSource : public FrameSource {
public:
    /// Opens the directory and reads the first scan to fix the geometry. Throws InputError.
    explicit OxfordSource(std::filesystem::path dir, const OxfordSourceOptions& options = {});
    ~OxfordSource() override;

    std::optional<SourceFrame> next() override;
    RadarMeta meta() const override { return meta_; }
    SourceCounters counters() const override;
    std::string describe() const override;
    std::optional<std::uint64_t> expected_frames() const override { return frame_count_; }
    void request_stop() override { stop_.store(true); }

    const PolarGeometry& polar_geometry() const { return grid_->polar(); }
    std::uint64_t frame_count() const { return frame_count_; }

private:
    struct Entry {
        std::int64_t stamp = 0;  ///< ticks of ticks_per_second_
        std::string name;        ///< file name stem of the scan
        bool valid = true;
    };
    std::optional<Entry> read_entry();
    SourceFrame convert(const OxfordPolarScan& scan, SourceFrame frame);

    std::filesystem::path dir_;
    OxfordSourceOptions options_;
    RadarMeta meta_;
    std::unique_ptr<OxfordScanGrid> grid_;
    int bins_ = 0;
    PolarLayout layout_ = PolarLayout::Oxford;
    std::filesystem::path scans_dir_;   ///< where the PNGs are
    double ticks_per_second_ = 1e6;     ///< of the stamps in names and radar.timestamps
    std::ifstream timestamps_;          ///< Oxford: radar.timestamps
    std::vector<Entry> listed_;         ///< Boreas, MulRan: the scans in name order
    std::size_t next_listed_ = 0;
    std::uint64_t line_number_ = 0;
    std::uint64_t frame_count_ = 0;
    std::uint64_t next_seq_ = 0;
    std::optional<std::int64_t> last_stamp_;
    std::optional<Entry> first_entry_;
    std::optional<OxfordPolarScan> first_scan_;
    SourceCounterBook counters_;
    std::atomic<bool> stop_{false};
};

}  // namespace lodestar::io
