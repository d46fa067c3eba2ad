// --set key.path=value: parsing, applying to the tree before validation, and errors that
// point at the command line rather than at a file line.

#include <doctest/doctest.h>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

TEST_CASE("parse_override splits at the first '=' and checks the path") {
  auto o = parse_override("recording.path=/tmp/a=b");
  REQUIRE(o.has_value());
  CHECK(o->path == "recording.path");
  CHECK(o->value == "/tmp/a=b");
  CHECK(parse_override("trajectory.waypoints=[[0,0,1],[5,0,1]]")->value == "[[0,0,1],[5,0,1]]");
  CHECK(parse_override("drones[0].name=cf9").has_value());
  CHECK(parse_override("drones.0.name=cf9").has_value());
  CHECK(parse_override("drones[0][1]=x").has_value());
  CHECK(parse_override("recording.path=")->value.empty());

  struct Bad {
    const char* arg;
    const char* reason;
  };
  for (const Bad& b :
       {Bad{"trajectory.max_speed", "expected key.path=value"}, Bad{"=5", "it is empty"},
        Bad{"a..b=1", "expected a key name at position 3"}, Bad{"a.=1", "it ends with '.'"},
        Bad{"drones[x].name=1", "expected an index"}, Bad{"drones[0.name=1", "missing ]"},
        Bad{"0.a=1", "must start with a section"}, Bad{"a-b=1", "unexpected '-'"}}) {
    auto r = parse_override(b.arg);
    INFO(b.arg);
    REQUIRE(!r.has_value());
    CHECK(r.error().find(b.reason) != std::string::npos);
  }
}

TEST_CASE("overrides replace values before validation") {
  SUBCASE("a scalar") {
    const auto c = load_ok(kMinimal, sets({"trajectory.max_speed=1.0"}));
    CHECK(c.trajectory.limits.max_speed == 1.0);
  }
  SUBCASE("a sequence, parsed as YAML") {
    const auto c = load_ok(kMinimal, sets({"trajectory.waypoints=[[0,0,1],[5,0,1],[5,5,1]]"}));
    REQUIRE(c.trajectory.segments.size() == 1);
    CHECK(std::get<formation::WaypointsSegment>(c.trajectory.segments[0]).points.size() == 3);
  }
  SUBCASE("an item of a sequence, in both spellings") {
    const auto c = load_ok(kMinimal, sets({"drones[0].name=cf9", "drones.1.name=cf8"}));
    CHECK(c.drones[0].name == "cf9");
    CHECK(c.drones[1].name == "cf8");
  }
  SUBCASE("a whole section, and a section the file does not have") {
    const auto c = load_ok(
        kMinimal, sets({"formation={shape: line, spacing: 0.8}", "recording.path=/tmp/flight.rec",
                        "radios=[{id: 0, driver: mock}]"}));
    CHECK(c.formation.shape.kind == formation::ShapeKind::line);
    CHECK(c.formation.shape.spacing == 0.8);
    CHECK(c.recording.path == "/tmp/flight.rec");
    REQUIRE(c.radios.size() == 1);
    CHECK(c.radios[0].driver == RadioDriver::mock);
  }
  SUBCASE("the last override of a key wins") {
    const auto c = load_ok(kMinimal, sets({"stream.rate_hz=50", "stream.rate_hz=200"}));
    CHECK(c.stream.rate_hz == 200.0);
  }
  SUBCASE("an octal mode stays octal") {
    const auto c = load_ok(kMinimal, sets({"control.mode=0640"}));
    CHECK(c.control.mode == 0640u);
  }
}

