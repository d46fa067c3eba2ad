// arena: the box, the polygon, the margin and the obstacles, each mistake at its line and
// column; the drones' positions and pads against them; the default when none is given.

#include <doctest/doctest.h>

#include <string>

#include "config_test_support.hpp"

namespace flockd::config::test {
namespace {

// kMinimal (lines 1-9: three drones at the origin, a path from (0, 0, 1) to (5, 0, 1)), then
// the arena from line 10 on.
std::string with_arena(std::string_view arena) {
  return std::string(kMinimal) + std::string(arena);
}

TEST_CASE("an arena reads into ArenaSpec and prints back") {
  const auto cfg = load_ok(with_arena(R"(arena:
  min: [-2, -3, 0]
  max: [8, 3, 2.5]
  polygon: [[-2, -3], [8, -3], [8, 3], [-2, 3]]
  margin: 0.25
  obstacles:
    - {name: pillar, kind: cylinder, center: [3, 2], radius: 0.2}
    - {name: table, kind: box, min: [6, -3, 0], max: [7, -2, 0.8]}
)"));
  CHECK_FALSE(cfg.arena.is_default);
  CHECK(cfg.arena.min == Vec3(-2, -3, 0));
  CHECK(cfg.arena.max == Vec3(8, 3, 2.5));
  CHECK(cfg.arena.polygon.size() == 4);
  CHECK(cfg.arena.margin == 0.25);
  REQUIRE(cfg.arena.obstacles.size() == 2);
  CHECK(cfg.arena.obstacles[0].name == "pillar");
  CHECK(cfg.arena.obstacles[0].kind == formation::ObstacleKind::cylinder);
  // A cylinder without bottom and top spans floor to ceiling.
  CHECK(cfg.arena.obstacles[0].min.z() == 0.0);
  CHECK(cfg.arena.obstacles[0].max.z() == 2.5);
  CHECK(cfg.arena.obstacles[1].max == Vec3(7, -2, 0.8));
  const auto again = load_ok(print_config(cfg));
  CHECK(again.arena.max == cfg.arena.max);
  CHECK(again.arena.obstacles.size() == 2);
  CHECK(again.arena.obstacles[0].radius == 0.2);
}

TEST_CASE("no arena: the default is sized from the flight and says so") {
  const auto cfg = load_ok(kMinimal);
  CHECK(cfg.arena.is_default);
  // The path runs x in [0, 5] at z = 1; the polygon's slots reach d_max = 1.414 around it,
  // the drones sit at the origin: the box is that, grown by margin 0.3 + 2 m.
  CHECK(cfg.arena.min.x() == doctest::Approx(0.0 - 1.414 - 2.3).epsilon(1e-3));
  CHECK(cfg.arena.max.x() == doctest::Approx(5.0 + 1.414 + 2.3).epsilon(1e-3));
  CHECK(cfg.arena.min.z() == 0.0);
  CHECK(cfg.arena.max.z() == doctest::Approx(1.0 + 2.3));
  // Not printed: it follows the rest of the config.
  CHECK(print_config(cfg).find("arena:") == std::string::npos);
}

TEST_CASE("bad arenas: each error at its exact file:line:col") {
  struct Case {
    const char* legend;
    std::string arena;
    int line, column;
    const char* key;
    const char* reason;
  };
  const std::vector<Case> cases = {
      {"min >= max", "arena:\n  min: [0, 0, 0]\n  max: [5, 0, 3]\n", 12, 12, "arena.max[1]",
       "must be above arena.min[1] (0), got 0"},
      {"a non-convex polygon",
       "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  polygon: [[-5, -5], [9, -5], [0, 0], [9, "
       "5], [-5, 5]]\n",
       13, 12, "arena.polygon", "is not convex: it turns the other way at corner 2"},
      {"a polygon of two corners",
       "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  polygon: [[0, 0], [1, 1]]\n", 13, 12,
       "arena.polygon", "needs at least 3 corners, got 2"},
      {"an unknown obstacle kind",
       "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  obstacles:\n    - {kind: sphere}\n", 14, 14,
       "arena.obstacles[0].kind", "unknown value \"sphere\""},
      {"a box key on a cylinder",
       "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  obstacles:\n    - {kind: cylinder, "
       "center: [3, 3], radius: 0.2, min: [0, 0, 0]}\n",
       14, 53, "arena.obstacles[0].min", "not used by a cylinder"},
      {"an obstacle over the drones' initial positions (the origin)",
       "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  obstacles:\n    - {name: crate, kind: box, "
       "min: [-0.5, -0.5, 0], max: [0.5, 0.5, 0.5]}\n",
       14, 7, "arena.obstacles[0]", "obstacle crate is 0.000 m from cf1's initial position"},
      {"the drones outside the box", "arena:\n  min: [1, -5, 0]\n  max: [9, 5, 3]\n", 2, 5,
       "drones[0].initial_position", "is outside the arena: 1.3 m beyond the wall x = 1"},
      {"a margin out of range", "arena:\n  min: [-5, -5, 0]\n  max: [9, 5, 3]\n  margin: 20\n", 13,
       11, "arena.margin", "must be in [0, 10], got 20"},
  };
  for (const auto& c : cases) {
    CAPTURE(c.legend);
    const auto errors = load_errors(with_arena(c.arena));
    INFO(to_string(errors));
    CHECK(has_diagnostic(errors, "test.yaml", c.line, c.column, c.key, c.reason));
  }
}

TEST_CASE("a landing pad in a pillar is refused at the pillar, naming the pad") {
  const std::string yaml = R"(drones:
  - {name: cf1, uri: radio://0/80/2M/E7E7E7E701, landing_pad: [3, 3, 0]}
trajectory:
  waypoints: [[0, 0, 1], [5, 0, 1]]
mission:
  landing: pads
arena:
  min: [-5, -5, 0]
  max: [9, 5, 3]
  obstacles:
    - {name: pillar, kind: cylinder, center: [3, 3.4], radius: 0.2}
)";
  const auto errors = load_errors(yaml);
  INFO(to_string(errors));
  // The pad is 0.4 m from the axis, 0.2 m from the surface: within the margin of 0.3.
  CHECK(has_diagnostic(errors, "test.yaml", 11, 7, "arena.obstacles[0]",
                       "obstacle pillar is 0.200 m from cf1's landing pad (3.00, 3.00, 0.00)"));
}

}  // namespace
}  // namespace flockd::config::test

namespace flockd::config::test {
namespace {

TEST_CASE("config/examples/arena.yaml, the example in docs/configuration.md, loads") {
  auto r = load_config(std::string(FLOCKD_SOURCE_DIR) + "/config/examples/arena.yaml");
  INFO(all(r));
  REQUIRE(r.has_value());
  CHECK(r->arena.obstacles.size() == 2);
}

}  // namespace
}  // namespace flockd::config::test
