// The fast PNG decoder (io/formats/png_decode.hpp): byte-identical to cv::imdecode on every file it accepts, every row
// filter and chunk layout covered; every file it does not understand refused, so the caller falls back to OpenCV.
#include <doctest/doctest.h>
#include <fmt/format.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "io/frame_source.hpp"
#include "io/formats/png_decode.hpp"
#include "test_support.hpp"

using namespace lodestar;
using namespace lodestar::io;
namespace fs = std::filesystem;

namespace {

/// A sparse radar-like image: mostly zeros, blobs and speckle of random intensities.
cv::Mat sparse_image(int rows, int cols, unsigned seed) {
    std::mt19937 rng(seed);
    cv::Mat img = cv::Mat::zeros(rows, cols, CV_8UC1);
    std::uniform_int_distribution<int> value(1, 255), row(0, rows - 1), col(0, cols - 1);
    for (int i = 0; i < rows * cols / 20; ++i) img.at<std::uint8_t>(row(rng), col(rng)) = static_cast<std::uint8_t>(value(rng));
    for (int b = 0; b < 6; ++b)
        cv::circle(img, {col(rng), row(rng)}, 1 + b * 2, cv::Scalar(value(rng)), cv::FILLED);
    return img;
}

void put_be32(std::vector<std::uint8_t>& out, std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<std::uint8_t>(v >> s));
}

void put_chunk(std::vector<std::uint8_t>& out, const char* type, const std::vector<std::uint8_t>& body) {
    put_be32(out, static_cast<std::uint32_t>(body.size()));
    const std::size_t start = out.size();
    out.insert(out.end(), type, type + 4);
    out.insert(out.end(), body.begin(), body.end());
    put_be32(out, static_cast<std::uint32_t>(crc32(0, out.data() + start, static_cast<uInt>(out.size() - start))));
}

int paeth(int a, int b, int c) {
    const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
    return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

/// How the hand-made encoder lays out a file.
struct Layout {
    int filter_offset = 0;              ///< row r uses filter (r + filter_offset) % 5 ...
    int fixed_filter = -1;              ///< ... or this one on every row (0..4)
    std::size_t idat_chunk_bytes = 0;   ///< split of the zlib stream into IDAT chunks (0: one chunk)
    int zlib_level = 6;
    bool text_chunk = false;            ///< a tEXt chunk before the image data
    std::uint8_t colour_type = 0;
    std::uint8_t interlace = 0;
};

/// An 8-bit grey PNG of `img` written by hand (PNG specification, sections 5, 9 and 10), with every row filter.
std::vector<std::uint8_t> encode_png(const cv::Mat& img, const Layout& layout) {
    const int w = img.cols, h = img.rows;
    std::vector<std::uint8_t> raw;
    raw.reserve(static_cast<std::size_t>(w + 1) * h);
    for (int r = 0; r < h; ++r) {
        const int filter = layout.fixed_filter >= 0 ? layout.fixed_filter : (r + layout.filter_offset) % 5;
        raw.push_back(static_cast<std::uint8_t>(filter));
        const std::uint8_t* cur = img.ptr<std::uint8_t>(r);
        const std::uint8_t* up = r > 0 ? img.ptr<std::uint8_t>(r - 1) : nullptr;
        for (int c = 0; c < w; ++c) {
            const int x = cur[c], a = c > 0 ? cur[c - 1] : 0, b = up ? up[c] : 0, cc = (up && c > 0) ? up[c - 1] : 0;
            int predicted = 0;
            switch (filter) {
                case 1: predicted = a; break;
                case 2: predicted = b; break;
                case 3: predicted = (a + b) / 2; break;
                case 4: predicted = paeth(a, b, cc); break;
                default: break;
            }
            raw.push_back(static_cast<std::uint8_t>(x - predicted));
        }
    }
    uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
    std::vector<std::uint8_t> packed(packed_size);
    REQUIRE(compress2(packed.data(), &packed_size, raw.data(), static_cast<uLong>(raw.size()), layout.zlib_level) == Z_OK);
    packed.resize(packed_size);

    std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    std::vector<std::uint8_t> ihdr;
    put_be32(ihdr, static_cast<std::uint32_t>(w));
    put_be32(ihdr, static_cast<std::uint32_t>(h));
    ihdr.insert(ihdr.end(), {8, layout.colour_type, 0, 0, layout.interlace});
    put_chunk(png, "IHDR", ihdr);
    if (layout.text_chunk) {
        const std::string text = "Comment\0lodestar test";
        put_chunk(png, "tEXt", std::vector<std::uint8_t>(text.begin(), text.end()));
    }
    const std::size_t step = layout.idat_chunk_bytes > 0 ? layout.idat_chunk_bytes : packed.size();
    for (std::size_t at = 0; at < packed.size(); at += step)
        put_chunk(png, "IDAT",
                  std::vector<std::uint8_t>(packed.begin() + static_cast<long>(at),
                                            packed.begin() + static_cast<long>(std::min(at + step, packed.size()))));
    put_chunk(png, "IEND", {});
    return png;
}

cv::Mat opencv_decode(const std::vector<std::uint8_t>& png) {
    return cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8UC1, const_cast<std::uint8_t*>(png.data())),
                        cv::IMREAD_UNCHANGED);
}

