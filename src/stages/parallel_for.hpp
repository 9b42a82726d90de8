#pragma once
// Data parallelism inside a stage without tying the stage to a threading library: a stage splits its loop into
// fixed chunks and hands them to a ParallelFor, which the pipeline backs with its thread pool (src/graph) and
// which runs them serially by default (tests, tools, a pipeline of one thread).
//
// The chunks are fixed by the element count and the grain alone, never by the number of threads, and a stage
// only uses ParallelFor for loops whose every element writes its own result: so a stage gives the same answer,
// bit for bit, serially, in parallel and with any thread count.
#include <cstddef>
#include <functional>
#include <utility>

namespace lodestar {

class ParallelFor {
public:
    /// The body of one chunk: the elements [begin, end).
    using Body = std::function<void(std::size_t begin, std::size_t end)>;
    /// Runs run_chunk(c) for every chunk c in [0, chunks), in any order, possibly concurrently, and returns when
    /// all have run. An exception from a chunk must reach the caller.
    using Executor = std::function<void(std::size_t chunks, const std::function<void(std::size_t chunk)>& run_chunk)>;

    /// Serial: every chunk on the calling thread, in order.
    ParallelFor() = default;
    explicit ParallelFor(Executor executor) : executor_(std::move(executor)) {}

    /// body(begin, end) over the chunks [c * grain, min((c + 1) * grain, count)) of [0, count).
    void operator()(std::size_t count, std::size_t grain, const Body& body) const {
        if (count == 0) return;
        if (grain == 0) grain = 1;
        const std::size_t chunks = (count + grain - 1) / grain;
        const auto run_chunk = [&](std::size_t c) {
            const std::size_t begin = c * grain;
            body(begin, begin + grain < count ? begin + grain : count);
        };
        if (!executor_ || chunks == 1) {
            for (std::size_t c = 0; c < chunks; ++c) run_chunk(c);
            return;
        }
        executor_(chunks, run_chunk);
    }

private:
    Executor executor_;
};

}  // namespace lodestar
