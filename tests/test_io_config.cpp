// Configuration YAML: every field round-trips, keys override a base, bad keys and types are refused,
// the shipped config/*.yaml files match the presets.
#include <doctest/doctest.h>
#include <fmt/format.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "io/outputs/atomic_file.hpp"
#include "io/config_io.hpp"
#include "test_support.hpp"

using lodestar::test::error_of;

using namespace lodestar;
using namespace lodestar::io;
namespace fs = std::filesystem;

namespace {

/// Number of members of an aggregate without nested aggregates or strings (counts how many initialisers fit).
struct AnyField {
    template <class T>
    operator T() const;
};
template <class T, class... A>
constexpr std::size_t field_count() {
    if constexpr (requires { T{A{}..., AnyField{}}; })
        return field_count<T, A..., AnyField>();
    else
        return sizeof...(A);
}

/// Size of a struct with these members in this order (standard layout rules).
template <class... M>
constexpr std::size_t layout_size() {
    std::size_t offset = 0, align = 1;
    ((offset = (offset + alignof(M) - 1) / alignof(M) * alignof(M) + sizeof(M), align = std::max(align, alignof(M))),
     ...);
    return (offset + align - 1) / align * align;
}

/// Every field as text ("section.key=value"), doubles in shortest round-trip form.
std::vector<std::string> flatten(const Config& c) {
    std::vector<std::string> out;
    visit_config_fields(c, [&](const std::string& s, const std::string& k, const auto& v) {
        using T = std::decay_t<decltype(v)>;
        std::string value;
        if constexpr (std::is_same_v<T, std::string>)
            value = v;
        else if constexpr (std::is_enum_v<T>)
            value = to_string(v);
        else
            value = fmt::format("{}", v);
        out.push_back(s + "." + k + "=" + value);
    });
    return out;
}

/// Changes every field away from its default.
Config mutated(Config c) {
    int i = 0;
    visit_config_fields(c, [&](const std::string&, const std::string&, auto& v) {
        using T = std::decay_t<decltype(v)>;
        ++i;
        if constexpr (std::is_same_v<T, bool>)
            v = !v;
        else if constexpr (std::is_same_v<T, int>)
            v = v + 7 + i;
        else if constexpr (std::is_same_v<T, double>)
            v = v * 1.37 + 0.1 * i + 1e-9;
        else if constexpr (std::is_same_v<T, std::string>)
            v = "custom preset: with \"quotes\" # and a hash";
        else if constexpr (std::is_same_v<T, FeatureMode>)
            v = v == FeatureMode::KNearest ? FeatureMode::Contour : FeatureMode::KNearest;
        else if constexpr (std::is_same_v<T, CostType>)
            v = v == CostType::PointToDistribution ? CostType::PointToPoint : CostType::PointToDistribution;
        else if constexpr (std::is_same_v<T, LossType>)
            v = v == LossType::Huber ? LossType::None : LossType::Huber;
    });
    return c;
}

std::size_t fields_in(const std::string& section) {
    std::size_t n = 0;
    const Config c;
    visit_config_fields(c, [&](const std::string& s, const std::string&, const auto&) { n += s == section; });
    return n;
}

}  // namespace

TEST_CASE("the YAML field list covers every field of the configuration") {
    CHECK(fields_in("descriptor") == field_count<DescriptorConfig>());
    CHECK(fields_in("features") == field_count<FeatureConfig>());
    CHECK(fields_in("overlap") == field_count<OverlapConfig>());
    CHECK(fields_in("surface") == field_count<SurfaceConfig>());
    CHECK(fields_in("registration") == field_count<RegistrationConfig>());
    CHECK(fields_in("pipeline") == field_count<PipelineConfig>());
    CHECK(fields_in("") == 1);  // preset
    // Loop closure: its own fields in loop_closure, its four stage parts in their own sections.
    CHECK(fields_in("loop_closure") + 4 == field_count<LoopClosureConfig>());
    CHECK(fields_in("place_descriptor") == field_count<PlaceDescriptorConfig>());
    CHECK(fields_in("place_database") == field_count<PlaceDatabaseConfig>());
    CHECK(fields_in("loop_verification") == field_count<LoopVerificationConfig>());
    CHECK(fields_in("pose_graph") == field_count<PoseGraphConfig>());
    constexpr std::size_t loop_closure_size =
        layout_size<bool, double, double, double, double, double, PlaceDescriptorConfig, PlaceDatabaseConfig,
                    LoopVerificationConfig, PoseGraphConfig>();
    CHECK_MESSAGE(sizeof(LoopClosureConfig) == loop_closure_size, "LoopClosureConfig has a member config_io does not know");
    // Config itself: preset + the seven sections above (a new section needs a new line here and in config_io.hpp).
    constexpr std::size_t known_size = layout_size<std::string, DescriptorConfig, FeatureConfig, OverlapConfig,
                                                   SurfaceConfig, RegistrationConfig, PipelineConfig,
                                                   LoopClosureConfig>();
    CHECK_MESSAGE(sizeof(Config) == known_size, "Config has a member that config_io does not know");
}

