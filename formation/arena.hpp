#pragma once
// The flight area: the volume a lab's net encloses, less the obstacles inside it. Pure
// geometry: where a point is with respect to the walls and obstacles, and the first point
// of a plan that is not inside. The config's `arena` (docs/configuration.md) becomes this.
//
// The margin is kept from every side wall, the ceiling and every obstacle. The floor is
// where drones sit and land: a point may touch it (z >= floor), no margin.

#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "formation/se3.hpp"

namespace flockd::formation {

using Vec2 = Eigen::Vector2d;

enum class ObstacleKind { box, cylinder };
std::string_view to_string(ObstacleKind k);

struct Obstacle {
  std::string name;  // in messages: "pillar", or "obstacles[2]" when not named
  ObstacleKind kind = ObstacleKind::box;
  Vec3 min = Vec3::Zero(), max = Vec3::Zero();  // box: its corners; cylinder: the bounding box
  Vec2 center = Vec2::Zero();                   // cylinder: its axis (vertical)
  double radius = 0.0;                          // cylinder
};

struct ArenaSpec {
  // The box; min.z() is the floor. Default-constructed: no walls at all (the config always
  // gives one, or default_arena's).
  Vec3 min = Vec3::Constant(-std::numeric_limits<double>::infinity());
  Vec3 max = Vec3::Constant(std::numeric_limits<double>::infinity());
  std::vector<Vec2> polygon;  // optional: convex, in the plane, within the box's floor and ceiling
  double margin = 0.3;        // m, kept from walls (not the floor), the ceiling and obstacles
  std::vector<Obstacle> obstacles;
  bool is_default = false;  // sized from the flight (default_arena), not given
};

// What a point is closest to, and how far inside the allowed volume it is.
struct ArenaClearance {
  double clearance = 0.0;  // m beyond the margin; < 0: the point is not allowed
  std::string what;        // "the wall x = 6", "the ceiling z = 3", "obstacle pillar", ...
};

// The nearest limit of the arena at p: the walls' and the ceiling's clearance less the
// margin, the floor's without one, each obstacle's distance less the margin.
ArenaClearance arena_clearance(const ArenaSpec& arena, const Vec3& p);

// Distance from p to the obstacle (0 on or inside it), without the margin.
double obstacle_distance(const Obstacle& o, const Vec3& p);

// Empty when the polygon is convex and has at least 3 corners; else why not.
std::optional<std::string> polygon_problem(const std::vector<Vec2>& polygon);

// The default arena when a config has none: the box around every point given (pads,
// initial positions, the trajectory sampled with the formation's slots around it) grown by
// `margin` plus 2 m, the floor at the lowest point (or 0), the ceiling as much above the
// highest.
ArenaSpec default_arena(const std::vector<Vec3>& points, double margin);

// "(1.20, -3.00, 1.00)"
std::string format_point(const Vec3& p);

}  // namespace flockd::formation
