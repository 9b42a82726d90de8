#include "io/frame_source.hpp"

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>

namespace lodestar::io {

RadarFrame decode_source_frame(SourceFrame&& in) {
    RadarFrame out;
    out.seq = in.seq;
    out.source_index = in.source_index;
    out.stamp_s = in.stamp_s;
    out.meta = in.meta;
    out.azimuth_times = std::move(in.azimuth_times);
    out.origin = std::move(in.origin);
    if (!in.error.empty()) throw InputError(fmt::format("{}: {}", out.origin, in.error));
    if (!in.encoded.empty()) {
        cv::Mat buffer(1, static_cast<int>(in.encoded.size()), CV_8UC1, in.encoded.data());
        cv::Mat image;
        try {
            image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
        } catch (const cv::Exception& e) {
            throw InputError(fmt::format("{}: cannot decode image: {}", out.origin, e.what()));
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

}  // namespace lodestar::io
