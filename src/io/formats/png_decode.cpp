#include "io/formats/png_decode.hpp"

#include <fmt/format.h>
#include <libdeflate.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <string_view>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace lodestar::io {

namespace {

std::uint32_t be32(const std::uint8_t* p) {
    return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | std::uint32_t(p[3]);
}

constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
constexpr std::size_t kChunkOverheadBytes = 12;  // length, type, CRC

/// How many data bytes a chunk that starts at `pos` has room for in a file of `size` bytes (its CRC included).
std::size_t chunk_room(std::size_t size, std::size_t pos) {
    return size - pos - std::min(size - pos, kChunkOverheadBytes);
}

/// Whether a chunk at `pos` that declares `length` data bytes lies within the file: the length at most 2^31 - 1
/// (PNG specification, 5.3) and its data and CRC inside the `size` bytes.
bool chunk_fits(std::size_t size, std::size_t pos, std::uint32_t length) {
    return length <= 0x7FFFFFFFu && length <= chunk_room(size, pos);
}

/// Ancillary chunks that cannot change the decoded pixels of a greyscale image (text, time, physical size).
bool is_inert_ancillary(std::string_view type) {
    return type == "tEXt" || type == "zTXt" || type == "iTXt" || type == "tIME" || type == "pHYs";
}

struct DecompressorDeleter {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

// Row filters of one byte per pixel (PNG specification, section 9.2): `in` is the filtered row, `up` the
// previous reconstructed row (nullptr on the first row, which counts as zeros), `out` the reconstructed row.

void unfilter_sub(const std::uint8_t* in, std::uint8_t* out, std::size_t width) {
    std::size_t i = 0;
#if defined(__SSE2__)
    // Prefix sum of 16 bytes in four shifted additions (modulo 256 per byte), plus the last byte so far.
    __m128i carry = _mm_setzero_si128();
    for (; i + 16 <= width; i += 16) {
        __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i));
        x = _mm_add_epi8(x, _mm_slli_si128(x, 1));
        x = _mm_add_epi8(x, _mm_slli_si128(x, 2));
        x = _mm_add_epi8(x, _mm_slli_si128(x, 4));
        x = _mm_add_epi8(x, _mm_slli_si128(x, 8));
        x = _mm_add_epi8(x, carry);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), x);
        __m128i last = _mm_srli_si128(x, 15);  // byte 0 = out[i + 15]
        last = _mm_unpacklo_epi8(last, last);
        last = _mm_shufflelo_epi16(last, 0);
        carry = _mm_shuffle_epi32(last, 0);  // every byte = out[i + 15]
    }
#endif
    std::uint8_t left = i > 0 ? out[i - 1] : 0;
    for (; i < width; ++i) {
        left = static_cast<std::uint8_t>(in[i] + left);
        out[i] = left;
    }
}

void unfilter_up(const std::uint8_t* in, const std::uint8_t* up, std::uint8_t* out, std::size_t width) {
    if (!up) {
        std::memcpy(out, in, width);
        return;
    }
    std::size_t i = 0;
#if defined(__SSE2__)
    for (; i + 16 <= width; i += 16) {
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(up + i));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), _mm_add_epi8(a, b));
    }
#endif
    for (; i < width; ++i) out[i] = static_cast<std::uint8_t>(in[i] + up[i]);
}

void unfilter_average(const std::uint8_t* in, const std::uint8_t* up, std::uint8_t* out, std::size_t width) {
    unsigned left = 0;
    for (std::size_t i = 0; i < width; ++i) {
        const unsigned above = up ? up[i] : 0u;
        left = static_cast<std::uint8_t>(in[i] + ((left + above) >> 1));
        out[i] = static_cast<std::uint8_t>(left);
    }
}

void unfilter_paeth(const std::uint8_t* in, const std::uint8_t* up, std::uint8_t* out, std::size_t width) {
    int left = 0, upper_left = 0;
    for (std::size_t i = 0; i < width; ++i) {
        const int above = up ? up[i] : 0;
        const int estimate = left + above - upper_left;
        const int pa = std::abs(estimate - left), pb = std::abs(estimate - above), pc = std::abs(estimate - upper_left);
        const int predictor = (pa <= pb && pa <= pc) ? left : (pb <= pc ? above : upper_left);
        left = static_cast<std::uint8_t>(in[i] + predictor);
        out[i] = static_cast<std::uint8_t>(left);
        upper_left = above;
    }
}

}  // namespace

std::optional<PngHeader> parse_png_header(const std::uint8_t* data, std::size_t size) {
    if (data == nullptr || size < 26) return std::nullopt;
    if (std::memcmp(data, kSignature, 8) != 0 || std::memcmp(data + 12, "IHDR", 4) != 0) return std::nullopt;
    const std::uint32_t width = be32(data + 16), height = be32(data + 20);
    constexpr auto kIntMax = static_cast<std::uint32_t>(std::numeric_limits<int>::max());
    if (width > kIntMax || height > kIntMax) return std::nullopt;
    return PngHeader{static_cast<int>(width), static_cast<int>(height), data[24], data[25]};
}

