#include "io/frame_source.hpp"

#include <fmt/format.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "io/formats/png_decode.hpp"

namespace lodestar::io {

void SourceCounterBook::read() {
    std::lock_guard lock(mutex_);
    counters_.frames_read += 1;
}

void SourceCounterBook::skip(SourceFrame& frame, const std::string& reason, const std::string& detail) {
    frame.error = detail;
    std::lock_guard lock(mutex_);
    counters_.skipped[reason] += 1;
}

void SourceCounterBook::record(SourceFrame& frame, const std::string& skip_reason) {
    if (skip_reason.empty())
        read();
    else
        skip(frame, skip_reason, skip_reason);
}

void SourceCounterBook::add_other(const std::string& key, std::uint64_t count) {
    if (count == 0) return;
    std::lock_guard lock(mutex_);
    counters_.other[key] += count;
}

SourceCounters SourceCounterBook::snapshot() const {
    std::lock_guard lock(mutex_);
    return counters_;
}

RadarFrame decode_source_frame(SourceFrame&& in) {
    RadarFrame out;
    out.seq = in.seq;
    out.source_index = in.source_index;
    out.stamp_s = in.stamp_s;
    out.meta = in.meta;
    out.azimuth_times = std::move(in.azimuth_times);
    out.heading_rad = in.heading_rad;
    out.origin = std::move(in.origin);
    if (!in.error.empty()) throw InputError(fmt::format("{}: {}", out.origin, in.error));
    if (!in.encoded.empty()) {
        // The header first: decoding a hostile image could otherwise claim gigabytes before any check.
        const auto header = parse_png_header(in.encoded.data(), in.encoded.size());
        if (!header) throw InputError(fmt::format("{}: not a readable PNG image (no PNG header)", out.origin));
        if (header->colour_type != 0 || header->bit_depth != 8)
            throw InputError(fmt::format("{}: image is not 8-bit single-channel (PNG bit depth {}, colour type {})",
                                         out.origin, header->bit_depth, header->colour_type));
        if (header->width != header->height)
            throw InputError(fmt::format("{}: image is {}x{}, expected square", out.origin, header->width,
                                         header->height));
        if (out.meta.image_size_px > 0 && header->width != out.meta.image_size_px)
            throw InputError(fmt::format("{}: image is {}x{}, metadata says {}x{}", out.origin, header->width,
                                         header->height, out.meta.image_size_px, out.meta.image_size_px));
        if (header->width <= 0 || header->width > kMaxImageSizePx)
            throw InputError(fmt::format("{}: image is {}x{}, outside 1..{} pixels a side", out.origin,
                                         header->width, header->height, kMaxImageSizePx));
        // The fast decoder takes the well-formed 8-bit grey files; anything else (or damaged) goes to OpenCV,
        // which gives the image or the error it always gave (io/formats/png_decode.hpp).
        std::optional<cv::Mat> fast = decode_png_grey8(in.encoded.data(), in.encoded.size(), kMaxImageSizePx);
        cv::Mat image;
        if (fast) {
            image = std::move(*fast);
        } else {
            if (const auto damaged = png_chunk_layout_error(in.encoded.data(), in.encoded.size()))
                throw InputError(fmt::format("{}: {}", out.origin, *damaged));
            cv::Mat buffer(1, static_cast<int>(in.encoded.size()), CV_8UC1, in.encoded.data());
            try {
                image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
            } catch (const cv::Exception& e) {
                throw InputError(fmt::format("{}: cannot decode image: {}", out.origin, e.what()));
            }
        }
        if (image.empty()) throw InputError(fmt::format("{}: not a readable PNG image", out.origin));
        out.image = image;
    } else {
        out.image = in.image;
    }
    if (out.image.empty()) throw InputError(fmt::format("{}: no image data", out.origin));
    if (out.image.type() != CV_8UC1)
        throw InputError(fmt::format("{}: image is not 8-bit single-channel (OpenCV type {})", out.origin,
                                     out.image.type()));
    if (out.image.rows != out.image.cols)
        throw InputError(fmt::format("{}: image is {}x{}, expected square", out.origin, out.image.cols,
                                     out.image.rows));
    if (out.meta.image_size_px > 0 && out.image.rows != out.meta.image_size_px)
        throw InputError(fmt::format("{}: image is {}x{}, metadata says {}x{}", out.origin, out.image.cols,
                                     out.image.rows, out.meta.image_size_px, out.meta.image_size_px));
    if (out.meta.image_size_px == 0) out.meta.image_size_px = out.image.rows;
    return out;
}

std::string read_encoded_image(const std::filesystem::path& path, std::vector<std::uint8_t>& encoded) {
    encoded.clear();
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        std::error_code exists_ec;
        return std::filesystem::exists(path, exists_ec) ? "cannot read file" : "file not found";
    }
    in.seekg(0, std::ios::end);
    const auto size = in.tellg();
    in.seekg(0);
    if (size < 0) return "cannot read file";
    encoded.resize(static_cast<std::size_t>(size));
    if (!in.read(reinterpret_cast<char*>(encoded.data()), size)) {
        encoded.clear();
        return "cannot read file";
    }
    return {};
}

}  // namespace lodestar::io
