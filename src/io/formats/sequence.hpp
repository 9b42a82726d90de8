#pragma once
// The lodestar sequence format (Pohang Canal Dataset radar layout plus metadata); see docs/sequence-format.md.
//
//   SEQ/radar/images/NNNNNN.png     8-bit single-channel N x N head-up Cartesian images
//   SEQ/radar/timestamp.txt         "<unix seconds, 6 decimals>\t<6-digit number>" per image
//   SEQ/radar/meta.yaml             resolution, center, orientation, contour_rcs, optional extras
//   SEQ/radar/azimuth_times.bin     optional per-azimuth acquisition times (binary, see the document)
//   SEQ/groundtruth.tum             optional T_world_body per image
#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/outputs/atomic_file.hpp"
#include "io/frame_source.hpp"
#include "model/pose.hpp"

namespace lodestar::io {

/// Radar metadata given by the user (command line), used where meta.yaml is absent (original Pohang data) and
/// taking precedence over meta.yaml values where both exist.
struct MetaOverrides {
    std::optional<double> resolution_m_per_px;
    std::optional<Eigen::Vector2d> center_px;  ///< (x = column, y = row)
    std::optional<ContourRcs> contour_rcs;
    std::optional<int> spokes_per_revolution;
    std::optional<double> rotation_period_s;

    bool empty() const {
        return !resolution_m_per_px && !center_px && !contour_rcs && !spokes_per_revolution && !rotation_period_s;
    }
};

/// Paths inside a sequence directory.
struct SequencePaths {
    std::filesystem::path root;
    std::filesystem::path radar() const { return root / "radar"; }
    std::filesystem::path images() const { return root / "radar" / "images"; }
    std::filesystem::path timestamps() const { return root / "radar" / "timestamp.txt"; }
    std::filesystem::path meta() const { return root / "radar" / "meta.yaml"; }
    std::filesystem::path azimuth_times() const { return root / "radar" / "azimuth_times.bin"; }
    std::filesystem::path ground_truth() const { return root / "groundtruth.tum"; }
    /// radar/images/<number>.png, with the number as written in timestamp.txt.
    std::filesystem::path image(const std::string& number) const { return images() / (number + ".png"); }
};

/// True when `dir` holds radar/timestamp.txt.
bool is_sequence_dir(const std::filesystem::path& dir);

/// Parses meta.yaml text into `meta` (fields present in the text only); `origin` names the file in messages.
/// Returns the names of the required keys (resolution, center, contour_rcs) that the text does not have.
std::vector<std::string> parse_sequence_meta(const std::string& yaml_text, const std::string& origin,
                                             RadarMeta& meta);
/// meta.yaml text of `meta` (lossless: numbers in shortest round-trip form).
std::string sequence_meta_to_yaml(const RadarMeta& meta);

/// One data line of timestamp.txt.
struct TimestampLine {
    double stamp_s = 0.0;     ///< UNIX seconds
    std::uint64_t number = 0;  ///< the sequence number
    std::string number_text;   ///< the sequence number as written (names radar/images/<number_text>.png)
};
/// Parses one line of timestamp.txt ("<unix seconds>\t<sequence number>", blanks around allowed); nothing for a
/// blank line. `where` names file and line in messages ("SEQ/radar/timestamp.txt:12"); when `previous_stamp_s` is
/// given the stamp must exceed it. Throws InputError on a malformed line or a stamp that does not increase.
std::optional<TimestampLine> parse_timestamp_line(std::string_view line, const std::string& where,
                                                  std::optional<double> previous_stamp_s = std::nullopt);
/// Parses a whole timestamp.txt text line by line as SequenceReader does (stamps strictly increasing);
/// `origin` names the file in messages.
std::vector<TimestampLine> parse_timestamps(std::string_view text, const std::string& origin);

/// Reads the width and height from a PNG file's header (first 26 bytes) without decoding it.
std::optional<std::pair<int, int>> read_png_size(const std::filesystem::path& png);

/// Streams a sequence lazily: timestamp.txt is read line by line, each PNG's bytes only in next() (decoding is
/// left to decode_source_frame), azimuth times record by record. Memory does not grow with the sequence length.
/// Not thread-safe except counters() and request_stop(), which may be called from any thread.
class SequenceReader : public FrameSource {
public:
    /// Opens the sequence: reads meta.yaml (or takes `overrides`), counts the lines of timestamp.txt and reads
    /// the first image's PNG header when meta.yaml does not give image_size. Throws InputError.
    explicit SequenceReader(std::filesystem::path dir, const MetaOverrides& overrides = {});
    ~SequenceReader() override;

