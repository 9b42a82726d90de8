#pragma once
// Helpers shared by the tests: where the real data sets are, and scratch directories.
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "model/frame.hpp"
#include "stages/parallel_for.hpp"

namespace lodestar::test {

/// Root of the real data (`../shared/data` beside the checkout), overridable with LODESTAR_DATA_DIR.
inline std::filesystem::path data_dir() {
    if (const char* env = std::getenv("LODESTAR_DATA_DIR")) return env;
    return LODESTAR_DEFAULT_DATA_DIR;
}

/// True in the sanitizer builds (scripts/sanitize.sh): they run several times slower, so the heaviest end-to-end
/// tests check their properties on a reduced set of cases there.
inline constexpr bool sanitized_build() { return LODESTAR_SANITIZED_BUILD != 0; }

/// True in the ThreadSanitizer build (gcc and clang define __SANITIZE_THREAD__ / have __has_feature), the slowest:
/// end-to-end tests whose threads the other tests of their file already run may check their accuracy elsewhere.
inline constexpr bool thread_sanitized_build() {
#if defined(__SANITIZE_THREAD__)
    return true;
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
    return true;
#else
    return false;
#endif
#else
    return false;
#endif
}

/// The message of the exception `fn` throws, or "" when it throws none.
inline std::string error_of(const std::function<void()>& fn) {
    try {
        fn();
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

/// Metadata of an N x N head-up image with the radar at its centre.
inline RadarMeta square_meta(int size, double resolution, ContourRcs rcs = ContourRcs::High) {
    RadarMeta m;
    m.resolution_m_per_px = resolution;
    m.center_x_px = (size - 1) / 2.0;
    m.center_y_px = (size - 1) / 2.0;
    m.image_size_px = size;
    m.contour_rcs = rcs;
    return m;
}

/// ParallelFor executors that a stage must give the same answer under, bit for bit: the chunks in reverse
/// order, and every chunk on its own std::thread at once. `calls` (if given) counts the loops handed over.
inline ParallelFor reversed_chunks(int* calls = nullptr) {
    return ParallelFor([calls](std::size_t chunks, const std::function<void(std::size_t)>& run_chunk) {
        if (calls) ++*calls;
        for (std::size_t c = chunks; c-- > 0;) run_chunk(c);
    });
}
inline ParallelFor thread_per_chunk(int* calls = nullptr) {
    return ParallelFor([calls](std::size_t chunks, const std::function<void(std::size_t)>& run_chunk) {
        if (calls) ++*calls;
        std::vector<std::thread> pool;
        for (std::size_t c = 0; c < chunks; ++c) pool.emplace_back(run_chunk, c);
        for (std::thread& t : pool) t.join();
    });
}

/// A fresh, empty scratch directory under the build tree, removed when the object dies.
struct ScratchDir {
    std::filesystem::path path;
    explicit ScratchDir(const std::string& name) {
        std::random_device rd;
        path = std::filesystem::path(LODESTAR_BINARY_DIR) / "test-scratch" /
               (name + "-" + std::to_string(rd()));
        std::filesystem::remove_all(path);
        std::filesystem::create_directories(path);
    }
    ~ScratchDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
};

}  // namespace lodestar::test
