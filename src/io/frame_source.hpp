#pragma once
// The boundary between the outside world and the pipeline: a source yields frames in stream order.
// File sources hand over the encoded PNG so that decoding runs in parallel inside the graph;
// network sources hand over images they have already assembled.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/formats/png_decode.hpp"  // PngHeader, parse_png_header, png_chunk_layout_error
#include "model/frame.hpp"

namespace lodestar::io {

/// Bad input that names what is wrong, e.g. "SEQ/radar/timestamp.txt:12: timestamp not increasing".
struct InputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// One frame as the source delivers it, before decoding.
struct SourceFrame {
    std::uint64_t seq = 0;           ///< dense, from 0, assigned by the source
    std::uint64_t source_index = 0;  ///< the source's own number
    double stamp_s = 0.0;
    std::string origin;                 ///< file path or packet description
    std::vector<std::uint8_t> encoded;  ///< PNG bytes to decode (file sources)
    cv::Mat image;                      ///< already decoded image (stream sources); used when `encoded` is empty
    RadarMeta meta;
    AzimuthTimes azimuth_times;
    std::string error;  ///< non-empty: the source knows this frame is bad (e.g. missing file); it is skipped
    std::optional<double> heading_rad;  ///< true heading at the newest spoke, where the stream carries one
};

/// Counts a source keeps of what it read, skipped or dropped, with reasons.
struct SourceCounters {
    std::uint64_t frames_read = 0;
    std::map<std::string, std::uint64_t> skipped;  ///< reason -> count (frames handed on with `error`)
    std::map<std::string, std::uint64_t> dropped;  ///< reason -> count (frames that never got a seq)
    std::map<std::string, std::uint64_t> other;    ///< e.g. malformed packets, duplicate spokes
};

/// A file source's SourceCounters, written by its reader and copied by `counters()` on other threads.
class SourceCounterBook {
public:
    /// The frame was read: counted in `frames_read`.
    void read();
    /// The frame is handed on to be skipped: `frame.error = detail`, counted under `reason`.
    void skip(SourceFrame& frame, const std::string& reason, const std::string& detail);
    /// The outcome of reading the frame's file: read when `skip_reason` is empty, else skipped for it.
    void record(SourceFrame& frame, const std::string& skip_reason);
    /// `other[key] += count` (nothing when count is 0).
    void add_other(const std::string& key, std::uint64_t count);
    SourceCounters snapshot() const;

private:
    mutable std::mutex mutex_;
    SourceCounters counters_;
};

class FrameSource {
public:
    virtual ~FrameSource() = default;
    /// The next frame in stream order, or nothing at the end of the stream. Throws InputError on a fatal
    /// problem (unreadable sequence); a bad single frame is returned with `error` set instead.
    virtual std::optional<SourceFrame> next() = 0;
    /// Radar metadata known before the first frame (may be refined per frame).
    virtual RadarMeta meta() const = 0;
    virtual SourceCounters counters() const = 0;
    /// Human-readable description, e.g. "sequence /data/voyage (1200 frames)".
    virtual std::string describe() const = 0;
    /// Number of frames the source will deliver, where known (sequences), for progress display.
    virtual std::optional<std::uint64_t> expected_frames() const { return std::nullopt; }
    /// Asks a live source to stop at the next frame boundary (thread-safe). File sources may ignore it.
    virtual void request_stop() {}
};

/// Largest side of a Cartesian image decode_source_frame accepts when the metadata do not give the size (pixels).
inline constexpr int kMaxImageSizePx = 16384;

/// Decodes a source frame into a radar frame. Throws InputError naming the origin on a bad PNG or a size that
/// disagrees with the metadata. Encoded bytes must be a PNG; its header is checked (8-bit grey, square, the size
/// of the metadata or at most kMaxImageSizePx) before any pixel is decoded, which bounds the memory a hostile
/// file can claim.
RadarFrame decode_source_frame(SourceFrame&& source_frame);

/// Reads a file source's encoded image into `encoded`. Returns the empty string on success, else the reason a
/// frame is skipped for ("file not found", "cannot read file"); `encoded` is then empty.
std::string read_encoded_image(const std::filesystem::path& path, std::vector<std::uint8_t>& encoded);

}  // namespace lodestar::io
