// firmware_params at the top level, per drone type and per drone: precedence, the Mellinger
// default for full-state setpoints, the errors with their places, printing and --set.

#include <doctest/doctest.h>

#include <fstream>
#include <sstream>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

// The minimal config's three drones, cf2 of type heavy, with parameters at every level.
constexpr std::string_view kLevels = R"(firmware_params:
  stabilizer.estimator: 2
  ctrlMel.kp_xy: 0.4
  locSrv.extPosStdDev: 0.001
drone_types:
  heavy:
    firmware_params:
      ctrlMel.kp_xy: 0.6
      ctrlMel.mass: 0.04
drones:
  - name: cf1
    uri: radio://0/80/2M/E7E7E7E701
  - name: cf2
    uri: radio://0/80/2M/E7E7E7E702
    type: heavy
    firmware_params:
      ctrlMel.mass: 0.045
      stabilizer.controller: 1
  - name: cf3
    uri: radio://0/80/2M/E7E7E7E703
    firmware_params: {locSrv.extPosStdDev: 0.002}
trajectory:
  waypoints: [[0, 0, 1], [5, 0, 1]]
)";

using P = EffectiveParam;
constexpr auto kAll = ParamSource::all;
constexpr auto kType = ParamSource::type;
constexpr auto kDrone = ParamSource::drone;
constexpr auto kDefault = ParamSource::full_state_default;

TEST_CASE("firmware_params: the drone's over its type's over the top level's") {
  const FlightConfig c = load_ok(kLevels);
  REQUIRE(c.drone_types.size() == 1);
  CHECK(c.drone_types[0].name == "heavy");
  CHECK(c.drones[1].type == "heavy");
  CHECK(c.drones[0].type.empty());
  // cf1: the top level's, and Mellinger since full_state is the default setpoint.
  CHECK(effective_firmware_params(c, 0) == std::vector<P>{{"stabilizer.estimator", 2, kAll},
                                                          {"ctrlMel.kp_xy", 0.4, kAll},
                                                          {"locSrv.extPosStdDev", 0.001, kAll},
                                                          {"stabilizer.controller", 2, kDefault}});
  // cf2: heavy replaces kp_xy and adds mass; the drone replaces mass and sets the PID, so
  // no default.
  CHECK(effective_firmware_params(c, 1) == std::vector<P>{{"stabilizer.estimator", 2, kAll},
                                                          {"ctrlMel.kp_xy", 0.6, kType},
                                                          {"locSrv.extPosStdDev", 0.001, kAll},
                                                          {"ctrlMel.mass", 0.045, kDrone},
                                                          {"stabilizer.controller", 1, kDrone}});
  // cf3: its own std dev.
  CHECK(effective_firmware_params(c, 2) == std::vector<P>{{"stabilizer.estimator", 2, kAll},
                                                          {"ctrlMel.kp_xy", 0.4, kAll},
                                                          {"locSrv.extPosStdDev", 0.002, kDrone},
                                                          {"stabilizer.controller", 2, kDefault}});
}

TEST_CASE("firmware_params: Mellinger only for full-state setpoints and only when none is set") {
  // Nothing set anywhere, full_state (the default): every drone gets controller 2.
  const FlightConfig plain = load_ok(kMinimal);
  CHECK(plain.firmware_params.empty());
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(effective_firmware_params(plain, i) ==
          std::vector<P>{{"stabilizer.controller", 2, kDefault}});
  }
  // Position setpoints: nothing is written.
  const FlightConfig position = load_ok(kMinimal, sets({"stream.setpoint=position"}));
  CHECK(effective_firmware_params(position, 0).empty());
  // Given at the top level (even 0, auto select): that one, for every drone.
  const FlightConfig given =
      load_ok(kMinimal, sets({"firmware_params={stabilizer.controller: 0}"}));
  CHECK(effective_firmware_params(given, 2) == std::vector<P>{{"stabilizer.controller", 0, kAll}});
}

