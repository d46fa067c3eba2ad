// One bad config per error class, each with the exact place and the gist of the reason.

#include <doctest/doctest.h>

#include <cstdlib>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

struct BadConfig {
  const char* legend;
  std::string yaml;
  int line;
  int column;
  const char* key;
  const char* reason;  // a substring of the reason
};

// `prefix` goes before the valid minimal config, so its line numbers are its own.
std::string with(std::string_view prefix) {
  return std::string(prefix) + std::string(kMinimal);
}

const std::string kTwoDrones = R"(drones:
  - name: cf1
    uri: radio://0/80/2M/E7E7E7E701
  - name: cf2
    uri: radio://0/80/2M/E7E7E7E702
)";
const std::string kPath = "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n";

const std::vector<BadConfig>& bad_configs() {
  static const std::vector<BadConfig> cases = {
      {"YAML syntax error, with yaml-cpp's mark", "stream: {rate_hz: 100\ndrones: []\n", 2, 7, "",
       "end of map flow not found"},
      {"unknown key, with a suggestion", with("stream:\n  rate_hx: 50\n"), 2, 3, "stream.rate_hx",
       "unknown key (did you mean \"rate_hz\"?)"},
      {"unknown section, with a suggestion", with("strem:\n  rate_hz: 50\n"), 1, 1, "strem",
       "unknown key (did you mean \"stream\"?)"},
      {"unknown key, far from any: the keys are listed", with("stream:\n  frequency: 50\n"), 2, 3,
       "stream.frequency", "expected one of: rate_hz, setpoint, lookahead_s"},
      {"duplicate key", with("stream:\n  rate_hz: 50\n  rate_hz: 60\n"), 3, 3, "stream.rate_hz",
       "duplicate key (first given at line 2)"},
      {"wrong type: a sequence for a number", with("stream:\n  rate_hz: [1, 2]\n"), 2, 12,
       "stream.rate_hz", "expected a number, got a sequence"},
      {"wrong type: a quoted number", with("stream:\n  rate_hz: \"100\"\n"), 2, 12,
       "stream.rate_hz", "expected a number, got the string \"100\""},
      {"wrong type: not a boolean", with("simulation:\n  realtime: yes please\n"), 2, 13,
       "simulation.realtime", "expected true or false, got \"yes please\""},
      {"wrong type: a section that is not a map", with("stream: 5\n"), 1, 9, "stream",
       "expected a map, got \"5\""},
      {"wrong type: an integer", with("control:\n  max_clients: 2.5\n"), 2, 16,
       "control.max_clients", "expected an integer, got \"2.5\""},
      {"out of range", with("stream:\n  rate_hz: 5000\n"), 2, 12, "stream.rate_hz",
       "must be in (0, 1000], got 5000"},
      {"out of range: d_min", with("formation:\n  d_min: 0\n"), 2, 10, "formation.d_min",
       "must be in (0, 100], got 0"},
      {"unknown enum value, with a suggestion", with("formation:\n  shape: polgon\n"), 2, 10,
       "formation.shape", "unknown value \"polgon\" (did you mean \"polygon\"?)"},
      {"unknown enum value that starts a name",
       kTwoDrones + "trajectory:\n  yaw: path\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n", 7, 8,
       "trajectory.yaw", "unknown value \"path\" (did you mean \"path_facing\"?)"},
      {"a key of another shape", with("formation:\n  shape: polygon\n  spacing: 1\n"), 3, 3,
       "formation.spacing", "does not apply to shape polygon (it is a key of line, grid, wedge)"},
      {"duplicate drone name, naming the other line",
       "drones:\n  - name: cf1\n    uri: radio://0/80/2M/E7E7E7E701\n  - name: cf1\n"
       "    uri: radio://0/80/2M/E7E7E7E702\n" +
           kPath,
       4, 11, "drones[1].name", "duplicate name \"cf1\" (also drones[0].name at line 2)"},
      {"duplicate URI, in another spelling of the same link",
       "drones:\n  - name: cf1\n    uri: radio://0/80/2M/E7E7E7E701\n  - name: cf2\n"
       "    uri: radio://0/80/2M/e7e7e7e701?safelink=0\n" +
           kPath,
       5, 10, "drones[1].uri",
       "duplicate URI: drones[0].uri at line 3 already uses this radio link"},
      {"bad URI: channel out of range",
       "drones:\n  - name: cf1\n    uri: radio://0/200/2M/E7E7E7E701\n" + kPath, 3, 10,
       "drones[0].uri", "invalid URI \"radio://0/200/2M/E7E7E7E701\": channel 200 out of range"},
      {"bad drone name", "drones:\n  - name: cf 1\n    uri: radio://0/80/2M/E7E7E7E701\n" + kPath,
       2, 11, "drones[0].name", "a name is 1 to 32 letters"},
      {"missing required key", "drones:\n  - name: cf1\n" + kPath, 2, 5, "drones[0].uri",
       "required key is missing"},
      {"missing required section", kTwoDrones, 1, 1, "trajectory", "required key is missing"},
      {"radio not declared in radios",
       "radios:\n  - {id: 0, driver: mock}\n" + kTwoDrones +
           "  - name: cf3\n    uri: radio://1/80/2M/E7E7E7E703\n" + kPath,
       9, 10, "drones[2].uri", "radio 1 is not declared in radios (declared: 0)"},
      {"radio not declared: radios left out means only radio 0",
       kTwoDrones + "  - name: cf3\n    uri: radio://2/80/2M/E7E7E7E703\n" + kPath, 7, 10,
       "drones[2].uri", "radio 2 is not declared in radios (radios is left out"},
      {"duplicate radio id", with("radios:\n  - {id: 0, driver: mock}\n  - {id: 0}\n"), 3, 10,
       "radios[1].id", "radio id 0 is declared twice (first as radios[0] at line 2)"},
      {"infeasible formation, naming the pair",
       with("formation:\n  shape: polygon\n  d_max: 1\n  d_min: 2\n"), 1, 1, "formation",
       "infeasible for 3 drones: slots 0 and 1 are 1.732 m apart, below d_min 2.000 m"},
      {"infeasible formation: too few offsets",
       with("formation:\n  shape: offsets\n  offsets: [[0, 0, 0], [1, 0, 0]]\n"), 1, 1, "formation",
       "3 drones but the offsets list has only 2 slots"},
      {"polygon without a size", with("formation:\n  d_max: null\n"), 1, 1, "formation",
       "a polygon needs radius or side when d_max is null"},
      {"bad trajectory (VcTrajectory::build)",
       kTwoDrones + "trajectory:\n  segments:\n    - line: {to: [0, 0, 1]}\n", 6, 1, "trajectory",
       "segment 0 (line): the line has no length"},
      {"trajectory: two ways to give the path",
       kTwoDrones +
           "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 1]]\n  segments:\n    - hold: 1\n",
       8, 3, "trajectory.segments",
       "give only one of waypoints, waypoints_csv and segments (trajectory.waypoints is given at "
       "line 7)"},
      {"trajectory: no path", kTwoDrones + "trajectory:\n  max_speed: 1\n", 6, 1, "trajectory",
       "needs waypoints, waypoints_csv or segments"},
      {"waypoint below the ground",
       kTwoDrones + "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 0]]\n", 7, 33,
       "trajectory.waypoints[1][2]", "z must be > 0 (above the ground), got 0"},
      {"waypoint with a yaw without yaw: waypoints",
       kTwoDrones + "trajectory:\n  waypoints: [[0, 0, 1], [5, 0, 1, 90]]\n", 7, 26,
       "trajectory.waypoints[1]",
       "a 4th element (yaw) is only used with trajectory.yaw: waypoints"},
      {"waypoint without a yaw with yaw: waypoints",
       kTwoDrones + "trajectory:\n  yaw: waypoints\n  waypoints: [[0, 0, 1, 0], [5, 0, 1]]\n", 8,
       29, "trajectory.waypoints[1]", "expected [x, y, z, yaw], got 3 elements"},
      {"unknown segment kind, with a suggestion",
       kTwoDrones + "trajectory:\n  segments:\n    - arcc: {radius: 1, angle: 90}\n", 8, 7,
       "trajectory.segments[0].arcc", "unknown segment kind (did you mean \"arc\"?)"},
      {"segment parameter out of range",
       kTwoDrones + "trajectory:\n  segments:\n    - line: {length: 3}\n    - arc: {radius: -1, "
                    "angle: 90}\n",
       9, 21, "trajectory.segments[1].arc.radius", "must be in [0.01, 100], got -1"},
      {"segment: rotate by 0", kTwoDrones + "trajectory:\n  segments:\n    - rotate: 0\n", 8, 15,
       "trajectory.segments[0].rotate", "must not be 0"},
      {"degraded_after_s >= lost_after_s",
       with("health:\n  degraded_after_s: 0.5\n  lost_after_s: 0.5\n"), 2, 21,
       "health.degraded_after_s", "must be less than lost_after_s (0.5), got 0.5"},
      {"degraded_after_s within one setpoint period",
       with("stream:\n  rate_hz: 5\nhealth:\n  degraded_after_s: 0.1\n"), 4, 21,
       "health.degraded_after_s", "must be longer than one setpoint period"},
      {"lost_after_s beyond the firmware watchdog", with("health:\n  lost_after_s: 3\n"), 2, 17,
       "health.lost_after_s", "must be in (0, 2], got 3"},
      {"a storm for wind", with("simulation:\n  wind: [8, 8, 0]\n"), 2, 9, "simulation.wind",
       "must be at most 10 m/s, got 11.3"},
      {"external positioning without a pose source", with("positioning:\n  source: external\n"), 2,
       11, "positioning.source", "external positioning needs positioning.mocap"},
      {"a mocap for drones that position themselves",
       with("positioning:\n  mocap: {listen: \"1.2.3.4:5\"}\n"), 2, 10, "positioning.mocap",
       "only used with source: external"},
      {"a mocap listening nowhere",
       with("positioning:\n  source: external\n  mocap:\n    listen: nowhere\n"), 4, 13,
       "positioning.mocap.listen", "expected address:port"},
      {"a QTM server on port 0",
       with("positioning:\n  source: external\n  mocap:\n    protocol: qualisys\n"
            "    server: \"10.0.0.5:0\"\n"),
       5, 13, "positioning.mocap.server", "little-endian RT port (22223), not a group or port 0"},
      {"a QTM stream that is neither",
       with("positioning:\n  source: external\n  mocap: {protocol: qualisys, stream: tcpp}\n"), 3,
       39, "positioning.mocap.stream", "did you mean \"tcp\"?"},
      {"single markers with attitudes",
       with("positioning:\n  source: external\n  mocap: {send: poses, tracking: single_marker}\n"),
       3, 34, "positioning.mocap.tracking", "single_marker measures no attitude"},
      {"single markers for drones that all start at the origin",
       kTwoDrones + kPath + "positioning: {source: external, mocap: {tracking: single_marker}}\n",
       4, 5, "drones[1]", "cf2's is 0 m from cf1's (at least 0.2 m)"},
      {"a critical battery level above the warning one",
       with("battery: {warning_v: 3.3, critical_v: 3.5}\n"), 1, 10, "battery",
       "critical_v (3.5) must be below warning_v (3.3)"},
      {"a type's battery levels the wrong way round",
       with("drone_types:\n  big:\n    battery: {critical_v: 3.5}\n"), 3, 14,
       "drone_types.big.battery", "critical_v (3.5) must be below warning_v (3.4)"},
      {"a battery log period too short", with("battery:\n  period_s: 0.05\n"), 2, 13,
       "battery.period_s", "must be 0 (not watched) or in [0.1, 2.5], got 0.05"},
      {"lost before stale",
       with("positioning:\n  source: external\n  mocap: {max_age_ms: 100, "
            "lost_after_ms: 50}\n"),
       3, 10, "positioning.mocap", "lost_after_ms (50) must be at least max_age_ms (100)"},
      {"two drones of one radio with the same packed id",
       "drones:\n  - name: cf1\n    uri: radio://0/80/2M/E7E7E7E701\n  - name: cf2\n"
       "    uri: radio://0/90/2M/E7E7E7E801\n" +
           kPath + "positioning: {source: external, mocap: {}}\n",
       5, 10, "drones[1].uri", "its address ends in 01 like cf1's on the same radio"},
      {"external positioning over udp:// links",
       "radios:\n  - {id: 0, driver: udp}\ndrones:\n  - name: cf1\n"
       "    uri: udp://127.0.0.1:19850\n" +
           kPath + "positioning: {source: external, mocap: {}}\n",
       5, 10, "drones[0].uri", "which a udp:// link does not know"},
      {"external positioning on the SITL firmware",
       with("positioning:\n  source: external\n  mocap: {}\nsimulation:\n  realtime: true\n  "
            "firmware: sitl\n"
            "  sitl_binary: /bin/true\n"),
       2, 11, "positioning.source", "does not reach the SITL firmware"},
      {"two drones on one rigid body",
       "drones:\n  - name: cf1\n    uri: radio://0/80/2M/E7E7E7E701\n  - name: cf2\n"
       "    uri: radio://0/80/2M/E7E7E7E702\n    mocap_name: cf1\n" +
           kPath + "positioning: {source: external, mocap: {}}\n",
       6, 17, "drones[1].mocap_name", "mocap body \"cf1\" is also cf1's"},
      {"a positioning system of no known kind", with("positioning:\n  source: vicon\n"), 2, 11,
       "positioning.source", "unknown value \"vicon\" (expected one of: onboard, external)"},
      {"a spread beyond 30 %", with("simulation:\n  motor_spread: 0.5\n"), 2, 17,
       "simulation.motor_spread", "must be in [0, 0.3], got 0.5"},
      {"min_drones above the number of drones", with("mission:\n  min_drones: 4\n"), 2, 15,
       "mission.min_drones", "must be <= the number of drones (3), got 4"},
      {"transition min_duration > max_duration",
       with("mission:\n  transition:\n    min_duration: 5\n    max_duration: 2\n"), 3, 19,
       "mission.transition.min_duration", "min_duration (5) must be <= max_duration (2)"},
      {"world-writable control socket", with("control:\n  mode: \"0666\"\n"), 2, 9, "control.mode",
       "must not let others write"},
      {"control mode not octal", with("control:\n  mode: 0x1ff\n"), 2, 9, "control.mode",
       "expected octal permission bits"},
      {"relative control socket", with("control:\n  socket: flockd.sock\n"), 2, 11,
       "control.socket", "must be an absolute path"},
      {"top level not a map", "- a\n- b\n", 1, 1, "", "expected a map, got a sequence"},
      {"a udp link without a udp radio",
       "drones:\n  - {name: a, uri: \"udp://127.0.0.1:19850\"}\n" + kPath, 2, 20, "drones[0].uri",
       "udp:// links need a radio with driver: udp"},
      {"a radio:// link on the udp radio",
       "radios:\n  - {id: 0, driver: udp}\ndrones:\n  - {name: a, uri: "
       "radio://0/80/2M/E7E7E7E701}\n" +
           kPath,
       4, 20, "drones[0].uri", "radio 0 is driver: udp, which serves only udp:// links"},
      {"a udp radio with another serial",
       "radios:\n  - {id: 0, driver: udp, serial: ABCDEF01}\n" + std::string(kMinimal), 2, 34,
       "radios[0].serial", "a udp radio's serial is UDP"},
      {"two udp radios",
       "radios:\n  - {id: 0, driver: udp}\n  - {id: 1, driver: udp}\n" + std::string(kMinimal), 3,
       5, "radios[1]", "a second udp radio"},
      {"scan channels the wrong way round", with("scan:\n  channels: [10, 5]\n"), 2, 13,
       "scan.channels", "first <= last"},
      {"an unknown scan rate", with("scan:\n  rates: [2M, 3M]\n"), 2, 15, "scan.rates[1]",
       "unknown value \"3M\""},
      {"a scan address that is not hex", with("scan:\n  addresses: [E7E7E7E7G7]\n"), 2, 15,
       "scan.addresses[0]", "a radio address is 1 to 10 hex digits"},
      {"a scan address range too wide", with("scan:\n  address_range: [E7E7E7E000, E7E7E7E7FF]\n"),
       2, 18, "scan.address_range", "spans 2048 addresses; at most 256"},
      {"a simulated drone listening for a drone nobody is",
       with("simulation:\n  listen_at: {cf9: \"radio://0/60/2M/E7E7E7E709\"}\n"), 2, 15,
       "simulation.listen_at.cf9", "no drone is named \"cf9\""},
      {"an unconfigured simulated drone where a drone listens",
       with("simulation:\n  unconfigured: [\"radio://0/80/2M/E7E7E7E702\"]\n"), 2, 18,
       "simulation.unconfigured[0]", "is where drone cf2 listens"},
      {"the real firmware on the simulated clock",
       with("simulation:\n  firmware: sitl\n  sitl_binary: /opt/cf2\n"), 2, 13,
       "simulation.firmware", "sitl needs simulation.realtime: true"},
      {"a simulated firmware tag longer than a reply holds",
       with("simulation:\n  firmware_version: \"2026.08 +1 built from a branch no one keeps\"\n"),
       2, 21, "simulation.firmware_version", "a firmware tag of 1 to 29 characters"},
      {"a live view on a name (nothing is resolved)", with("web:\n  listen: example.org:8080\n"), 2,
       11, "web.listen", "is not a numeric address"},
      {"a live view on a multicast group", with("web:\n  listen: 239.255.42.99:8080\n"), 2, 11,
       "web.listen", "a multicast group cannot serve a page"},
      {"a live view without a port", with("web:\n  listen: 127.0.0.1\n"), 2, 11, "web.listen",
       "expected address:port"},
      {"live view frames at 0 Hz", with("web:\n  rate_hz: 0\n"), 2, 12, "web.rate_hz", "[1, 50]"},
      {"a relative token file", with("web:\n  token_file: web-token\n"), 2, 15, "web.token_file",
       "must be an absolute path"},
      {"a live view key misspelt", with("web:\n  enable: true\n"), 2, 3, "web.enable",
       "unknown key"},
  };
  return cases;
}

