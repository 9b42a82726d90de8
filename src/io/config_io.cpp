#include "io/config_io.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <type_traits>

#include "io/outputs/atomic_file.hpp"

namespace lodestar::io {

namespace {

int line_of(const YAML::Node& node) { return node.Mark().line + 1; }

std::string scalar_text(const YAML::Node& node) { return node.IsScalar() ? node.Scalar() : std::string(); }

struct Reader {
    std::string origin;
    // section -> key -> node, filled from the document; entries are erased as fields consume them.
    std::map<std::string, std::map<std::string, YAML::Node>> nodes;

    template <class T>
    void operator()(const std::string& section, const std::string& key, T& field) {
        auto s = nodes.find(section);
        if (s == nodes.end()) return;
        auto k = s->second.find(key);
        if (k == s->second.end()) return;
        const YAML::Node node = k->second;
        s->second.erase(k);
        const std::string name = section.empty() ? key : section + "." + key;
        const std::string where = fmt::format("{}:{}: {}", origin, line_of(node), name);
        if (!node.IsScalar()) throw InputError(fmt::format("{}: expected a single value", where));
        const std::string text = node.Scalar();
        try {
            if constexpr (std::is_same_v<T, bool>) {
                field = node.as<bool>();
            } else if constexpr (std::is_same_v<T, int>) {
                field = node.as<int>();
            } else if constexpr (std::is_same_v<T, double>) {
                field = node.as<double>();
                if (!std::isfinite(field)) throw InputError(fmt::format("{}: '{}' is not finite", where, text));
            } else if constexpr (std::is_same_v<T, std::string>) {
                field = text;
            } else if constexpr (std::is_same_v<T, FeatureMode>) {
                field = parse_feature_mode(text);
            } else if constexpr (std::is_same_v<T, CostType>) {
                field = parse_cost_type(text);
            } else if constexpr (std::is_same_v<T, LossType>) {
                field = parse_loss_type(text);
            } else if constexpr (std::is_same_v<T, SolverType>) {
                field = parse_solver_type(text);
            } else if constexpr (std::is_same_v<T, ContourRcs>) {
                field = parse_contour_rcs(text);
            } else if constexpr (std::is_same_v<T, PlaceDescriptorKind>) {
                field = parse_place_descriptor_kind(text);
            } else {
                static_assert(sizeof(T) == 0, "config field type without a YAML reader");
            }
        } catch (const YAML::Exception&) {
            const char* type = std::is_same_v<T, bool> ? "true or false"
                               : std::is_same_v<T, int> ? "an integer"
                                                        : "a number";
            throw InputError(fmt::format("{}: '{}' is not {}", where, text, type));
        } catch (const std::invalid_argument& e) {
            throw InputError(fmt::format("{}: {}", where, e.what()));
        }
    }
};

struct Writer {
    std::string out;
    std::string section;

    template <class T>
    void operator()(const std::string& s, const std::string& key, const T& field) {
        if (s != section) {
            section = s;
            fmt::format_to(std::back_inserter(out), "{}:\n", s);
        }
        const char* indent = s.empty() ? "" : "  ";
        std::string value;
        if constexpr (std::is_same_v<T, bool>) {
            value = field ? "true" : "false";
        } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, double>) {
            value = fmt::format("{}", field);
        } else if constexpr (std::is_same_v<T, std::string>) {
            YAML::Emitter e;
            e << YAML::DoubleQuoted << field;
            value = e.c_str();
        } else {
            value = to_string(field);
            if (value.find_first_of("+:#") != std::string::npos) value = "\"" + value + "\"";
        }
        fmt::format_to(std::back_inserter(out), "{}{}: {}\n", indent, key, value);
    }
};

}  // namespace

Config parse_config_yaml(const std::string& yaml_text, const std::string& origin, const Config& base) {
    YAML::Node root;
    try {
        root = YAML::Load(yaml_text);
    } catch (const YAML::Exception& e) {
        throw InputError(fmt::format("{}:{}: not valid YAML: {}", origin, e.mark.line + 1, e.msg));
    }
    Config config = base;
    if (root.IsNull()) return config;
    if (!root.IsMap()) throw InputError(fmt::format("{}:{}: expected a mapping of sections", origin, line_of(root)));

    // The known sections and keys, from the one field list.
    std::map<std::string, std::set<std::string>> known;
    visit_config_fields(config, [&](const std::string& s, const std::string& k, auto&) { known[s].insert(k); });

    Reader reader{origin, {}};
    for (const auto& item : root) {
        const std::string key = scalar_text(item.first);
        const int line = line_of(item.first);
        if (known[""].count(key)) {
            reader.nodes[""][key] = item.second;
            continue;
        }
        auto section = known.find(key);
        if (section == known.end() || key.empty()) {
            std::string names;
            for (const auto& [s, keys] : known) {
                if (s.empty()) {
                    for (const auto& k : keys) names += (names.empty() ? "" : ", ") + k;
                } else {
                    names += (names.empty() ? "" : ", ") + s;
                }
            }
            throw InputError(fmt::format("{}:{}: unknown key '{}' (expected {})", origin, line, key, names));
        }
        if (item.second.IsNull()) continue;
        if (!item.second.IsMap())
            throw InputError(fmt::format("{}:{}: {}: expected a mapping of keys", origin, line, key));
        for (const auto& sub : item.second) {
            const std::string sub_key = scalar_text(sub.first);
            if (!section->second.count(sub_key)) {
                std::string names;
                for (const auto& k : section->second) names += (names.empty() ? "" : ", ") + k;
                throw InputError(fmt::format("{}:{}: unknown key '{}.{}' (expected one of {})", origin,
                                             line_of(sub.first), key, sub_key, names));
            }
            if (reader.nodes[key].count(sub_key))
                throw InputError(fmt::format("{}:{}: {}.{} given twice", origin, line_of(sub.first), key, sub_key));
            reader.nodes[key][sub_key] = sub.second;
        }
    }
    visit_config_fields(config, reader);
    return config;
}

Config load_config_yaml(const std::filesystem::path& path, const Config& base) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open configuration file", path.string()));
    std::ostringstream ss;
    ss << in.rdbuf();
    return parse_config_yaml(ss.str(), path.string(), base);
}

std::string config_to_yaml(const Config& config) {
    Writer writer;
    writer.out = "# lodestar configuration (metres, degrees; 0 = auto from the image resolution)\n";
    visit_config_fields(config, writer);
    return writer.out;
}

void save_config_yaml(const std::filesystem::path& path, const Config& config) {
    write_file_atomic(path, config_to_yaml(config));
}

}  // namespace lodestar::io