TEST_CASE("initial_yaw: kalman.initialYaw and a re-init, unless the config sets the yaw") {
  // 90 degrees is pi/2 rad; nothing for a drone at 0 (the filter's own default).
  const FlightConfig c = load_ok(kMinimal, sets({"drones[1].initial_yaw=90"}));
  CHECK(effective_firmware_params(c, 0) == std::vector<P>{{"stabilizer.controller", 2, kDefault}});
  const auto p = effective_firmware_params(c, 1);
  REQUIRE(p.size() == 3);
  CHECK(p[0] == P{"stabilizer.controller", 2, kDefault});
  CHECK(p[1].name == "kalman.initialYaw");
  CHECK(p[1].value == doctest::Approx(1.5707963267948966).epsilon(1e-15));
  CHECK(p[1].source == ParamSource::initial_yaw);
  CHECK(p[2] == P{"kalman.resetEstimation", 1, ParamSource::initial_yaw});
  // Given by the config: that value, and no re-init of flockd's.
  const FlightConfig given = load_ok(
      kMinimal,
      sets({"drones[1].initial_yaw=90", "drones[1].firmware_params={kalman.initialYaw: 1}"}));
  CHECK(effective_firmware_params(given, 1) ==
        std::vector<P>{{"kalman.initialYaw", 1, kDrone}, {"stabilizer.controller", 2, kDefault}});
}

TEST_CASE("firmware_params: Crazyswarm2's group maps read as group.name") {
  const FlightConfig c = load_ok(std::string("firmware_params:\n  stabilizer: {estimator: 2, "
                                             "controller: 3}\n  locSrv.extQuatStdDev: 0.05\n") +
                                 std::string(kMinimal));
  CHECK(c.firmware_params == std::vector<FirmwareParam>{{"stabilizer.estimator", 2},
                                                        {"stabilizer.controller", 3},
                                                        {"locSrv.extQuatStdDev", 0.05}});
  // So a --set can reach one parameter.
  const FlightConfig s = load_ok(kLevels, sets({"firmware_params.stabilizer.controller=4",
                                                "drones[0].firmware_params.ctrlMel.mass=0.03"}));
  CHECK(s.firmware_params.back() == FirmwareParam{"stabilizer.controller", 4});
  CHECK(s.drones[0].firmware_params == std::vector<FirmwareParam>{{"ctrlMel.mass", 0.03}});
}

TEST_CASE("firmware_params: errors at their file:line:col") {
  struct Bad {
    const char* legend;
    std::string yaml;
    int line, column;
    const char* key;
    const char* reason;
  };
  const std::vector<Bad> cases = {
      {"a name without a dot", "firmware_params:\n  controller: 2\n", 2, 3,
       "firmware_params.controller", "a firmware parameter is group.name"},
      {"two dots", "firmware_params:\n  a.b.c: 2\n", 2, 3, "firmware_params.a.b.c",
       "got \"a.b.c\""},
      {"a sequence value", "firmware_params:\n  stabilizer.controller: [2]\n", 2, 26,
       "firmware_params.stabilizer.controller", "expected a number, got a sequence"},
      {"a map value", "firmware_params:\n  stabilizer.controller: {a: 1}\n", 2, 26,
       "firmware_params.stabilizer.controller", "expected a number, got a map"},
      {"a string value", "firmware_params:\n  stabilizer.controller: mellinger\n", 2, 26,
       "firmware_params.stabilizer.controller", "expected a number, got \"mellinger\""},
      {"a group map's entry not a number", "firmware_params:\n  stabilizer: {controller: x}\n", 2,
       28, "firmware_params.stabilizer.controller", "expected a number"},
      {"given twice, flat and as a group",
       "firmware_params:\n  stabilizer.controller: 2\n  "
       "stabilizer: {controller: 1}\n",
       3, 16, "firmware_params.stabilizer.controller", "given twice (also at line 2)"},
      {"not a map", "firmware_params: [stabilizer.controller]\n", 1, 18, "firmware_params",
       "expected a map of group.name: value"},
      {"drone_types not a map", "drone_types: [heavy]\n", 1, 14, "drone_types",
       "expected a map of type names"},
      {"an unknown key in a type", "drone_types:\n  heavy:\n    firmware_param: {}\n", 3, 5,
       "drone_types.heavy.firmware_param", "unknown key (did you mean \"firmware_params\"?)"},
      {"a type's bad parameter", "drone_types:\n  heavy:\n    firmware_params: {mass: 1}\n", 3, 23,
       "drone_types.heavy.firmware_params.mass", "a firmware parameter is group.name"},
  };
  for (const auto& c : cases) {
    SUBCASE(c.legend) {
      const auto errors = load_errors(c.yaml + std::string(kMinimal));
      INFO(to_string(errors));
      CHECK(has_diagnostic(errors, "test.yaml", c.line, c.column, c.key, c.reason));
    }
  }
  SUBCASE("a drone's type that drone_types does not declare") {
    const std::string yaml =
        std::string(kLevels).replace(std::string(kLevels).find("type: heavy"), 11, "type: heavey");
    const auto errors = load_errors(yaml);
    INFO(to_string(errors));
    CHECK(has_diagnostic(errors, "test.yaml", 15, 11, "drones[1].type",
                         "unknown drone type \"heavey\" (did you mean \"heavy\"?)"));
  }
  SUBCASE("a drone's parameter") {
    const auto errors = load_errors(kMinimal, sets({"drones[2].firmware_params={pm: 1}"}));
    INFO(to_string(errors));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].key == "drones[2].firmware_params.pm");
    CHECK(errors[0].file == "--set drones[2].firmware_params={pm: 1}");
  }
  SUBCASE("a type without drone_types") {
    const auto errors = load_errors(kMinimal, sets({"drones[0].type=heavy"}));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].reason == "unknown drone type \"heavy\" (drone_types declares none)");
  }
}

