// mission.script: bare and map steps, every validation error at its file:line:col, the
// mock-radio rule for simulated faults, "takeoff first", formation steps checked like
// formation, how the script prints, and scripts given with --set.

#include <doctest/doctest.h>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

// Radio 0 is the mock radio, radio 1 a real one; cf3 flies on radio 1. The script's steps
// start on line 12.
const std::string kHead = R"(radios:
  - {id: 0, driver: mock}
  - {id: 1, driver: crazyradio}
drones:
  - {name: cf1, uri: radio://0/80/2M/E7E7E7E701}
  - {name: cf2, uri: radio://0/80/2M/E7E7E7E702}
  - {name: cf3, uri: radio://1/80/2M/E7E7E7E703}
trajectory:
  waypoints: [[0, 0, 1], [5, 0, 1]]
mission:
  script:
)";

std::string script(std::string_view steps) {
  return kHead + std::string(steps);
}

TEST_CASE("a script of bare action names") {
  const auto c =
      load_ok(script("    - takeoff\n    - assemble\n    - go\n    - pause\n"
                     "    - resume\n    - land\n    - estop\n"));
  const ScriptAction want[] = {ScriptAction::takeoff, ScriptAction::assemble, ScriptAction::go,
                               ScriptAction::pause,   ScriptAction::resume,   ScriptAction::land,
                               ScriptAction::estop};
  REQUIRE(c.mission.script.size() == 7);
  for (std::size_t i = 0; i < 7; ++i) {
    CAPTURE(i);
    const ScriptStep& s = c.mission.script[i];
    CHECK(s.action == want[i]);
    CHECK(!s.after_s);
    CHECK(s.drone.empty());
    CHECK(!s.radio);
    CHECK(!s.shape);
    CHECK(s.line == static_cast<int>(12 + i));
  }
}

TEST_CASE("the brief's example script: map steps carry their keys and lines") {
  const auto c = load_ok(script(R"(    - takeoff
    - assemble
    - go
    - do: fault
      after_s: 5.0
      drone: cf2
      fault: dead
    - do: wait
      duration_s: 2.0
    - do: formation
      shape: {type: line, spacing: 1.0}
    - land
)"));
  const auto& s = c.mission.script;
  REQUIRE(s.size() == 7);
  CHECK(s[3].action == ScriptAction::fault);
  CHECK(s[3].after_s == 5.0);
  CHECK(s[3].drone == "cf2");
  CHECK(s[3].fault == SimFault::dead);
  CHECK(!s[3].radio);
  CHECK(s[3].line == 15);
  CHECK(s[4].action == ScriptAction::wait);
  CHECK(s[4].duration_s == 2.0);
  CHECK(!s[4].after_s);
  CHECK(s[4].line == 19);
  CHECK(s[5].action == ScriptAction::formation);
  REQUIRE(s[5].shape);
  CHECK(s[5].shape->kind == formation::ShapeKind::line);
  CHECK(s[5].shape->spacing == 1.0);
  CHECK(s[5].shape->axis == formation::LineAxis::lateral);  // the shape's defaults
  CHECK(s[5].line == 21);
  CHECK(s[6].action == ScriptAction::land);
  CHECK(s[6].line == 23);
}

TEST_CASE("fault steps: drone faults, dongle faults and values") {
  const auto c = load_ok(script(R"(    - {do: fault, fault: loss, drone: cf1, value: 0.25}
    - {do: fault, fault: latency, drone: cf2, value: 0.05, after_s: 0}
    - {do: fault, fault: reboot, drone: cf2}
    - {do: fault, fault: unplug, radio: 0}
    - {do: fault, fault: replug, radio: 0, after_s: 1.5}
    - {do: land, drone: cf3}
    - {do: estop, drone: cf1}
    - {do: detach, drone: cf3}
    - {do: attach, drone: cf3}
)"));
  const auto& s = c.mission.script;
  REQUIRE(s.size() == 9);
  CHECK(s[0].fault == SimFault::loss);
  CHECK(s[0].value == 0.25);
  CHECK(s[1].fault == SimFault::latency);
  CHECK(s[1].value == 0.05);
  CHECK(s[1].after_s == 0.0);
  CHECK(s[2].fault == SimFault::reboot);
  CHECK(s[3].fault == SimFault::unplug);
  CHECK(s[3].radio == 0);
  CHECK(s[3].drone.empty());
  CHECK(s[4].after_s == 1.5);
  CHECK(s[5].drone == "cf3");  // land and estop on a real radio are no simulated faults
  CHECK(s[6].action == ScriptAction::estop);
  CHECK(s[7].action == ScriptAction::detach);
  CHECK(s[8].drone == "cf3");
}

struct BadScript {
  const char* legend;
  std::string steps;  // after kHead: the first step is on line 12
  int line;
  int column;
  const char* key;
  const char* reason;
};

const std::vector<BadScript>& bad_scripts() {
  static const std::vector<BadScript> cases = {
      {"unknown action, with a suggestion", "    - takeoff\n    - do: asemble\n", 13, 11,
       "mission.script[1].do", "unknown action \"asemble\" (did you mean \"assemble\"?)"},
      {"unknown bare action, with a suggestion", "    - tkeoff\n", 12, 7, "mission.script[0]",
       "unknown action \"tkeoff\" (did you mean \"takeoff\"?)"},
      {"unknown action far from any: the actions are listed", "    - {do: fly}\n", 12, 12,
       "mission.script[0].do",
       "(expected one of: takeoff, assemble, go, pause, resume, formation, detach, attach, land, "
       "estop, wait, fault)"},
      {"do that is not a name", "    - {do: [takeoff]}\n", 12, 12, "mission.script[0].do",
       "expected an action (takeoff, assemble"},
      {"a step that is neither a name nor a map", "    - [takeoff]\n", 12, 7, "mission.script[0]",
       "expected a step: an action name or a map with do: and the step's keys, got a sequence"},
      {"a map without do", "    - {after_s: 1}\n", 12, 7, "mission.script[0].do",
       "required key is missing"},
      {"a key the action does not take", "    - do: takeoff\n      duration_s: 2\n", 13, 7,
       "mission.script[0].duration_s", "not used by 'takeoff' (it takes after_s)"},
      {"go takes after_s only", "    - takeoff\n    - {do: go, drone: cf1}\n", 13, 16,
       "mission.script[1].drone", "not used by 'go' (it takes after_s)"},
      {"wait lists its keys", "    - {do: wait, duration_s: 1, drone: cf1}\n", 12, 33,
       "mission.script[0].drone", "not used by 'wait' (it takes after_s, duration_s)"},
      {"a misspelt key, with a suggestion", "    - {do: takeoff, aftr_s: 1}\n", 12, 21,
       "mission.script[0].aftr_s", "unknown key (did you mean \"after_s\"?)"},
      {"after_s < 0", "    - {do: takeoff, after_s: -1}\n", 12, 30, "mission.script[0].after_s",
       "must be in [0, 3600], got -1"},
      {"after_s not a number", "    - {do: takeoff, after_s: soon}\n", 12, 30,
       "mission.script[0].after_s", "expected a number, got \"soon\""},
      {"wait needs duration_s", "    - {do: wait}\n", 12, 7, "mission.script[0].duration_s",
       "required key is missing"},
      {"wait: duration_s > 0", "    - {do: wait, duration_s: 0}\n", 12, 30,
       "mission.script[0].duration_s", "must be in (0, 3600], got 0"},
      {"a bare wait", "    - wait\n", 12, 7, "mission.script[0]",
       "'wait' needs duration_s: write the step as a map, {do: wait, duration_s: ...}"},
      {"a bare detach", "    - detach\n", 12, 7, "mission.script[0]",
       "'detach' needs drone: write the step as a map, {do: detach, drone: ...}"},
      {"a bare formation", "    - takeoff\n    - formation\n", 13, 7, "mission.script[1]",
       "'formation' needs shape: write the step as a map"},
      {"a bare fault", "    - fault\n", 12, 7, "mission.script[0]",
       "'fault' needs fault, drone or radio: write the step as a map, {do: fault, fault: ..., "
       "drone: ...}"},
      {"detach needs a drone", "    - {do: detach}\n", 12, 7, "mission.script[0].drone",
       "required key is missing"},
      {"an unknown drone, with a suggestion", "    - do: detach\n      drone: cf4\n", 13, 14,
       "mission.script[0].drone", "no drone is named \"cf4\" (did you mean \"cf1\"?)"},
      {"an unknown drone, far from any", "    - {do: land, drone: alpha}\n", 12, 25,
       "mission.script[0].drone", "no drone is named \"alpha\" (expected one of: cf1, cf2, cf3)"},
      {"an empty drone name", "    - {do: attach, drone: \"\"}\n", 12, 27,
       "mission.script[0].drone", "no drone is named \"\""},
      {"fault needs fault", "    - {do: fault, drone: cf1}\n", 12, 7, "mission.script[0].fault",
       "required key is missing"},
      {"an unknown fault, with a suggestion", "    - {do: fault, fault: ded, drone: cf1}\n", 12, 26,
       "mission.script[0].fault", "unknown value \"ded\" (did you mean \"dead\"?)"},
      {"a drone fault needs drone", "    - {do: fault, fault: dead}\n", 12, 7,
       "mission.script[0].drone", "required key is missing"},
      {"a dongle fault needs radio", "    - {do: fault, fault: unplug}\n", 12, 7,
       "mission.script[0].radio", "required key is missing"},
      {"a dongle fault takes no drone", "    - {do: fault, fault: stall, radio: 0, drone: cf1}\n",
       12, 43, "mission.script[0].drone",
       "not used by the 'stall' fault (it takes after_s, fault, radio)"},
      {"a drone fault takes no radio", "    - {do: fault, fault: reboot, drone: cf1, radio: 0}\n",
       12, 46, "mission.script[0].radio",
       "not used by the 'reboot' fault (it takes after_s, fault, drone)"},
      {"dead takes no value", "    - {do: fault, fault: dead, drone: cf1, value: 1}\n", 12, 44,
       "mission.script[0].value", "not used by the 'dead' fault (it takes after_s, fault, drone)"},
      {"loss needs value", "    - {do: fault, fault: loss, drone: cf1}\n", 12, 7,
       "mission.script[0].value", "required key is missing"},
      {"loss: value is a probability", "    - {do: fault, fault: loss, drone: cf1, value: 1.5}\n",
       12, 51, "mission.script[0].value", "must be in [0, 1], got 1.5"},
      {"latency: value in [0, 1] s", "    - {do: fault, fault: latency, drone: cf1, value: -0.1}\n",
       12, 54, "mission.script[0].value", "must be in [0, 1], got -0.1"},
      {"battery: value in [0, 4] V", "    - {do: fault, fault: battery, drone: cf1, value: 4.5}\n",
       12, 54, "mission.script[0].value", "must be in [0, 4], got 4.5"},
      {"radio must be declared", "    - {do: fault, fault: unplug, radio: 5}\n", 12, 41,
       "mission.script[0].radio", "radio 5 is not declared in radios (declared: 0, 1)"},
      {"radio out of range", "    - {do: fault, fault: unplug, radio: 32}\n", 12, 41,
       "mission.script[0].radio", "must be in [0, 31], got 32"},
      {"simulated faults need the mock radio: the drone's radio",
       "    - do: fault\n      fault: dead\n      drone: cf3\n", 14, 14, "mission.script[0].drone",
       "simulated faults need the mock radio, but cf3 is on radio 1, which is driver: "
       "crazyradio"},
      {"simulated faults need the mock radio: a dongle fault's radio",
       "    - {do: fault, fault: stall, radio: 1}\n", 12, 40, "mission.script[0].radio",
       "simulated faults need the mock radio, but radio 1 is driver: crazyradio"},
      {"takeoff first",
       "    - {do: fault, fault: dead, drone: cf1}\n    - assemble\n    - takeoff\n", 13, 7,
       "mission.script[1]",
       "'assemble' needs the drones in the air, but no takeoff comes before it: takeoff first"},
      {"takeoff first: go", "    - {do: go, after_s: 1}\n", 12, 7, "mission.script[0]",
       "'go' needs the drones in the air"},
      {"takeoff first: formation", "    - {do: formation, shape: {type: line}}\n    - takeoff\n",
       12, 7, "mission.script[0]", "'formation' needs the drones in the air"},
      {"takeoff first: pause", "    - pause\n", 12, 7, "mission.script[0]", "takeoff first"},
      {"takeoff first: resume", "    - resume\n", 12, 7, "mission.script[0]", "takeoff first"},
      {"formation needs shape", "    - takeoff\n    - {do: formation}\n", 13, 7,
       "mission.script[1].shape", "required key is missing"},
      {"formation: the shape needs a type",
       "    - takeoff\n    - do: formation\n"
       "      shape: {spacing: 1}\n",
       14, 14, "mission.script[1].shape.type", "required key is missing"},
      {"formation: an unknown type, with a suggestion",
       "    - takeoff\n    - {do: formation, shape: {type: lin}}\n", 13, 37,
       "mission.script[1].shape.type", "unknown value \"lin\" (did you mean \"line\"?)"},
      {"formation: a key of another shape",
       "    - takeoff\n    - {do: formation, shape: {type: polygon, spacing: 1}}\n", 13, 46,
       "mission.script[1].shape.spacing",
       "does not apply to shape polygon (it is a key of line, grid, wedge)"},
      {"formation: a shape key out of range",
       "    - takeoff\n    - {do: formation, shape: {type: line, spacing: 0}}\n", 13, 52,
       "mission.script[1].shape.spacing", "must be in (0, 100], got 0"},
      {"formation: the limits are the formation's",
       "    - takeoff\n    - {do: formation, shape: {type: line, d_min: 0.2}}\n", 13, 43,
       "mission.script[1].shape.d_min",
       "formation.d_min and formation.d_max hold for every shape of the flight"},
      {"formation: the kind is type",
       "    - takeoff\n    - {do: formation, shape: {type: line, shape: line}}\n", 13, 43,
       "mission.script[1].shape.shape", "a step's shape is named by type: here"},
      {"formation: the shape is a map", "    - takeoff\n    - {do: formation, shape: line}\n", 13,
       30, "mission.script[1].shape", "expected a map, got \"line\""},
      {"formation: infeasible for the number of drones",
       "    - takeoff\n    - do: formation\n      shape: {type: line, spacing: 0.2}\n", 14, 7,
       "mission.script[1].shape",
       "infeasible for 3 drones: slots 0 and 1 are 0.200 m apart, below d_min 0.500 m"},
      {"formation: too few offsets",
       "    - takeoff\n    - do: formation\n      shape: {type: offsets, offsets: [[0, 0, 0]]}\n",
       14, 7, "mission.script[1].shape", "3 drones but the offsets list has only 1 slots"},
  };
  return cases;
}

TEST_CASE("bad scripts: each error at its exact file:line:col and key path") {
  for (const auto& c : bad_scripts()) {
    SUBCASE(c.legend) {
      const auto errors = load_errors(script(c.steps));
      INFO(c.legend);
      INFO(to_string(errors));
      CHECK(has_diagnostic(errors, "test.yaml", c.line, c.column, c.key, c.reason));
    }
  }
}

TEST_CASE("the mock-radio rule") {
  SUBCASE("radios left out: the one crazyradio cannot fake a fault") {
    const auto errors = load_errors(std::string(kMinimal) +
                                    "mission:\n  script:\n    - {do: fault, fault: dead, "
                                    "drone: cf2}\n");
    INFO(to_string(errors));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].to_string() ==
          "test.yaml:12:39: mission.script[0].drone: simulated faults need the mock radio, but "
          "cf2 is on radio 0, which is driver: crazyradio");
  }
  SUBCASE("radios left out: a dongle fault on radio 0") {
    const auto errors = load_errors(std::string(kMinimal) +
                                    "mission:\n  script:\n    - {do: fault, fault: unplug, "
                                    "radio: 0}\n");
    CHECK(has_diagnostic(errors, "test.yaml", 12, 41, "mission.script[0].radio",
                         "simulated faults need the mock radio, but radio 0 is driver: "
                         "crazyradio"));
  }
  SUBCASE("radios left out: another radio is not declared") {
    const auto errors = load_errors(std::string(kMinimal) +
                                    "mission:\n  script:\n    - {do: fault, fault: stall, "
                                    "radio: 1}\n");
    CHECK(has_diagnostic(errors, "test.yaml", 12, 40, "mission.script[0].radio",
                         "radio 1 is not declared in radios (radios is left out"));
  }
  const std::string by_serial = R"(radios:
  - {id: 0, driver: mock, serial: A1B2C3}
  - {id: 1, driver: crazyradio, serial: D4E5F6}
drones:
  - {name: cf1, uri: radio://A1B2C3/80/2M/E7E7E7E701}
  - {name: cf2, uri: radio://D4E5F6/80/2M/E7E7E7E702}
trajectory:
  waypoints: [[0, 0, 1], [5, 0, 1]]
mission:
  script:
)";
  SUBCASE("a drone that names its dongle by serial: on the mock radio") {
    const auto c = load_ok(by_serial + "    - {do: fault, fault: dead, drone: cf1}\n");
    CHECK(c.mission.script[0].drone == "cf1");
  }
  SUBCASE("a drone that names its dongle by serial: on a real radio") {
    const auto errors = load_errors(by_serial + "    - {do: fault, fault: dead, drone: cf2}\n");
    CHECK(has_diagnostic(errors, "test.yaml", 11, 39, "mission.script[0].drone",
                         "but cf2 is on radio 1, which is driver: crazyradio"));
  }
  SUBCASE("steps that are no simulated faults are fine on a real radio") {
    load_ok(std::string(kMinimal) +
            "mission:\n  script: [takeoff, {do: detach, drone: cf2}, {do: land, drone: cf1}, "
            "{do: estop, drone: cf3}, {do: attach, drone: cf2}, land]\n");
  }
}

TEST_CASE(
    "takeoff first: only the first airborne step is reported, and ground steps may come "
    "before it") {
  load_ok(
      script("    - {do: wait, duration_s: 1}\n    - {do: fault, fault: loss, drone: cf1, "
             "value: 0.1}\n    - {do: detach, drone: cf2}\n    - land\n    - estop\n"
             "    - takeoff\n    - go\n"));
  const auto errors = load_errors(script("    - go\n    - pause\n    - takeoff\n"));
  INFO(to_string(errors));
  REQUIRE(errors.size() == 1);
  CHECK(errors[0].key == "mission.script[0]");
}

TEST_CASE("every error of a script is reported at once, in file order") {
  const auto errors = load_errors(script(R"(    - tkeoff
    - do: wait
      duration_s: -1
    - {do: detach, drone: cf9}
    - {do: fault, fault: dead, drone: cf3}
    - {do: go, after_s: 1, radio: 0}
)"));
  INFO(to_string(errors));
  CHECK(errors.size() == 5);
  CHECK(has_diagnostic(errors, "test.yaml", 12, 7, "mission.script[0]", "unknown action"));
  CHECK(has_diagnostic(errors, "test.yaml", 14, 19, "mission.script[1].duration_s",
                       "must be in (0, 3600], got -1"));
  CHECK(has_diagnostic(errors, "test.yaml", 15, 27, "mission.script[2].drone",
                       "no drone is named \"cf9\""));
  CHECK(has_diagnostic(errors, "test.yaml", 16, 39, "mission.script[3].drone",
                       "simulated faults need the mock radio"));
  CHECK(has_diagnostic(errors, "test.yaml", 17, 28, "mission.script[4].radio",
                       "not used by 'go' (it takes after_s)"));
  for (std::size_t i = 1; i < errors.size(); ++i) CHECK(errors[i - 1].line <= errors[i].line);
}

TEST_CASE("a formation step is checked with the formation's limits") {
  SUBCASE("a wider d_max lets a wider shape in") {
    const std::string yaml =
        "formation: {d_max: 3}\n" + script(
                                        "    - takeoff\n    - {do: formation, shape: {type: line, "
                                        "spacing: 2}}\n");
    const auto c = load_ok(yaml);
    CHECK(c.mission.script[1].shape->spacing == 2.0);
  }
  SUBCASE("beyond d_max") {
    const auto errors =
        load_errors(script("    - takeoff\n    - do: formation\n"
                           "      shape: {type: line, spacing: 2}\n"));
    CHECK(has_diagnostic(errors, "test.yaml", 14, 7, "mission.script[1].shape",
                         "infeasible for 3 drones"));
  }
  SUBCASE("a polygon without a size when d_max is null") {
    const std::string yaml =
        "formation: {d_max: null, radius: 1}\n" + script(
                                                      "    - takeoff\n    - do: formation\n"
                                                      "      shape: {type: polygon}\n");
    const auto errors = load_errors(yaml);
    CHECK(has_diagnostic(errors, "test.yaml", 15, 7, "mission.script[1].shape",
                         "a polygon needs radius or side when d_max is null"));
  }
  SUBCASE("a formation section in error is not checked again through the step") {
    const std::string yaml =
        "formation: {d_min: 0}\n" + script(
                                        "    - takeoff\n    - do: formation\n"
                                        "      shape: {type: line, spacing: 0.2}\n");
    const auto errors = load_errors(yaml);
    INFO(to_string(errors));
    REQUIRE(errors.size() == 1);
    CHECK(errors[0].key == "formation.d_min");
  }
}

TEST_CASE("print_config prints every step as a map with only its action's keys") {
  const auto c = load_ok(script(R"(    - takeoff
    - {do: go, after_s: 2}
    - {do: fault, after_s: 14.4, drone: cf2, fault: dead}
    - {do: fault, drone: cf1, fault: loss, value: 0.5}
    - {do: fault, radio: 0, fault: replug}
    - {do: wait, duration_s: 1.5}
    - {do: formation, shape: {type: grid, columns: 2}}
    - {do: land, drone: cf1}
    - land
)"));
  const std::string printed = print_config(c);
  INFO(printed);
  CHECK(printed.find(R"(    max_duration: 30
  script:
    - do: takeoff
    - do: go
      after_s: 2
    - do: fault
      after_s: 14.4
      fault: dead
      drone: "cf2"
    - do: fault
      fault: loss
      drone: "cf1"
      value: 0.5
    - do: fault
      fault: replug
      radio: 0
    - do: wait
      duration_s: 1.5
    - do: formation
      shape:
        type: grid
        phase: 0
        spacing: 1
        columns: 2
    - do: land
      drone: "cf1"
    - do: land
health:
)") != std::string::npos);
}

TEST_CASE("a script given with --set") {
  SUBCASE("replaced whole; its steps have no file line") {
    const auto c = load_ok(script("    - takeoff\n    - land\n"),
                           sets({"mission.script=[takeoff, assemble, {do: wait, duration_s: 2}, "
                                 "land]"}));
    REQUIRE(c.mission.script.size() == 4);
    CHECK(c.mission.script[2].duration_s == 2.0);
    for (const auto& s : c.mission.script) CHECK(s.line == 0);
  }
  SUBCASE("one key of a map step") {
    const auto c = load_ok(script("    - takeoff\n    - {do: wait, duration_s: 1}\n    - land\n"),
                           sets({"mission.script[1].duration_s=4"}));
    CHECK(c.mission.script[1].duration_s == 4.0);
    CHECK(c.mission.script[1].line == 13);  // the step is still the file's
    CHECK(c.mission.script[2].line == 14);
  }
  SUBCASE("an error inside the value points at the --set, with the column") {
    const char* arg = "mission.script=[takeoff, {do: wait, duration_s: 0}]";
    const auto errors = load_errors(kMinimal, sets({arg}));
    INFO(to_string(errors));
    CHECK(has_diagnostic(errors, std::string("--set ") + arg, 1, 34, "mission.script[1].duration_s",
                         "must be in (0, 3600], got 0"));
  }
  SUBCASE("a bare step has no keys to set") {
    const auto errors =
        load_errors(script("    - takeoff\n    - land\n"), sets({"mission.script[0].after_s=1"}));
    CHECK(has_diagnostic(errors, "--set mission.script[0].after_s=1", 1, 1,
                         "mission.script[0].after_s",
                         "mission.script[0] is a scalar, it has no key \"after_s\""));
  }
  SUBCASE("a step cannot be appended") {
    const auto errors =
        load_errors(script("    - takeoff\n    - land\n"), sets({"mission.script[2]=estop"}));
    CHECK(has_diagnostic(errors, "--set mission.script[2]=estop", 1, 1, "mission.script[2]",
                         "mission.script has 2 items, so there is no [2]"));
  }
}

}  // namespace
}  // namespace flockd::config::test
