#pragma once
// A fast decoder for the one PNG layout radar images come in: 8-bit greyscale, not interlaced.
//
// OpenCV's cv::imdecode (libpng + zlib) spends ~5 ms on a 1024 px radar image; most of it is zlib's inflate
// and libpng's row-by-row machinery. This decoder inflates the concatenated IDAT data in one call of libdeflate
// (whole-buffer inflate, several times faster than zlib's streaming one) straight into the image's own buffer
// and reverses the row filters in place (PNG specification, section 9: None, Sub, Up, Average, Paeth; Sub, the
// filter OpenCV writes at low compression levels, as a 16-byte prefix sum).
//
// It returns nothing for any file it does not fully understand: another colour type or bit depth, interlacing,
// a chunk that could change the pixels (tRNS, PLTE, gAMA, sBIT, ...; only tEXt, zTXt, iTXt, tIME and pHYs are
// passed over), a CRC or Adler-32 mismatch, a short or over-long image stream, trailing data, a bad filter
// byte, a missing IEND. The caller then decodes with cv::imdecode, so every input gives exactly the image (or
// the error) it gave before; on the files it accepts the pixels are byte-identical to cv::imdecode's
// (tests/test_io_png_decode.cpp, and the differential fuzz target tests/fuzz/fuzz_png_frame.cpp).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <opencv2/core.hpp>

namespace lodestar::io {

/// The header fields of a PNG image, read from its first 26 bytes (signature and IHDR) without decoding it.
struct PngHeader {
    int width = 0;
    int height = 0;
    int bit_depth = 0;
    int colour_type = 0;  ///< 0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA
};
/// Parses the PNG signature and IHDR chunk at the start of `data`; nothing when `data` does not start with
/// them (or a dimension does not fit an int).
std::optional<PngHeader> parse_png_header(const std::uint8_t* data, std::size_t size);

/// Walks the chunks of a PNG file from its signature up to IEND without decoding any, and says what is wrong
/// when a chunk claims more bytes than the file holds after it (a length over 2^31 - 1 included): libpng would
/// allocate the claimed length before reading, up to 2 GiB for a file of a few hundred bytes. Nothing when every
/// chunk fits; a file that ends without IEND after whole chunks is left to the decoder. Call it before handing
/// a file to cv::imdecode; decode_png_grey8 applies the same bound itself.
std::optional<std::string> png_chunk_layout_error(const std::uint8_t* data, std::size_t size);

/// The image of a well-formed 8-bit greyscale, non-interlaced PNG file (CV_8UC1, continuous); nothing for any
/// other or damaged file (decode those with cv::imdecode). `max_side_px` bounds width and height (nothing beyond
/// it), so a hostile header cannot claim more memory than the caller allows.
std::optional<cv::Mat> decode_png_grey8(const std::uint8_t* data, std::size_t size, int max_side_px);

}  // namespace lodestar::io
