#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <opencv2/core/utility.hpp>

int main(int argc, char** argv) {
    // As in the lodestar binary: the flow graph is the only source of parallelism, so OpenCV runs its own
    // operations on the calling thread (its internal thread pool would oversubscribe --threads, and under
    // ThreadSanitizer its uninstrumented TBB backend would report races TSan cannot follow).
    cv::setNumThreads(0);
    doctest::Context context(argc, argv);
    return context.run();
}