bool identical(const cv::Mat& a, const cv::Mat& b) {
    return a.type() == b.type() && a.size() == b.size() && cv::countNonZero(a != b) == 0;
}

std::vector<std::uint8_t> read_file(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(fs::file_size(p)));
    f.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return bytes;
}

}  // namespace

TEST_CASE("png_decode: every row filter, chunk split and size decodes byte-identical to cv::imdecode") {
    int checked = 0;
    for (const cv::Size size : {cv::Size(1, 1), cv::Size(15, 3), cv::Size(16, 16), cv::Size(17, 9), cv::Size(64, 64),
                                cv::Size(257, 31)}) {
        for (int offset = 0; offset < 5; ++offset) {
            Layout layout;
            layout.filter_offset = offset;
            layout.idat_chunk_bytes = offset == 0 ? 0 : static_cast<std::size_t>(offset * 7);
            layout.zlib_level = offset * 2;  // 0 = stored blocks
            layout.text_chunk = offset % 2 == 1;
            const cv::Mat img = sparse_image(size.height, size.width, static_cast<unsigned>(100 * offset + size.width));
            const std::vector<std::uint8_t> png = encode_png(img, layout);
            const cv::Mat reference = opencv_decode(png);
            REQUIRE(identical(reference, img));  // the hand-made file is a valid PNG of the image
            const std::optional<cv::Mat> fast = decode_png_grey8(png.data(), png.size(), 4096);
            REQUIRE(fast.has_value());
            CHECK(fast->isContinuous());
            CHECK(identical(*fast, reference));
            ++checked;
        }
    }
    // Random (incompressible) pixels through each single filter: wraps of the modulo-256 sums everywhere.
    cv::Mat noise(40, 100, CV_8UC1);
    cv::RNG(7).fill(noise, cv::RNG::UNIFORM, 0, 256);
    for (int filter = 0; filter < 5; ++filter) {
        Layout layout;
        layout.fixed_filter = filter;
        const std::vector<std::uint8_t> png = encode_png(noise, layout);
        const std::optional<cv::Mat> fast = decode_png_grey8(png.data(), png.size(), 4096);
        REQUIRE(fast.has_value());
        CHECK(identical(*fast, opencv_decode(png)));
        ++checked;
    }
    CHECK(checked == 35);
}

TEST_CASE("png_decode: OpenCV's own files (all compression levels and strategies) decode byte-identical") {
    const cv::Mat img = sparse_image(300, 300, 11);
    for (int level = 0; level <= 9; level += 3) {
        for (int strategy : {cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
                             cv::IMWRITE_PNG_STRATEGY_RLE, cv::IMWRITE_PNG_STRATEGY_FIXED}) {
            std::vector<std::uint8_t> png;
            REQUIRE(cv::imencode(".png", img, png, {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy}));
            const std::optional<cv::Mat> fast = decode_png_grey8(png.data(), png.size(), 4096);
            REQUIRE(fast.has_value());
            CHECK(identical(*fast, opencv_decode(png)));
        }
    }
}

