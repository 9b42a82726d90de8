#include "io/formats/rosbag.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "io/formats/rosbag_binding.hpp"

namespace lodestar::io {

namespace fs = std::filesystem;

namespace {

constexpr const char* kImageType = "sensor_msgs/Image";

std::string list_topics(const std::vector<rosbag_binding::TopicInfo>& topics, bool with_type) {
    std::string out;
    for (const auto& t : topics) {
        if (!out.empty()) out += ", ";
        out += with_type ? fmt::format("{} ({}, {} messages)", t.topic, t.datatype, t.messages)
                         : fmt::format("{} ({} messages)", t.topic, t.messages);
    }
    return out;
}

/// The one sensor_msgs/Image topic to read: `wanted`, or the only one. Throws InputError naming `bag`.
const rosbag_binding::TopicInfo& choose_topic(const std::vector<rosbag_binding::TopicInfo>& topics,
                                              const std::string& wanted, const std::string& bag) {
    if (!wanted.empty()) {
        for (const auto& t : topics) {
            if (t.topic != wanted) continue;
            if (t.datatype != kImageType)
                throw InputError(fmt::format("{}: topic {} holds {}, not {}", bag, wanted, t.datatype, kImageType));
            return t;
        }
        throw InputError(fmt::format("{}: no topic {} (the bag has: {})", bag, wanted,
                                     topics.empty() ? std::string("no topics") : list_topics(topics, true)));
    }
    std::vector<rosbag_binding::TopicInfo> images;
    for (const auto& t : topics)
        if (t.datatype == kImageType) images.push_back(t);
    if (images.empty())
        throw InputError(fmt::format("{}: no {} topic (the bag has: {})", bag, kImageType,
                                     topics.empty() ? std::string("no topics") : list_topics(topics, true)));
    if (images.size() > 1)
        throw InputError(fmt::format("{}: {} {} topics, choose one with --topic: {}", bag, images.size(), kImageType,
                                     list_topics(images, false)));
    for (const auto& t : topics)
        if (t.topic == images.front().topic) return t;
    return topics.front();  // not reached
}

}  // namespace

const char* to_string(BagImageLayout layout) {
    switch (layout) {
        case BagImageLayout::Cartesian: return "cartesian";
        case BagImageLayout::NavtechPolar: return "polar";
    }
    return "?";
}

BagImageLayout parse_bag_image_layout(const std::string& text) {
    if (text == "cartesian") return BagImageLayout::Cartesian;
    if (text == "polar") return BagImageLayout::NavtechPolar;
    throw std::invalid_argument(fmt::format("image layout '{}' (expected cartesian or polar)", text));
}

BagImageLayout guess_bag_image_layout(const std::string& topic, std::uint32_t width, std::uint32_t height) {
    const auto slash = topic.find_last_of('/');
    const std::string last = slash == std::string::npos ? topic : topic.substr(slash + 1);
    if (last == "Polar" || width != height) return BagImageLayout::NavtechPolar;
    return BagImageLayout::Cartesian;
}

RadarMeta cartesian_bag_meta(int size, const MetaOverrides& overrides, const std::string& origin) {
    RadarMeta meta;
    meta.image_size_px = size;
    if (!overrides.resolution_m_per_px)
        throw InputError(fmt::format("{}: a ROS bag carries no radar resolution: give it (--resolution, metres per "
                                     "pixel)",
                                     origin));
    if (!(*overrides.resolution_m_per_px > 0) || !std::isfinite(*overrides.resolution_m_per_px))
        throw InputError(fmt::format("{}: resolution {} must be positive", origin, *overrides.resolution_m_per_px));
    meta.resolution_m_per_px = *overrides.resolution_m_per_px;
    // The authors' code puts the radar at pixel (N/2, N/2) [hyesu-jang/LodeStar src/lodestar_odom.cpp].
    meta.center_x_px = overrides.center_px ? overrides.center_px->x() : size / 2;
    meta.center_y_px = overrides.center_px ? overrides.center_px->y() : size / 2;
    const double last = size - 1.0;
    if (!(meta.center_x_px >= 0 && meta.center_x_px <= last && meta.center_y_px >= 0 && meta.center_y_px <= last))
        throw InputError(fmt::format("{}: center [{}, {}] lies outside the {}x{} image", origin, meta.center_x_px,
                                     meta.center_y_px, size, size));
    meta.contour_rcs = overrides.contour_rcs.value_or(ContourRcs::High);
    if (overrides.spokes_per_revolution) meta.spokes_per_revolution = *overrides.spokes_per_revolution;
    if (overrides.rotation_period_s) meta.rotation_period_s = *overrides.rotation_period_s;
    return meta;
}

double ros_stamp_seconds(std::uint32_t sec, std::uint32_t nsec) {
    // ros::Time keeps nsec below 1e9; a bag written by other code may not: carry it into the seconds.
    const std::uint64_t total_sec = static_cast<std::uint64_t>(sec) + nsec / 1000000000u;
    const std::uint32_t frac = nsec % 1000000000u;
    // The exact decimal, rounded once (from_chars), so that it equals the double of the same time written in
    // decimal (timestamp.txt) or as integer microseconds (Oxford).
    char text[32];
    const int n = std::snprintf(text, sizeof text, "%llu.%09u", static_cast<unsigned long long>(total_sec), frac);
    double out = 0.0;
    std::from_chars(text, text + n, out);
    return out;
}

cv::Mat bag_image_pixels(const rosbag_binding::ImageMessage& m, BagImageLayout layout, const std::string& origin) {
    if (m.encoding != "mono8" && m.encoding != "8UC1")
        throw InputError(fmt::format("{}: image encoding '{}', expected mono8 (or 8UC1)", origin, m.encoding));
    const bool polar = layout == BagImageLayout::NavtechPolar;
    const std::uint32_t max_rows = polar ? kMaxOxfordPolarRows : kMaxImageSizePx;
    const std::uint32_t max_cols = polar ? kMaxOxfordPolarColumns : kMaxImageSizePx;
    if (m.width == 0 || m.height == 0 || m.width > max_cols || m.height > max_rows)
        throw InputError(fmt::format("{}: image is {}x{} pixels, outside 1..{} columns and 1..{} rows", origin,
                                     m.width, m.height, max_cols, max_rows));
    if (!polar && m.width != m.height)
        throw InputError(fmt::format("{}: image is {}x{}, expected square", origin, m.width, m.height));
    if (m.step < m.width)
        throw InputError(fmt::format("{}: row step {} is shorter than the width {}", origin, m.step, m.width));
    const std::uint64_t needed = static_cast<std::uint64_t>(m.step) * (m.height - 1) + m.width;
    if (m.data.size() < needed)
        throw InputError(fmt::format("{}: {} bytes of pixel data, {} rows of step {} need {}", origin, m.data.size(),
                                     m.height, m.step, needed));
    cv::Mat image(static_cast<int>(m.height), static_cast<int>(m.width), CV_8UC1);
    for (std::uint32_t r = 0; r < m.height; ++r)
        std::memcpy(image.ptr<std::uint8_t>(static_cast<int>(r)), m.data.data() + static_cast<std::size_t>(r) * m.step,
                    m.width);
    return image;
}

bool is_rosbag_path(const std::string& input) {
    return input.size() > 4 && input.compare(input.size() - 4, 4, ".bag") == 0 && input.find("://") == std::string::npos;
}

std::optional<BagImageLayout> rosbag_layout_of(const fs::path& bag) {
    try {
        rosbag_binding::BagReader reader(bag.string());
        std::optional<BagImageLayout> layout;
        for (const auto& t : reader.topics()) {
            if (t.datatype != kImageType || t.messages == 0) continue;
            reader.select(t.topic);
            rosbag_binding::ImageMessage m;
            if (!reader.next(m)) continue;
            const BagImageLayout l = guess_bag_image_layout(t.topic, m.width, m.height);
            if (layout && *layout != l) return std::nullopt;
            layout = l;
        }
        return layout;
    } catch (const std::exception&) {
        return std::nullopt;
    }
}

RosbagSource::RosbagSource(fs::path bag, const RosbagOptions& options, const MetaOverrides& cartesian,
                           const OxfordSourceOptions& polar)
    : path_(std::move(bag)), polar_options_(polar) {
    const std::string name = path_.string();
    std::error_code ec;
    if (!fs::is_regular_file(path_, ec)) throw InputError(fmt::format("{}: file not found", name));
    std::vector<rosbag_binding::TopicInfo> topics;
    try {
        reader_ = std::make_unique<rosbag_binding::BagReader>(name);
        topics = reader_->topics();
    } catch (const rosbag_binding::BagError& e) {
        throw InputError(fmt::format("{}: {}", name, e.what()));
    }
    const rosbag_binding::TopicInfo& topic = choose_topic(topics, options.topic, name);
    topic_ = topic.topic;
    message_count_ = topic.messages;
    pending_ = std::make_unique<rosbag_binding::ImageMessage>();
    try {
        reader_->select(topic_);
        if (!reader_->next(*pending_))
            throw InputError(fmt::format("{}: topic {} has no messages", name, topic_));
    } catch (const rosbag_binding::BagError& e) {
        throw InputError(fmt::format("{}: topic {} message 0: {}", name, topic_, e.what()));
    }
    const rosbag_binding::ImageMessage& first = *pending_;
    layout_ = options.layout ? *options.layout : guess_bag_image_layout(topic_, first.width, first.height);
    const std::string origin = fmt::format("{}: topic {} message 0", name, topic_);
    const cv::Mat pixels = bag_image_pixels(first, layout_, origin);
    if (layout_ == BagImageLayout::Cartesian) {
        meta_ = cartesian_bag_meta(pixels.rows, cartesian, name);
        return;
    }
    // Navtech polar: the Oxford layout's defaults unless given, as for an Oxford directory.
    if (polar_options_.cartesian_size_px <= 0 || polar_options_.cartesian_resolution_m_per_px < 0)
        throw std::invalid_argument("RosbagSource: Cartesian size must be positive and resolution not negative");
    if (polar_options_.range_resolution_m) polar_options_.polar.range_resolution_m = *polar_options_.range_resolution_m;
    if (!(polar_options_.polar.range_resolution_m > 0.0))
        throw InputError(fmt::format("{}: range resolution {} must be positive", name,
                                     polar_options_.polar.range_resolution_m));
    const OxfordPolarScan scan = decode_oxford_polar(pixels, origin, polar_options_.polar);
    polar_options_.polar.expected_bins = scan.power.cols;
    grid_ = std::make_unique<OxfordScanGrid>(scan, polar_options_, origin);
    meta_ = grid_->meta();
}

RosbagSource::~RosbagSource() = default;

void RosbagSource::fail(const std::string& what) const {
    throw InputError(fmt::format("{}: topic {} message {}: {}", path_.string(), topic_, next_index_, what));
}

std::optional<SourceFrame> RosbagSource::next() {
    if (stop_.load()) return std::nullopt;
    std::unique_ptr<rosbag_binding::ImageMessage> message = std::move(pending_);
    if (!message) {
        message = std::make_unique<rosbag_binding::ImageMessage>();
        try {
            if (!reader_->next(*message)) return std::nullopt;
        } catch (const rosbag_binding::BagError& e) {
            fail(e.what());
        }
    }
    auto frame = frame_of(*message);
    ++next_index_;
    return frame;
}

std::optional<SourceFrame> RosbagSource::frame_of(rosbag_binding::ImageMessage& message) {
    const double stamp = ros_stamp_seconds(message.stamp_sec, message.stamp_nsec);
    if (!(stamp > 0)) fail("header stamp is 0 (a recording without time stamps)");
    if (last_stamp_s_ && !(stamp > *last_stamp_s_))
        fail(fmt::format("header stamp {}.{:09} does not increase (previous {:.9f})", message.stamp_sec,
                         message.stamp_nsec, *last_stamp_s_));
    last_stamp_s_ = stamp;
    SourceFrame frame;
    frame.seq = next_index_;
    frame.source_index = next_index_;  // position of the message in its topic
    frame.stamp_s = stamp;
    frame.origin = fmt::format("{}: topic {} message {}", path_.string(), topic_, next_index_);
    frame.meta = meta_;
    auto skip = [&](const std::string& reason, const std::string& detail) {
        counters_.skip(frame, reason, detail);
        return frame;
    };
    // Messages hold their own words of what is wrong after the origin: keep only those.
    auto detail_of = [&](const InputError& e) {
        std::string what = e.what();
        const std::string prefix = frame.origin + ": ";
        if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
        return what;
    };
    cv::Mat pixels;
    try {
        pixels = bag_image_pixels(message, layout_, frame.origin);
    } catch (const InputError& e) {
        return skip("unusable image message", detail_of(e));
    }
    message.data = {};  // the pixels are copied out
    if (layout_ == BagImageLayout::Cartesian) {
        if (pixels.rows != meta_.image_size_px)
            return skip("wrong image size", fmt::format("image is {}x{}, the first was {}x{}", pixels.cols,
                                                        pixels.rows, meta_.image_size_px, meta_.image_size_px));
        frame.image = std::move(pixels);
        counters_.read();
        return frame;
    }
    OxfordPolarScan scan;
    try {
        scan = decode_oxford_polar(pixels, frame.origin, polar_options_.polar);
    } catch (const InputError& e) {
        return skip("malformed scan", detail_of(e));
    }
    const OxfordScanGrid::Counts counts = grid_->convert(scan, frame);
    count_conversion(counters_, counts);
    return frame;
}

SourceCounters RosbagSource::counters() const { return counters_.snapshot(); }

std::string RosbagSource::describe() const {
    if (layout_ == BagImageLayout::Cartesian)
        return fmt::format("ROS bag {} topic {} ({} Cartesian images, {}x{} px at {} m/px)", path_.string(), topic_,
                           message_count_, meta_.image_size_px, meta_.image_size_px, meta_.resolution_m_per_px);
    const PolarGeometry& p = grid_->polar();
    return fmt::format("ROS bag {} topic {} ({} Navtech polar scans, {} spokes x {} bins at {} m/bin -> {}x{} px at "
                       "{:.4f} m/px)",
                       path_.string(), topic_, message_count_, p.spokes, p.samples, p.range_step_m,
                       meta_.image_size_px, meta_.image_size_px, meta_.resolution_m_per_px);
}

}  // namespace lodestar::io