    /// The next frame. Throws InputError "file:line: ..." on a malformed or non-increasing timestamp line;
    /// a missing or unreadable image is returned with `error` set and counted in counters().skipped.
    std::optional<SourceFrame> next() override;
    RadarMeta meta() const override { return meta_; }
    SourceCounters counters() const override;
    std::string describe() const override;
    std::optional<std::uint64_t> expected_frames() const override { return frame_count_; }
    void request_stop() override;

    const SequencePaths& paths() const { return paths_; }
    /// Number of data lines in timestamp.txt (counted at open).
    std::uint64_t frame_count() const { return frame_count_; }
    bool has_ground_truth() const;
    /// Reads groundtruth.tum (throws InputError when absent or malformed).
    Trajectory read_ground_truth() const;

private:
    struct AzimuthReader;
    SequencePaths paths_;
    RadarMeta meta_;
    std::ifstream timestamps_;
    std::uint64_t line_number_ = 0;
    std::uint64_t frame_count_ = 0;
    std::uint64_t next_seq_ = 0;
    std::optional<double> last_stamp_s_;
    std::unique_ptr<AzimuthReader> azimuth_;
    SourceCounterBook counters_;
    std::atomic<bool> stop_{false};
};

struct SequenceWriterOptions {
    bool overwrite = false;  ///< replace radar/ and groundtruth.tum of an existing sequence
};

/// Writes a sequence. Images are PNG-encoded and renamed into place one by one; timestamp.txt, meta.yaml and
/// azimuth_times.bin appear (atomically) at finish(), so a reader never sees a half-written sequence.
/// Not thread-safe.
class SequenceWriter {
public:
    /// Creates `dir` (refuses an existing non-empty directory unless options.overwrite). `meta` is written to
    /// meta.yaml; an image_size_px of 0 is taken from the first frame. Throws OutputError.
    SequenceWriter(std::filesystem::path dir, const RadarMeta& meta, SequenceWriterOptions options = {});
    /// Finishes the sequence if finish() was not called (errors are swallowed there; call finish() to see them).
    ~SequenceWriter();
    SequenceWriter(const SequenceWriter&) = delete;
    SequenceWriter& operator=(const SequenceWriter&) = delete;

    /// Writes frame.image as radar/images/<source_index, 6 digits>.png with frame.stamp_s (rounded to the
    /// microsecond) and frame.azimuth_times when not empty. Throws std::invalid_argument for an image that is
    /// not CV_8UC1 N x N, a stamp that does not increase or a source_index not above the previous one;
    /// OutputError on I/O failure.
    void write(const RadarFrame& frame);
    /// Writes groundtruth.tum (atomically).
    void write_ground_truth(const Trajectory& trajectory);
    /// Commits timestamp.txt, meta.yaml and azimuth_times.bin. Further writes are refused.
    void finish();

    std::uint64_t frames_written() const { return frames_written_; }
    const SequencePaths& paths() const { return paths_; }

private:
    SequencePaths paths_;
    RadarMeta meta_;
    std::unique_ptr<AtomicOutputFile> timestamps_;
    std::unique_ptr<AtomicOutputFile> azimuth_;
    std::optional<std::int64_t> last_stamp_us_;
    std::uint64_t last_source_index_ = 0;
    std::uint64_t frames_written_ = 0;
    bool finished_ = false;
};

/// Magic bytes at the start of radar/azimuth_times.bin (format version 1).
inline constexpr char kAzimuthTimesMagic[9] = "LSAZTIM1";

/// Reads an azimuth_times.bin held in memory as SequenceReader reads the file: for each image number of
/// `numbers` (in stream order), its record when the next record is it, else nothing (lower-numbered records are
/// skipped). `origin` names the file in messages. Throws InputError on a bad magic, a truncated record, an
/// implausible bin count or base time.
std::vector<std::optional<AzimuthTimes>> parse_azimuth_times(std::string_view bytes, const std::string& origin,
                                                             const std::vector<std::uint64_t>& numbers);

}  // namespace lodestar::io
