#pragma once
// Waypoints from a CSV file (trajectory.waypoints_csv): one waypoint per row, x,y,z in
// metres and, with `trajectory.yaw: waypoints`, a fourth column with the yaw in degrees.
// An optional header row, blank lines and lines starting with '#' are skipped. Errors name
// the CSV file, its line and the column of the bad field.

#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "config/config_loader.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config {

// `text` is the file's content, `file` its name for diagnostics, `key` the config key that
// named it. `with_yaw`: the yaw column is required; otherwise it is refused.
Result<formation::WaypointsSegment, std::vector<Diagnostic>> parse_waypoints_csv(
    std::string_view text, std::string_view file, bool with_yaw, std::string_view key);

}  // namespace flockd::config
