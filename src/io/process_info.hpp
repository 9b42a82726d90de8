#pragma once
#include <cstdint>

namespace lodestar::io {
/// Peak resident set size of this process so far, bytes (VmHWM), or 0 where unknown.
std::uint64_t peak_rss_bytes();
/// Current resident set size, bytes (VmRSS), or 0 where unknown.
std::uint64_t current_rss_bytes();
/// Whether standard error is a terminal (progress bar) or not (plain lines).
bool stderr_is_terminal();
}  // namespace lodestar::io