TEST_CASE("configuration round trip: save, load, every field equal") {
    test::ScratchDir scratch("config-roundtrip");
    for (const char* preset : {"simulator", "pohang", "oxford"}) {
        for (bool mutate : {false, true}) {
            const Config c = mutate ? mutated(preset_config(preset)) : preset_config(preset);
            const fs::path p = scratch.path / fmt::format("{}-{}.yaml", preset, mutate);
            save_config_yaml(p, c);
            const Config back = load_config_yaml(p, Config{});
            CHECK(flatten(back) == flatten(c));
            // Loaded onto a different base, every key still wins.
            CHECK(flatten(load_config_yaml(p, mutated(mutated(Config{})))) == flatten(c));
        }
    }
    CHECK(flatten(mutated(Config{})) != flatten(Config{}));
}

TEST_CASE("keys override the base, absent keys keep it") {
    const Config base = preset_config("pohang");
    const Config c = parse_config_yaml(
        "# partial\nfeatures:\n  k: 99\n  mode: kstrongest\nregistration:\n  cost: p2d\n  max_speed_m_s: 12.5\n"
        "descriptor:\n  enabled: false\n",
        "partial.yaml", base);
    CHECK(c.features.k == 99);
    CHECK(c.features.mode == FeatureMode::KStrongest);
    CHECK(c.registration.cost == CostType::PointToDistribution);
    CHECK(c.registration.max_speed_m_s == 12.5);
    CHECK_FALSE(c.descriptor.enabled);
    CHECK(c.overlap.enabled == base.overlap.enabled);
    CHECK(c.preset == "pohang");
    CHECK(c.registration.loss == base.registration.loss);
    CHECK(flatten(parse_config_yaml("", "empty.yaml", base)) == flatten(base));
    CHECK(flatten(parse_config_yaml("surface:\n", "empty-section.yaml", base)) == flatten(base));
}

TEST_CASE("unknown keys and wrong types are refused, naming file, line and key") {
    const Config base;
    auto err = [&](const std::string& text) { return error_of([&] { parse_config_yaml(text, "c.yaml", base); }); };
    CHECK(err("featurs:\n  k: 3\n").find("c.yaml:1: unknown key 'featurs'") != std::string::npos);
    CHECK(err("features:\n  k: 3\n  kk: 4\n").find("c.yaml:3: unknown key 'features.kk'") != std::string::npos);
    CHECK(err("features:\n  k: many\n").find("c.yaml:2: features.k: 'many' is not an integer") != std::string::npos);
    CHECK(err("features:\n  k: 3.5\n").find("features.k") != std::string::npos);
    CHECK(err("overlap:\n  enabled: maybe\n").find("c.yaml:2: overlap.enabled: 'maybe' is not true or false") !=
          std::string::npos);
    CHECK(err("surface:\n  radius_m: [1, 2]\n").find("c.yaml:2: surface.radius_m: expected a single value") !=
          std::string::npos);
    CHECK(err("surface:\n  radius_m: .nan\n").find("surface.radius_m") != std::string::npos);
    CHECK(err("registration:\n  loss: tukey\n").find("c.yaml:2: registration.loss: unknown loss 'tukey'") !=
          std::string::npos);
    CHECK(err("features: 3\n").find("c.yaml:1: features: expected a mapping") != std::string::npos);
    CHECK(err("features:\n  k: [1\n").find("c.yaml:") != std::string::npos);
    CHECK(err("- a\n- b\n").find("expected a mapping") != std::string::npos);
    CHECK(error_of([&] { load_config_yaml("/nonexistent/x.yaml", base); }).find("/nonexistent/x.yaml") !=
          std::string::npos);
}

TEST_CASE("enums are written as their to_string names") {
    Config c;
    c.features.mode = FeatureMode::ContourKNearest;
    const std::string yaml = config_to_yaml(c);
    CHECK(yaml.find("mode: \"contour+knearest\"") != std::string::npos);
    CHECK(yaml.find("cost: p2l") != std::string::npos);
    CHECK(yaml.find("loss: cauchy") != std::string::npos);
}

TEST_CASE("shipped config/*.yaml are the presets") {
    // Set LODESTAR_REGENERATE_CONFIG=1 to rewrite them from the presets after changing config.hpp.
    const bool regenerate = std::getenv("LODESTAR_REGENERATE_CONFIG") != nullptr;
    for (const char* preset : {"simulator", "pohang", "oxford"}) {
        const fs::path p = fs::path(LODESTAR_SOURCE_DIR) / "config" / (std::string(preset) + ".yaml");
        const Config expected = preset_config(preset);
        if (regenerate) save_config_yaml(p, expected);
        REQUIRE_MESSAGE(fs::exists(p), p.string());
        std::ifstream in(p);
        std::stringstream text;
        text << in.rdbuf();
        CHECK_MESSAGE(text.str() == config_to_yaml(expected),
                      p.string() << " is stale; run with LODESTAR_REGENERATE_CONFIG=1");
        CHECK(flatten(load_config_yaml(p, Config{})) == flatten(expected));
    }
}
