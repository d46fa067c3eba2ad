#pragma once
// YAML -> FlightConfig. Parses the file, applies --set overrides to the tree, then checks
// every key against the schema and the cross-key rules (formation feasibility for the number
// of drones, a buildable trajectory, ...). All errors are collected and returned together,
// each as `file:line:col: key.path: reason`, before anything is opened. The only I/O is
// reading the config file and a waypoint CSV it names. The schema and every range are in
// docs/configuration.md and config/examples/reference.yaml.

#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "config/flight_config.hpp"

namespace flockd::config {

// sysexits.h EX_CONFIG: what flockd exits with when the config does not validate.
inline constexpr int kConfigErrorExit = 78;

struct Diagnostic {
  std::string file;  // config file, CSV file, or "--set key.path=value" for an override
  int line = 0;      // 1-based; 0 when the error is about the file as a whole
  int column = 0;    // 1-based
  std::string key;   // key path such as drones[1].uri; empty for YAML syntax errors
  std::string reason;

  // "file:line:col: key: reason" (the key part is left out when empty, line:col when 0).
  std::string to_string() const;
  bool operator==(const Diagnostic&) const = default;
};

// One diagnostic per line, in order.
std::string to_string(const std::vector<Diagnostic>& diagnostics);

// --set key.path=value. `path` as written (drones[0].name or drones.0.name); `value` is
// parsed as YAML when applied, so it can be a scalar, [a, b] or {k: v}.
struct Override {
  std::string path;
  std::string value;
  bool operator==(const Override&) const = default;
};

// Checks the syntax of the path (not whether it names a key; load_config does that).
Result<Override, std::string> parse_override(std::string_view arg);

using LoadResult = Result<FlightConfig, std::vector<Diagnostic>>;

// Relative paths inside the file (trajectory.waypoints_csv) are taken from the file's folder.
LoadResult load_config(const std::string& path, const std::vector<Override>& overrides = {});

// `name` is used in diagnostics and as FlightConfig::source; relative paths inside the text
// are taken from name's folder (the working directory if it has none).
LoadResult load_config_from_string(std::string_view yaml, std::string_view name,
                                   const std::vector<Override>& overrides = {});

// Every key with its effective value, in the schema's order and units (degrees), as YAML
// that load_config_from_string reads back into an equal FlightConfig.
std::string print_config(const FlightConfig& config);

}  // namespace flockd::config