TEST_CASE("firmware_params and drone_types print and read back") {
  const FlightConfig c = load_ok(kLevels);
  const std::string printed = print_config(c);
  INFO(printed);
  CHECK(printed.find("firmware_params:\n  stabilizer.estimator: 2\n  ctrlMel.kp_xy: 0.4\n") !=
        std::string::npos);
  CHECK(printed.find("drone_types:\n  \"heavy\":\n    firmware_params:\n      ctrlMel.kp_xy: "
                     "0.6\n") != std::string::npos);
  CHECK(printed.find("    type: \"heavy\"\n") != std::string::npos);
  // The Mellinger default is not a setting: it is not printed.
  CHECK(printed.find("stabilizer.controller: 2") == std::string::npos);
  auto back = load_config_from_string(printed, "printed.yaml");
  INFO(all(back));
  REQUIRE(back.has_value());
  check_same(c, *back);
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(effective_firmware_params(*back, i) == effective_firmware_params(c, i));
  }
  // Empty: printed as {}.
  const std::string minimal = print_config(load_ok(kMinimal));
  CHECK(minimal.find("\nfirmware_params: {}\ndrone_types: {}\n") != std::string::npos);
}

TEST_CASE("docs/configuration.md: the firmware parameters example loads and gives what it says") {
  std::ifstream in(std::string(FLOCKD_SOURCE_DIR) + "/docs/configuration.md");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string docs = ss.str();
  const auto section = docs.find("## Firmware parameters");
  REQUIRE(section != std::string::npos);
  const auto open = docs.find("```yaml\n", section);
  const auto close = docs.find("```", open + 8);
  REQUIRE(close != std::string::npos);
  const FlightConfig c = load_ok(docs.substr(open + 8, close - open - 8));
  // As its --check-config output in the docs says.
  CHECK(effective_firmware_params(c, 0) == std::vector<P>{{"locSrv.extPosStdDev", 0.001, kAll},
                                                          {"stabilizer.controller", 2, kDefault}});
  CHECK(effective_firmware_params(c, 1) == std::vector<P>{{"locSrv.extPosStdDev", 0.001, kAll},
                                                          {"ctrlMel.mass", 0.034, kType},
                                                          {"stabilizer.controller", 2, kDefault}});
  CHECK(effective_firmware_params(c, 2) == std::vector<P>{{"locSrv.extPosStdDev", 0.001, kAll},
                                                          {"ctrlMel.mass", 0.036, kDrone},
                                                          {"stabilizer.controller", 2, kDefault}});
  CHECK(docs.find("  cf2: locSrv.extPosStdDev = 0.001 (all), ctrlMel.mass = 0.034 (type), "
                  "stabilizer.controller = 2 (Mellinger: the default for full_state "
                  "setpoints)\n") != std::string::npos);
}

}  // namespace
}  // namespace flockd::config::test
