#pragma once
// A geometric path parameterised by arc length s in [0, length]: position, unit tangent
// dp/ds and curvature vector d2p/ds2. Built from any C2 parametric curve c(u) through a
// table of arc lengths; lines, arcs, helices, figure-eights and splines through waypoints
// all come through the same code.

#include <functional>
#include <vector>

#include "base/result.hpp"
#include "formation/se3.hpp"

namespace flockd::formation {

struct CurvePoint {
  Vec3 position = Vec3::Zero();
  Vec3 tangent = Vec3::UnitX();   // dp/ds, unit
  Vec3 curvature = Vec3::Zero();  // d2p/ds2, normal to the tangent, norm = 1/radius
};

// c(u) and its first two derivatives in u.
struct ParametricPoint {
  Vec3 c, dc, ddc;
};
using ParametricCurve = std::function<ParametricPoint(double)>;

class PathCurve {
 public:
  // |c'(u)| must stay > 0 on [u0, u1].
  static PathCurve from_parametric(ParametricCurve curve, double u0, double u1,
                                   int intervals = 1024);
  static PathCurve line(const Vec3& from, const Vec3& to);
  // Horizontal circular arc (a helix when climb != 0) leaving `from` with heading `heading`;
  // angle > 0 turns left.
  static PathCurve arc(const Vec3& from, double heading, double radius, double angle, double climb);
  // Lemniscate of Gerono through `from`: a front lobe then a back lobe.
  static PathCurve figure8(const Vec3& from, double heading, double length, double width,
                           double climb);
  // Natural cubic spline through the points (chord-length parameter). Consecutive points
  // must differ.
  static Result<PathCurve> spline_through(const std::vector<Vec3>& points);

  double length() const { return s_.empty() ? 0.0 : s_.back(); }
  CurvePoint at(double s) const;
  // Arc length at each interpolated point of a spline (empty for other curves).
  const std::vector<double>& waypoint_arclengths() const { return waypoint_s_; }

 private:
  double param_at(double s) const;
  ParametricCurve curve_;
  std::vector<double> u_, s_;  // the table: s_[k] = arc length from u_[0] to u_[k]
  std::vector<double> waypoint_s_;
};

// Natural cubic spline y(x) through (x_k, y_k), x strictly increasing. Used for splines
// of positions and of per-waypoint yaw.
class CubicSpline1D {
 public:
  CubicSpline1D() = default;
  CubicSpline1D(std::vector<double> x, std::vector<double> y);
  // Value and first two derivatives at x (clamped to the ends, linear beyond).
  void eval(double x, double& y, double& dy, double& ddy) const;

 private:
  std::vector<double> x_, y_, m_;  // m_: second derivatives at the knots
};

}  // namespace flockd::formation
