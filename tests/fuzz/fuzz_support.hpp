#pragma once
// Helpers shared by the libFuzzer targets (run by scripts/fuzz.sh; targets listed in docs/reliability.md).
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "model/pose.hpp"

namespace lodestar::fuzz {

/// Aborts (a crash libFuzzer records, with the input) when an invariant of a parser's result does not hold.
#define LODESTAR_FUZZ_CHECK(condition)                                                                         \
    do {                                                                                                       \
        if (!(condition)) {                                                                                    \
            std::fprintf(stderr, "fuzz invariant failed: %s (%s:%d)\n", #condition, __FILE__, __LINE__);        \
            std::abort();                                                                                      \
        }                                                                                                      \
    } while (0)

/// Every parsed trajectory: finite stamps and poses, stamps strictly increasing.
inline void check_trajectory(const Trajectory& t) {
    for (std::size_t i = 0; i < t.size(); ++i) {
        LODESTAR_FUZZ_CHECK(std::isfinite(t[i].stamp_s));
        LODESTAR_FUZZ_CHECK(std::isfinite(t[i].pose.x) && std::isfinite(t[i].pose.y) && std::isfinite(t[i].pose.yaw));
        if (i > 0) LODESTAR_FUZZ_CHECK(t[i].stamp_s > t[i - 1].stamp_s);
    }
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
        // CRC-32 (IEEE 802.3) over the chunk type and data, as PNG chunks carry it.
        const auto crc = static_cast<std::uint32_t>(
            ::crc32(::crc32(0L, Z_NULL, 0), png.data() + at + 4, static_cast<uInt>(4 + length)));
        const std::size_t c = at + 8 + length;
        png[c] = static_cast<std::uint8_t>(crc >> 24);
        png[c + 1] = static_cast<std::uint8_t>(crc >> 16);
        png[c + 2] = static_cast<std::uint8_t>(crc >> 8);
        png[c + 3] = static_cast<std::uint8_t>(crc);
        at = c + 4;
    }
}

}  // namespace lodestar::fuzz
