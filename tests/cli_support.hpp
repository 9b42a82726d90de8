#pragma once
// Runs the built `lodestar` binary as a user would, for the tests of the command line.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace lodestar::test {

struct CliResult {
    int status = -1;  ///< exit status, -1 when the process did not exit normally (a signal)
    std::string output;
};

enum class CliOutput { both_streams, stderr_only };

/// Runs `lodestar ARGS` (ARGS as a shell would split them); `output` holds what `which` selects.
inline CliResult run_lodestar(const std::string& args, CliOutput which = CliOutput::both_streams) {
    const std::string binary = std::string(LODESTAR_BINARY_DIR) + "/bin/lodestar";
    const char* redirect = which == CliOutput::both_streams ? " 2>&1" : " 2>&1 >/dev/null";
    CliResult result;
    FILE* pipe = ::popen((binary + " " + args + redirect).c_str(), "r");
    REQUIRE(pipe != nullptr);
    char buffer[4096];
    while (std::fgets(buffer, sizeof buffer, pipe)) result.output += buffer;
    const int raw = ::pclose(pipe);
    result.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    return result;
}

}  // namespace lodestar::test