TEST_CASE("bad configs: one per error class, each at its exact file:line:col") {
  for (const auto& c : bad_configs()) {
    SUBCASE(c.legend) {
      const auto errors = load_errors(c.yaml);
      INFO(c.legend);
      INFO(to_string(errors));
      CHECK(has_diagnostic(errors, "test.yaml", c.line, c.column, c.key, c.reason));
    }
  }
}

TEST_CASE("the real firmware without a cf2 binary, in the config or the environment") {
  ::unsetenv("FLOCKD_SITL_CF2");
  const auto errors = load_errors(with("simulation:\n  realtime: true\n  firmware: sitl\n"));
  INFO(to_string(errors));
  CHECK(has_diagnostic(errors, "test.yaml", 3, 13, "simulation.firmware",
                       "sitl needs the firmware's cf2 binary"));
  ::setenv("FLOCKD_SITL_CF2", "/opt/cf2", 1);
  const auto ok = load_ok(with("simulation:\n  realtime: true\n  firmware: sitl\n"));
  CHECK(ok.simulation.sitl_binary == "/opt/cf2");
  ::unsetenv("FLOCKD_SITL_CF2");
}

TEST_CASE("every error is reported at once, in file order") {
  const std::string yaml = R"(stream:
  rate_hz: 0
  setpont: position
drones:
  - name: cf1
    uri: radio://0/80/2M/E7E7E7E701
  - name: cf1
    uri: radio://0/80/2M/nothex
formation:
  shape: line
  spacing: 0.2
health:
  degraded_after_s: 0.6
trajectory:
  max_speed: -1
  waypoints: [[0, 0, 1], [5, 0, 1]]
)";
  const auto errors = load_errors(yaml);
  INFO(to_string(errors));
  CHECK(errors.size() == 7);
  CHECK(has_diagnostic(errors, "test.yaml", 2, 12, "stream.rate_hz", "must be in (0, 1000]"));
  CHECK(has_diagnostic(errors, "test.yaml", 3, 3, "stream.setpont", "did you mean \"setpoint\"?"));
  CHECK(has_diagnostic(errors, "test.yaml", 7, 11, "drones[1].name", "duplicate name"));
  CHECK(has_diagnostic(errors, "test.yaml", 8, 10, "drones[1].uri", "not hexadecimal"));
  CHECK(has_diagnostic(errors, "test.yaml", 9, 1, "formation",
                       "slots 0 and 1 are 0.200 m apart, below d_min 0.500 m"));
  CHECK(has_diagnostic(errors, "test.yaml", 13, 21, "health.degraded_after_s",
                       "must be less than lost_after_s (0.3)"));
  CHECK(
      has_diagnostic(errors, "test.yaml", 15, 14, "trajectory.max_speed", "must be in [0.01, 10]"));
  for (std::size_t i = 1; i < errors.size(); ++i) {
    CHECK(errors[i - 1].line <= errors[i].line);
  }
}

