#pragma once
// ROS1 bags of radar images (sensor_msgs/Image), read through Debian's rosbag storage library (rosbag_binding.hpp);
// the layout is in docs/input-rosbag.md.
//
//  - Cartesian: mono8 (or 8UC1) N x N head-up images, as the authors' LodeStar code reads them from
//    `/radar_image_inrange`. A bag carries no radar metadata: the resolution must be given, the centre defaults to
//    pixel (N/2, N/2) (the authors' code), the contour RCS to high (its only branch).
//  - Navtech polar: mono8 images in the Oxford row layout (8-byte stamp, 2-byte encoder count, valid flag, then
//    the range bins; one row per spoke), as CFEAR reads them from `/Navtech/Polar`; decoded by
//    decode_oxford_polar and gridded by OxfordScanGrid, as an Oxford directory is.
// Frames are stamped with the message header (not the bag's record time).
#include <atomic>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/formats/oxford.hpp"
#include "io/formats/sequence.hpp"
#include "io/frame_source.hpp"

namespace lodestar::io {

namespace rosbag_binding {
class BagReader;
struct ImageMessage;
struct TopicInfo;
}  // namespace rosbag_binding

/// How the images of a bag topic are laid out.
enum class BagImageLayout {
    Cartesian,     ///< N x N head-up image, radar at the centre (LodeStar's /radar_image_inrange)
    NavtechPolar,  ///< one row per spoke in the Oxford row layout (CFEAR's /Navtech/Polar)
};
const char* to_string(BagImageLayout layout);
/// "cartesian" or "polar"; throws std::invalid_argument otherwise.
BagImageLayout parse_bag_image_layout(const std::string& text);

/// Options of RosbagSource. The radar metadata come from SourceOptions (meta for Cartesian images, oxford for
/// polar ones), as for a sequence or an Oxford directory.
struct RosbagOptions {
    std::string topic;                      ///< empty: the bag's only sensor_msgs/Image topic
    std::optional<BagImageLayout> layout;   ///< empty: from the topic and the first image (bag_image_layout)
};

/// The layout an image of `width` x `height` on `topic` has when none is given: polar when the topic's last name
/// is "Polar" (CFEAR's /Navtech/Polar) or the image is not square, Cartesian otherwise.
BagImageLayout guess_bag_image_layout(const std::string& topic, std::uint32_t width, std::uint32_t height);

/// The metadata a Cartesian bag image of `size` x `size` pixels gets from `overrides`: resolution (required),
/// centre (default (size/2, size/2)), contour RCS (default high), spokes and rotation period (default unknown).
/// Throws InputError naming `origin` when the resolution is missing or the values are out of range.
RadarMeta cartesian_bag_meta(int size, const MetaOverrides& overrides, const std::string& origin);

/// The UNIX time of a ROS header stamp, the double nearest to `sec`.`nsec` (as a sequence's timestamp.txt or
/// an Oxford stamp in µs gives it).
double ros_stamp_seconds(std::uint32_t sec, std::uint32_t nsec);

/// The image of a sensor_msgs/Image as an 8-bit single-channel matrix (rows copied out of `step`-long rows).
/// Throws InputError naming `origin` for an encoding other than mono8 / 8UC1, a size of 0 or beyond
/// kMaxImageSizePx (Cartesian) / kMaxOxfordPolarRows x kMaxOxfordPolarColumns (polar), a step shorter than the
/// width, data shorter than height x step, or (Cartesian) an image that is not square.
cv::Mat bag_image_pixels(const rosbag_binding::ImageMessage& message, BagImageLayout layout,
                         const std::string& origin);

/// Frames from one sensor_msgs/Image topic of a ROS1 bag. Opening reads the bag's index and the first message
/// (to fix the image size or the polar grid); next() reads one message at a time, so memory does not grow with
/// the bag. A message that is not a usable image (wrong encoding or size, malformed rows) is returned with
/// `error` set and counted; a bag that cannot be read further, or a header stamp that does not increase, throws
/// InputError "FILE: ...". Not thread-safe except counters() and request_stop().
class RosbagSource : public FrameSource {
public:
    /// Throws InputError naming the file: not a readable bag, no (or several, without `options.topic`) image
    /// topics, a topic that is not sensor_msgs/Image or has no messages, a first image that is unusable, missing
    /// Cartesian resolution.
    RosbagSource(std::filesystem::path bag, const RosbagOptions& options, const MetaOverrides& cartesian,
                 const OxfordSourceOptions& polar);
    ~RosbagSource() override;

    std::optional<SourceFrame> next() override;
    RadarMeta meta() const override { return meta_; }
    SourceCounters counters() const override;
    std::string describe() const override;
    std::optional<std::uint64_t> expected_frames() const override { return message_count_; }
    void request_stop() override { stop_.store(true); }

    const std::string& topic() const { return topic_; }
    BagImageLayout layout() const { return layout_; }

private:
    std::optional<SourceFrame> frame_of(rosbag_binding::ImageMessage& message);
    [[noreturn]] void fail(const std::string& what) const;

    std::filesystem::path path_;
    std::unique_ptr<rosbag_binding::BagReader> reader_;
    std::unique_ptr<rosbag_binding::ImageMessage> pending_;  ///< the first message, read at open
    std::string topic_;
    BagImageLayout layout_ = BagImageLayout::Cartesian;
    OxfordSourceOptions polar_options_;
    std::unique_ptr<OxfordScanGrid> grid_;  ///< polar layout
    RadarMeta meta_;
    std::uint64_t message_count_ = 0;
    std::uint64_t next_index_ = 0;  ///< position of the next message in the topic
    std::optional<double> last_stamp_s_;
    SourceCounterBook counters_;
    std::atomic<bool> stop_{false};
};

/// True for a path ending in ".bag" (whether or not it exists: opening says what is wrong with it).
bool is_rosbag_path(const std::string& input);
/// The layout RosbagSource would read `bag` in without options, when every image topic of the bag agrees (used to
/// imply the preset); nothing for an unreadable bag or one without image topics.
std::optional<BagImageLayout> rosbag_layout_of(const std::filesystem::path& bag);

}  // namespace lodestar::io