TEST_CASE("errors in an overridden value point at the --set argument") {
  struct Case {
    const char* legend;
    const char* arg;
    int line, column;
    const char* key;
    const char* reason;
  };
  const Case cases[] = {
      {"wrong type", "trajectory.max_speed=abc", 1, 1, "trajectory.max_speed",
       "expected a number, got \"abc\""},
      {"out of range", "stream.rate_hz=5000", 1, 1, "stream.rate_hz", "must be in (0, 1000]"},
      {"the column inside the value", "trajectory.waypoints=[[0,0,1],[5,0]]", 1, 10,
       "trajectory.waypoints[1]", "expected [x, y, z], got 2 elements"},
      {"inside a map value", "stream={rate_hz: 5000}", 1, 11, "stream.rate_hz",
       "must be in (0, 1000]"},
      {"unknown key created by the override", "trajectory.max_sped=1", 1, 1, "trajectory.max_sped",
       "unknown key (did you mean \"max_speed\"?)"},
      {"unknown section", "strem.rate_hz=5", 1, 1, "strem",
       "unknown section (did you mean \"stream\"?)"},
      {"past the end of a sequence", "drones[5].name=x", 1, 1, "drones[5].name",
       "drones has 3 items, so there is no [5]"},
      {"through a sequence", "trajectory.waypoints.x=1", 1, 1, "trajectory.waypoints.x",
       "trajectory.waypoints is a sequence, it has no key \"x\""},
      {"a new map where the schema wants a number", "trajectory.max_speed.x=1", 1, 1,
       "trajectory.max_speed", "expected a number, got a map"},
      {"a value that is not YAML", "stream.rate_hz=[1", 1, 1, "stream.rate_hz",
       "the value is not valid YAML"},
      {"a cross-key rule", "mission.min_drones=5", 1, 1, "mission.min_drones",
       "must be <= the number of drones (3)"},
      {"a duplicate names the file line of the other", "drones[1].name=cf1", 1, 1, "drones[1].name",
       "duplicate name \"cf1\" (also drones[0].name at line 2)"},
      {"a missing key of an item the override set", "drones[2]={name: cf4}", 1, 1, "drones[2].uri",
       "required key is missing"},
  };
  for (const auto& c : cases) {
    SUBCASE(c.legend) {
      const auto errors = load_errors(kMinimal, sets({c.arg}));
      INFO(to_string(errors));
      CHECK(
          has_diagnostic(errors, std::string("--set ") + c.arg, c.line, c.column, c.key, c.reason));
    }
  }
}

TEST_CASE("an override error reads as coming from --set") {
  const auto errors = load_errors(kMinimal, sets({"trajectory.max_speed=abc"}));
  REQUIRE(errors.size() == 1);
  CHECK(errors[0].to_string() ==
        "--set trajectory.max_speed=abc:1:1: trajectory.max_speed: expected a number, got "
        "\"abc\"");
}

TEST_CASE("a duplicate of an overridden value names the --set") {
  const auto errors = load_errors(kMinimal, sets({"drones[0].name=cf3"}));
  INFO(to_string(errors));
  CHECK(has_diagnostic(errors, "test.yaml", 6, 11, "drones[2].name",
                       "(also drones[0].name at --set drones[0].name=cf3)"));
}

TEST_CASE("an error about a whole section names the overrides inside it") {
  SUBCASE("the section is in the file") {
    const std::string yaml = "formation:\n  shape: polygon\n" + std::string(kMinimal);
    const auto errors = load_errors(yaml, sets({"formation.d_min=3", "stream.rate_hz=50"}));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].to_string().starts_with("test.yaml:1:1: formation: infeasible for 3 drones: "));
    CHECK(errors[0].reason.ends_with("(with --set formation.d_min=3)"));
  }
  SUBCASE("the override made the section: the error points at it") {
    const auto errors = load_errors(kMinimal, sets({"formation.d_min=3"}));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].file == "--set formation.d_min=3");
    CHECK(errors[0].reason.find("(with") == std::string::npos);
  }
}

TEST_CASE("file errors elsewhere still point at the file when overrides are given") {
  const std::string yaml = std::string("stream:\n  rate_hz: 5000\n") + std::string(kMinimal);
  const auto errors = load_errors(yaml, sets({"trajectory.max_speed=2"}));
  REQUIRE(errors.size() == 1);
  CHECK(errors[0].to_string() == "test.yaml:2:12: stream.rate_hz: must be in (0, 1000], got 5000");
}

}  // namespace
}  // namespace flockd::config::test
