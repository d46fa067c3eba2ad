// Every number of a config is bounded, so that nothing computed from a config that loads can
// be infinite, NaN or huge; a value outside its bound is a diagnostic at its line and column.

#include <doctest/doctest.h>

#include <string>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

const std::string kCrashInput =
    std::string(FLOCKD_SOURCE_DIR) + "/tests/fuzz/corpus/fuzz_config/crash-waypoint-1e17.yaml";

TEST_CASE("the fuzzer's crash input (a waypoint at y = 1e17) is refused at its line and column") {
  // flockd --check-config aborted on it with std::length_error (exit 134). Line 28 of the
  // file is "    - [6, 99999999999999995, 1.0]": the y coordinate starts at column 11.
  auto r = load_config(kCrashInput);
  REQUIRE_FALSE(r.has_value());
  INFO(to_string(r.error()));
  CHECK(r.error().size() == 1);
  CHECK(has_diagnostic(r.error(), kCrashInput, 28, 11, "trajectory.waypoints[3][1]",
                       "must be in [-1000, 1000], got 1e+17"));
}

TEST_CASE("positions everywhere are bounded to [-1000, 1000] m") {
  struct Case {
    const char* legend;
    std::string yaml;
    int line, column;
    const char* key;
  };
  const std::string drones = "drones:\n  - {name: cf1, uri: radio://0/80/2M/E7E7E7E701";
  const std::vector<Case> cases = {
      {"initial_position",
       drones + ", initial_position: [0, 1001, 0]}\n" +
           "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n",
       2, 72, "drones[0].initial_position[1]"},
      {"trajectory.start",
       drones + "}\ntrajectory:\n  start: [-2000, 0, 1]\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n", 4,
       11, "trajectory.start[0]"},
      {"a line's end", drones + "}\ntrajectory:\n  segments:\n    - line: {to: [0, 0, 5000]}\n", 5,
       25, "trajectory.segments[0].line.to[2]"},
      {"a waypoint's yaw",
       drones + "}\ntrajectory:\n  yaw: waypoints\n  waypoints: [[0, 0, 1, 0], [5, 0, 1, 4000]]\n",
       5, 39, "trajectory.waypoints[1][3]"},
  };
  for (const auto& c : cases) {
    CAPTURE(c.legend);
    const auto errors = load_errors(c.yaml);
    INFO(to_string(errors));
    CHECK(has_diagnostic(errors, "test.yaml", c.line, c.column, c.key, "must be in ["));
  }
}

TEST_CASE("speeds and rates have a floor: a crawl that would never end is refused") {
  const auto errors = load_errors(std::string(kMinimal) + "  max_speed: 1e-300\n");
  CHECK(has_diagnostic(errors, "test.yaml", 10, 14, "trajectory.max_speed",
                       "must be in [0.01, 10], got 1e-300"));
  const auto jerk = load_errors(std::string(kMinimal) + "  max_jerk: 1e-9\n");
  CHECK(has_diagnostic(jerk, "test.yaml", 10, 13, "trajectory.max_jerk",
                       "must be 0 (4 * max_accel) or in [0.1, 500], got 1e-09"));
}

TEST_CASE("a trajectory longer than 1800 s is refused at the trajectory's key") {
  // Two holds of 1000 s: each in range, together too long for the knot table.
  const std::string yaml = std::string(kMinimal.substr(0, kMinimal.find("trajectory:"))) +
                           "trajectory:\n  segments:\n    - hold: 1000\n    - hold: 1000\n";
  const auto errors = load_errors(yaml);
  INFO(to_string(errors));
  CHECK(has_diagnostic(errors, "test.yaml", 8, 1, "trajectory", "longer than 1800 s"));
}

TEST_CASE("lists are bounded: more than 100 drones are refused") {
  std::string yaml = "drones:\n";
  for (int i = 0; i < 101; ++i) {
    char line[96];
    std::snprintf(line, sizeof line, "  - {name: cf%d, uri: radio://0/80/2M/E7E7E7E7%02X}\n", i, i);
    yaml += line;
  }
  yaml += "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n";
  const auto errors = load_errors(yaml);
  CHECK(has_diagnostic(errors, "test.yaml", 2, 3, "drones", "has 101 items, at most 100"));
}

}  // namespace
}  // namespace flockd::config::test