TEST_CASE("png_decode: files it does not understand are refused (the caller falls back to OpenCV)") {
    const cv::Mat img = sparse_image(32, 32, 3);
    const std::vector<std::uint8_t> good = encode_png(img, Layout{});
    REQUIRE(decode_png_grey8(good.data(), good.size(), 4096).has_value());
    auto refused = [](const std::vector<std::uint8_t>& png, int max_side = 4096) {
        return !decode_png_grey8(png.data(), png.size(), max_side).has_value();
    };
    CHECK(refused({}));
    CHECK(refused(std::vector<std::uint8_t>(good.begin(), good.begin() + 8)));
    CHECK(refused(good, 31));  // larger than the caller allows
    for (std::size_t cut : {std::size_t{20}, good.size() / 2, good.size() - 1}) {
        INFO("truncated at " << cut);
        CHECK(refused(std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<long>(cut))));
    }
    {
        std::vector<std::uint8_t> bad_crc = good;
        bad_crc[40] ^= 0x01;  // inside the IDAT data: its CRC no longer matches
        CHECK(refused(bad_crc));
    }
    Layout rgb;
    rgb.colour_type = 2;
    CHECK(refused(encode_png(img, rgb)));
    Layout interlaced;
    interlaced.interlace = 1;
    CHECK(refused(encode_png(img, interlaced)));
    {
        // An ancillary chunk that could change the pixels (tRNS) sends the file to OpenCV.
        std::vector<std::uint8_t> with_trns(good.begin(), good.begin() + 33);  // signature + IHDR
        put_chunk(with_trns, "tRNS", {0, 0});
        with_trns.insert(with_trns.end(), good.begin() + 33, good.end());
        CHECK(refused(with_trns));
    }
    {
        // An IDAT stream that inflates to fewer bytes than the image needs.
        const cv::Mat taller = sparse_image(33, 32, 3);
        std::vector<std::uint8_t> short_stream = encode_png(img, Layout{});
        const std::vector<std::uint8_t> tall = encode_png(taller, Layout{});
        // IHDR of the taller image (its CRC included) over the shorter stream.
        std::copy(tall.begin() + 8, tall.begin() + 33, short_stream.begin() + 8);
        CHECK(refused(short_stream));
    }
    {
        // A filter byte outside 0..4 in the (valid, CRC-correct) stream.
        cv::Mat one_row(1, 4, CV_8UC1, cv::Scalar(9));
        std::vector<std::uint8_t> raw = {5, 1, 2, 3, 4};
        uLongf n = compressBound(5);
        std::vector<std::uint8_t> packed(n);
        REQUIRE(compress2(packed.data(), &n, raw.data(), 5, 6) == Z_OK);
        packed.resize(n);
        std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
        std::vector<std::uint8_t> ihdr;
        put_be32(ihdr, 4);
        put_be32(ihdr, 1);
        ihdr.insert(ihdr.end(), {8, 0, 0, 0, 0});
        put_chunk(png, "IHDR", ihdr);
        put_chunk(png, "IDAT", packed);
        put_chunk(png, "IEND", {});
        CHECK(refused(png));
    }
}

TEST_CASE("png_decode: decode_source_frame gives the same image as OpenCV on a refused file and the same error") {
    // A file the fast path refuses (a private ancillary chunk, which libpng skips) still decodes, through
    // OpenCV, to the same image.
    const cv::Mat img = sparse_image(48, 48, 5);
    const std::vector<std::uint8_t> good = encode_png(img, Layout{});
    std::vector<std::uint8_t> private_chunk(good.begin(), good.begin() + 33);
    put_chunk(private_chunk, "loDe", {1, 2, 3});
    private_chunk.insert(private_chunk.end(), good.begin() + 33, good.end());
    REQUIRE_FALSE(decode_png_grey8(private_chunk.data(), private_chunk.size(), 4096).has_value());
    SourceFrame source;
    source.origin = "frame.png";
    source.encoded = private_chunk;
    const RadarFrame frame = decode_source_frame(std::move(source));
    CHECK(identical(frame.image, img));
    SourceFrame broken;
    broken.origin = "broken.png";
    broken.encoded.assign(good.begin(), good.begin() + static_cast<long>(good.size() / 2));
    const std::string error = test::error_of([&] { (void)decode_source_frame(std::move(broken)); });
    CHECK(error.find("broken.png") == 0);
}

