#pragma once
// --set key.path=value: the key path grammar and applying overrides to the YAML tree before
// it is validated, so an overridden value goes through exactly the checks a file value does.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/result.hpp"
#include "config/config_loader.hpp"
#include "config/yaml_reader.hpp"

namespace flockd::config {

// a.b[0].c or a.b.0.c: names, and indices into sequences.
struct KeyPath {
  std::vector<std::variant<std::string, std::size_t>> parts;
  std::string to_string() const;  // canonical: a.b[0].c
};
Result<KeyPath, std::string> parse_key_path(std::string_view text);

// "--set path=value", as the user typed it, for diagnostics.
std::string override_label(const Override& o);

// Applies the overrides in order (a later one wins). A path whose first part is not one of
// `sections`, that crosses a scalar, or that indexes past the end of a sequence is reported
// and skipped; so is a value that is not valid YAML. Each applied override is recorded in
// `sink` so that errors in the value it set point at it.
void apply_overrides(YAML::Node& root, const std::vector<Override>& overrides,
                     std::span<const std::string> sections, DiagnosticSink& sink);

}  // namespace flockd::config
