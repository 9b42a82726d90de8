// libFuzzer target: the configuration YAML (io/config_io.hpp, parse_config_yaml).
// Any text is either refused with InputError or read into a Config that survives a write/read round trip.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "io/config_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace lodestar;
    const std::string text(reinterpret_cast<const char*>(data), size);
    Config config;
    try {
        config = io::parse_config_yaml(text, "fuzz.yaml", Config{});
    } catch (const io::InputError&) {
        return 0;
    }
    // What was read is written losslessly and reads back to the same configuration.
    const std::string yaml = io::config_to_yaml(config);
    const Config again = io::parse_config_yaml(yaml, "round-trip.yaml", Config{});
    LODESTAR_FUZZ_CHECK(io::config_to_yaml(again) == yaml);
    return 0;
}