std::optional<std::string> png_chunk_layout_error(const std::uint8_t* data, std::size_t size) {
    std::size_t pos = sizeof kSignature;
    while (size >= pos + 8) {
        const std::uint32_t length = be32(data + pos);
        std::string type;
        for (std::size_t i = 4; i < 8; ++i) {
            const auto c = static_cast<char>(data[pos + i]);
            type += (c >= 0x21 && c <= 0x7E) ? c : '?';
        }
        if (!chunk_fits(size, pos, length))
            return fmt::format("not a readable PNG (truncated or damaged): chunk '{}' at byte {} claims {} bytes, "
                               "the file has room for {}",
                               type, pos, length, chunk_room(size, pos));
        if (type == "IEND") return std::nullopt;
        pos += kChunkOverheadBytes + length;
    }
    return std::nullopt;
}

std::optional<cv::Mat> decode_png_grey8(const std::uint8_t* data, std::size_t size, int max_side_px) {
    if (data == nullptr || size < 8 || std::memcmp(data, kSignature, 8) != 0) return std::nullopt;

    std::uint32_t width = 0, height = 0;
    bool seen_ihdr = false, seen_iend = false, last_was_idat = false, seen_idat = false;
    std::vector<std::uint8_t> stream;  // the IDAT chunks' data, concatenated
    std::size_t pos = 8;
    while (pos + 12 <= size) {
        const std::uint32_t length = be32(data + pos);
        if (!chunk_fits(size, pos, length)) return std::nullopt;
        const std::uint8_t* type_ptr = data + pos + 4;
        const std::uint8_t* body = data + pos + 8;
        const std::string_view type(reinterpret_cast<const char*>(type_ptr), 4);
        if (libdeflate_crc32(0, type_ptr, 4 + std::size_t{length}) != be32(body + length)) return std::nullopt;
        pos += 12 + std::size_t{length};
        if (!seen_ihdr) {
            // IHDR first: width, height, bit depth 8, colour type 0 (grey), compression 0, filter 0, no interlace.
            if (type != "IHDR" || length != 13) return std::nullopt;
            width = be32(body);
            height = be32(body + 4);
            if (width == 0 || height == 0 || width > static_cast<std::uint32_t>(max_side_px) ||
                height > static_cast<std::uint32_t>(max_side_px))
                return std::nullopt;
            if (body[8] != 8 || body[9] != 0 || body[10] != 0 || body[11] != 0 || body[12] != 0) return std::nullopt;
            seen_ihdr = true;
            continue;
        }
        if (type == "IDAT") {
            if (seen_idat && !last_was_idat) return std::nullopt;  // IDAT chunks must be consecutive
            stream.insert(stream.end(), body, body + length);
            seen_idat = last_was_idat = true;
            continue;
        }
        last_was_idat = false;
        if (type == "IEND") {
            seen_iend = true;
            break;
        }
        if (!is_inert_ancillary(type)) return std::nullopt;
    }
    if (!seen_iend || !seen_idat) return std::nullopt;

    const std::size_t row_bytes = std::size_t{width} + 1;  // the filter byte, then the pixels
    const std::size_t raw_bytes = row_bytes * height;
    // Deflate expands at most ~1032:1: a stream too short for the image is refused before any allocation.
    if (stream.size() * 1032 + 1024 < raw_bytes) return std::nullopt;
    std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> inflater(libdeflate_alloc_decompressor());
    if (!inflater) return std::nullopt;
    // The inflated rows go to a buffer each thread keeps (up to 16 MiB, a 4096 px image): a fresh megabyte per
    // frame would be fresh pages from the kernel, whose faults cost more than the inflate on a virtual machine.
    constexpr std::size_t kKeptBufferBytes = std::size_t{16} << 20;
    thread_local std::vector<std::uint8_t> kept;
    std::vector<std::uint8_t> once;
    std::vector<std::uint8_t>& buffer = raw_bytes <= kKeptBufferBytes ? kept : once;
    if (buffer.size() < raw_bytes) buffer.resize(raw_bytes);
    std::uint8_t* const raw = buffer.data();
    std::size_t used_in = 0, produced = 0;
    if (libdeflate_zlib_decompress_ex(inflater.get(), stream.data(), stream.size(), raw, raw_bytes, &used_in,
                                      &produced) != LIBDEFLATE_SUCCESS ||
        used_in != stream.size() || produced != raw_bytes)
        return std::nullopt;

    cv::Mat image(static_cast<int>(height), static_cast<int>(width), CV_8UC1);
    for (std::uint32_t r = 0; r < height; ++r) {
        const std::uint8_t* in = raw + std::size_t{r} * row_bytes;
        const std::uint8_t* up = r > 0 ? image.ptr<std::uint8_t>(static_cast<int>(r) - 1) : nullptr;
        std::uint8_t* out = image.ptr<std::uint8_t>(static_cast<int>(r));
        switch (in[0]) {
            case 0: std::memcpy(out, in + 1, width); break;
            case 1: unfilter_sub(in + 1, out, width); break;
            case 2: unfilter_up(in + 1, up, out, width); break;
            case 3: unfilter_average(in + 1, up, out, width); break;
            case 4: unfilter_paeth(in + 1, up, out, width); break;
            default: return std::nullopt;  // not a PNG filter type
        }
    }
    return image;
}

}  // namespace lodestar::io
