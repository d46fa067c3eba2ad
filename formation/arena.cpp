#include "formation/arena.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace flockd::formation {

std::string_view to_string(ObstacleKind k) {
  switch (k) {
    case ObstacleKind::box:
      return "box";
    case ObstacleKind::cylinder:
      return "cylinder";
  }
  return "?";
}

namespace {

std::string format_number(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

double cross(const Vec2& a, const Vec2& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Twice the signed area: > 0 counter-clockwise.
double signed_area2(const std::vector<Vec2>& poly) {
  double a = 0.0;
  for (std::size_t i = 0; i < poly.size(); ++i) a += cross(poly[i], poly[(i + 1) % poly.size()]);
  return a;
}

}  // namespace

std::string format_point(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.2f, %.2f, %.2f)", p.x(), p.y(), p.z());
  return buf;
}

double obstacle_distance(const Obstacle& o, const Vec3& p) {
  if (o.kind == ObstacleKind::box) {
    const Vec3 outside = (o.min - p).cwiseMax(p - o.max).cwiseMax(0.0);
    return outside.norm();
  }
  const double radial = std::max(0.0, (p.head<2>() - o.center).norm() - o.radius);
  const double vertical = std::max({0.0, o.min.z() - p.z(), p.z() - o.max.z()});
  return std::hypot(radial, vertical);
}

ArenaClearance arena_clearance(const ArenaSpec& a, const Vec3& p) {
  ArenaClearance best{std::numeric_limits<double>::infinity(), ""};
  const auto consider = [&](double clearance, auto&& what) {
    if (clearance < best.clearance) best = {clearance, what()};
  };
  const char* axis = "xyz";
  for (int k = 0; k < 2; ++k) {
    consider(p[k] - a.min[k] - a.margin, [&] {
      return "the wall " + std::string(1, axis[k]) + " = " + format_number("%g", a.min[k]);
    });
    consider(a.max[k] - p[k] - a.margin, [&] {
      return "the wall " + std::string(1, axis[k]) + " = " + format_number("%g", a.max[k]);
    });
  }
  consider(p.z() - a.min.z(), [&] { return "the floor z = " + format_number("%g", a.min.z()); });
  consider(a.max.z() - p.z() - a.margin,
           [&] { return "the ceiling z = " + format_number("%g", a.max.z()); });
  if (a.polygon.size() >= 3) {
    const double orientation = signed_area2(a.polygon) >= 0.0 ? 1.0 : -1.0;
    for (std::size_t i = 0; i < a.polygon.size(); ++i) {
      const Vec2& from = a.polygon[i];
      const Vec2& to = a.polygon[(i + 1) % a.polygon.size()];
      const Vec2 edge = to - from;
      const double inside = orientation * cross(edge, p.head<2>() - from) / edge.norm();
      consider(inside - a.margin, [&] {
        char buf[128];
        std::snprintf(buf, sizeof buf, "the wall from (%g, %g) to (%g, %g)", from.x(), from.y(),
                      to.x(), to.y());
        return std::string(buf);
      });
    }
  }
  for (const Obstacle& o : a.obstacles) {
    consider(obstacle_distance(o, p) - a.margin,
             [&] { return "obstacle " + o.name + " (" + std::string(to_string(o.kind)) + ")"; });
  }
  return best;
}

std::optional<std::string> polygon_problem(const std::vector<Vec2>& poly) {
  if (poly.size() < 3) return "needs at least 3 corners, got " + std::to_string(poly.size());
  const double area2 = signed_area2(poly);
  if (std::abs(area2) < 1e-9) return std::string("has no area");
  const double orientation = area2 > 0.0 ? 1.0 : -1.0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[(i + 1) % poly.size()];
    const Vec2& c = poly[(i + 2) % poly.size()];
    if ((b - a).norm() < 1e-9) {
      return "corners " + std::to_string(i) + " and " + std::to_string((i + 1) % poly.size()) +
             " are the same point";
    }
    if (orientation * cross(b - a, c - b) < -1e-9) {
      return "is not convex: it turns the other way at corner " +
             std::to_string((i + 1) % poly.size());
    }
  }
  // Convex at every corner but winding more than once (a star) is not convex either.
  double turned = 0.0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2 e0 = poly[(i + 1) % poly.size()] - poly[i];
    const Vec2 e1 = poly[(i + 2) % poly.size()] - poly[(i + 1) % poly.size()];
    turned += std::atan2(cross(e0, e1), e0.dot(e1));
  }
  if (std::abs(turned) > 2.0 * kPi + 1e-6)
    return std::string("is not convex: it winds around twice");
  return std::nullopt;
}

ArenaSpec default_arena(const std::vector<Vec3>& points, double margin) {
  ArenaSpec a;
  a.margin = margin;
  a.is_default = true;
  if (points.empty()) return a;
  Vec3 lo = points.front(), hi = points.front();
  for (const Vec3& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  // Room for what is not sampled here: landing transfers, staged reshapes, the climb to
  // approach height.
  const double room = margin + 2.0;
  a.min = Vec3(lo.x() - room, lo.y() - room, std::min(lo.z(), 0.0));
  a.max = Vec3(hi.x() + room, hi.y() + room, hi.z() + room);
  return a;
}

}  // namespace flockd::formation
