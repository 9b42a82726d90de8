#pragma once
// Helpers shared by the libFuzzer targets (run by scripts/fuzz.sh; targets listed in docs/reliability.md).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

namespace lodestar::fuzz {

/// Aborts (a crash libFuzzer records, with the input) when an invariant of a parser's result does not hold.
#define LODESTAR_FUZZ_CHECK(condition)                                                                         \
    do {                                                                                                       \
        if (!(condition)) {                                                                                    \
            std::fprintf(stderr, "fuzz invariant failed: %s (%s:%d)\n", #condition, __FILE__, __LINE__);        \
            std::abort();                                                                                      \
        }                                                                                                      \
    } while (0)

/// CRC-32 as PNG chunks use it (IEEE 802.3).
inline std::uint32_t png_crc32(const std::uint8_t* data, std::size_t size) {
    std::uint32_t c = 0xFFFFFFFFu;
    for (std::size_t i = 0; i < size; ++i) {
        c ^= data[i];
        for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xFFFFFFFFu;
}

/// Rewrites the CRC of every complete chunk of a PNG byte string, so that mutated chunk contents reach the
/// decoder instead of stopping at libpng's checksum test. Bytes that are not a PNG are left as they are.
inline void fix_png_crcs(std::vector<std::uint8_t>& png) {
    static const std::uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    if (png.size() < 8 || !std::equal(signature, signature + 8, png.begin())) return;
    std::size_t at = 8;
    while (at + 12 <= png.size()) {
        const std::uint32_t length = (std::uint32_t(png[at]) << 24) | (std::uint32_t(png[at + 1]) << 16) |
                                     (std::uint32_t(png[at + 2]) << 8) | png[at + 3];
        if (length > png.size() - at - 12) return;
        const std::uint32_t crc = png_crc32(png.data() + at + 4, 4 + length);
        const std::size_t c = at + 8 + length;
        png[c] = static_cast<std::uint8_t>(crc >> 24);
        png[c + 1] = static_cast<std::uint8_t>(crc >> 16);
        png[c + 2] = static_cast<std::uint8_t>(crc >> 8);
        png[c + 3] = static_cast<std::uint8_t>(crc);
        at = c + 4;
    }
}

}  // namespace lodestar::fuzz