// mission.landing and drones[].landing_pad: pads only with landing: pads, every drone one,
// no two closer than d_min horizontally (two drones would land on each other).
const std::string kPads = R"(drones:
  - name: cf1
    uri: radio://0/80/2M/E7E7E7E701
    landing_pad: [0, 0, 0]
  - name: cf2
    uri: radio://0/80/2M/E7E7E7E702
    landing_pad: [0.3, 0.1, 0.5]
  - name: cf3
    uri: radio://0/80/2M/E7E7E7E703
trajectory:
  waypoints: [[0, 0, 1], [5, 0, 1]]
mission:
  landing: pads
)";

TEST_CASE("landing pads: closer than d_min, missing, or given without landing: pads") {
  SUBCASE("two pads 0.316 m apart horizontally (1 m in z does not help), one missing") {
    const auto errors = load_errors(kPads);
    CHECK(errors.size() == 2);
    CHECK(has_diagnostic(errors, "test.yaml", 7, 18, "drones[1].landing_pad",
                         "0.316 m from drones[0].landing_pad (at line 4) horizontally, below "
                         "formation.d_min 0.5: the two drones would land on each other"));
    CHECK(has_diagnostic(errors, "test.yaml", 8, 5, "drones[2].landing_pad",
                         "required with mission.landing: pads (mission.landing at line 13)"));
  }
  SUBCASE("pads far enough apart load, in the drones' order") {
    const auto c = load_ok(
        kPads, sets({"drones[1].landing_pad=[0.5, 0, 0]", "drones[2].landing_pad=[0, -0.5, 0.2]"}));
    CHECK(c.mission.landing == formation::LandingMode::pads);
    REQUIRE(c.drones[2].landing_pad.has_value());
    CHECK(*c.drones[2].landing_pad == formation::Vec3(0, -0.5, 0.2));
    // The bound is the formation's d_min: with 0.3, 0.316 m apart is enough.
    CHECK(load(kPads, sets({"formation.d_min=0.3", "drones[2].landing_pad=[3, 0, 0]"})));
  }
  SUBCASE("a pad without landing: pads is refused, whatever the mode") {
    for (const char* mode : {"home", "in_place"}) {
      CAPTURE(mode);
      const auto errors = load_errors(kPads, sets({std::string("mission.landing=") + mode}));
      CHECK(has_diagnostic(
          errors, "test.yaml", 4, 18, "drones[0].landing_pad",
          "only used with mission.landing: pads; mission.landing is " + std::string(mode)));
    }
    std::string no_mission = kPads.substr(0, kPads.find("mission:"));
    const auto errors = load_errors(no_mission);
    CHECK(has_diagnostic(errors, "test.yaml", 4, 18, "drones[0].landing_pad",
                         "mission.landing is home (the default), so this drone lands at its "
                         "initial_position"));
  }
  SUBCASE("an unknown mode, with a suggestion (the pads not judged against it)") {
    const auto errors = load_errors(kPads, sets({"mission.landing=homes"}));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].key == "mission.landing");
    CHECK(errors[0].reason.find("unknown value \"homes\" (did you mean \"home\"?)") !=
          std::string::npos);
  }
  SUBCASE("a pad that is not a point") {
    const auto errors = load_errors(kPads, sets({"drones[2].landing_pad=[1, 2]"}));
    bool found = false;
    for (const auto& d : errors) found = found || d.key == "drones[2].landing_pad";
    CHECK(found);
  }
}

TEST_CASE("diagnostics print as file:line:col: key: reason") {
  CHECK(Diagnostic{"a.yaml", 3, 7, "drones[1].uri", "bad"}.to_string() ==
        "a.yaml:3:7: drones[1].uri: bad");
  CHECK(Diagnostic{"a.yaml", 1, 2, "", "syntax"}.to_string() == "a.yaml:1:2: syntax");
  CHECK(Diagnostic{"a.yaml", 0, 0, "", "cannot read: No such file or directory"}.to_string() ==
        "a.yaml: cannot read: No such file or directory");
  const auto errors = load_errors(with("stream:\n  rate_hz: 5000\n"));
  CHECK(to_string(errors) == "test.yaml:2:12: stream.rate_hz: must be in (0, 1000], got 5000\n");
}

TEST_CASE("a missing file is one diagnostic and kConfigErrorExit is EX_CONFIG") {
  auto r = load_config("/nonexistent/flockd.yaml");
  REQUIRE(!r.has_value());
  REQUIRE(r.error().size() == 1);
  CHECK(r.error()[0].to_string().starts_with("/nonexistent/flockd.yaml: cannot read: "));
  CHECK(kConfigErrorExit == 78);
}

}  // namespace
}  // namespace flockd::config::test