TEST_CASE("png_decode: a chunk that claims more bytes than the file holds is refused before any decoder") {
    // libpng allocates a chunk's declared length before reading it: 1.16 GB for the 1.3 kB file the fuzzer found
    // (tests/fuzz/regressions/png_frame). The layout check refuses it, naming the chunk.
    const cv::Mat img = sparse_image(40, 40, 9);
    const std::vector<std::uint8_t> good = encode_png(img, Layout{});
    CHECK_FALSE(png_chunk_layout_error(good.data(), good.size()).has_value());
    {
        std::vector<std::uint8_t> with_text(good.begin(), good.begin() + 33);  // signature + IHDR
        put_chunk(with_text, "zTXt", {'C', 'o', 'm', 'm', 'e', 'n', 't', 0, 0, 0x78, 0x9C, 0x03, 0, 0, 0, 0, 1});
        with_text.insert(with_text.end(), good.begin() + 33, good.end());
        CHECK_FALSE(png_chunk_layout_error(with_text.data(), with_text.size()).has_value());
        CHECK(identical(decode_source_frame(SourceFrame{.origin = "text.png", .encoded = with_text}).image, img));
        for (const std::uint32_t claimed : {0x45000225u, 0x7FFFFFFFu, 0xFFFFFFF0u,
                                            static_cast<std::uint32_t>(with_text.size())}) {
            INFO("claimed length " << claimed);
            std::vector<std::uint8_t> lying = with_text;
            lying[33] = static_cast<std::uint8_t>(claimed >> 24);
            lying[34] = static_cast<std::uint8_t>(claimed >> 16);
            lying[35] = static_cast<std::uint8_t>(claimed >> 8);
            lying[36] = static_cast<std::uint8_t>(claimed);
            const auto why = png_chunk_layout_error(lying.data(), lying.size());
            REQUIRE(why.has_value());
            CHECK(why->find("chunk 'zTXt' at byte 33") != std::string::npos);
            const std::string error = test::error_of(
                [&] { (void)decode_source_frame(SourceFrame{.origin = "lying.png", .encoded = lying}); });
            CHECK(error.find("lying.png: not a readable PNG (truncated or damaged): chunk 'zTXt'") == 0);
        }
    }
    // A file cut inside its last chunk is refused the same way; one cut between whole chunks is left to the
    // decoder (it has no IEND, and OpenCV says so).
    const std::size_t iend_at = good.size() - 12;
    CHECK(png_chunk_layout_error(good.data(), iend_at - 1).has_value());
    CHECK_FALSE(png_chunk_layout_error(good.data(), iend_at).has_value());
}

TEST_CASE("png_decode: the real sequences decode byte-identical to cv::imdecode") {
    const fs::path root = test::data_dir() / "external-sim";
    if (!fs::exists(root)) {
        MESSAGE("skipped: no external-sim data under " << root.string() << " (set LODESTAR_DATA_DIR)");
        return;
    }
    const std::size_t per_sequence = test::sanitized_build() ? 2 : 8;
    int checked = 0;
    for (const auto& sequence : fs::directory_iterator(root)) {
        const fs::path images = sequence.path() / "radar" / "images";
        if (!fs::is_directory(images)) continue;
        std::vector<fs::path> files;
        for (const auto& f : fs::directory_iterator(images))
            if (f.path().extension() == ".png") files.push_back(f.path());
        std::sort(files.begin(), files.end());
        const std::size_t stride = std::max<std::size_t>(1, files.size() / per_sequence);
        for (std::size_t i = 0; i < files.size(); i += stride) {
            const std::vector<std::uint8_t> png = read_file(files[i]);
            const std::optional<cv::Mat> fast = decode_png_grey8(png.data(), png.size(), kMaxImageSizePx);
            INFO(files[i].string());
            REQUIRE(fast.has_value());
            CHECK(identical(*fast, opencv_decode(png)));
            ++checked;
        }
    }
    MESSAGE(checked << " real images compared");
    CHECK(checked > 0);
}
