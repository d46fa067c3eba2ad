#include "formation/path_curve.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>

namespace flockd::formation {

namespace {

// 5-point Gauss-Legendre on [a, b] of |c'(u)|.
double segment_length(const ParametricCurve& c, double a, double b) {
  static constexpr std::array<double, 5> x = {0.0, -0.5384693101056831, 0.5384693101056831,
                                              -0.9061798459386640, 0.9061798459386640};
  static constexpr std::array<double, 5> w = {0.5688888888888889, 0.4786286704993665,
                                              0.4786286704993665, 0.2369268850561891,
                                              0.2369268850561891};
  const double h = (b - a) / 2.0, m = (a + b) / 2.0;
  double sum = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) sum += w[i] * c(m + h * x[i]).dc.norm();
  return sum * h;
}

Vec3 heading_dir(double heading) {
  return {std::cos(heading), std::sin(heading), 0.0};
}
Vec3 left_of(double heading) {
  return {-std::sin(heading), std::cos(heading), 0.0};
}

}  // namespace

PathCurve PathCurve::from_parametric(ParametricCurve curve, double u0, double u1, int intervals) {
  PathCurve p;
  p.curve_ = std::move(curve);
  const int n = std::max(1, intervals);
  p.u_.resize(static_cast<std::size_t>(n) + 1);
  p.s_.resize(static_cast<std::size_t>(n) + 1);
  p.u_[0] = u0;
  p.s_[0] = 0.0;
  for (int k = 1; k <= n; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    p.u_[ku] = u0 + (u1 - u0) * static_cast<double>(k) / static_cast<double>(n);
    p.s_[ku] = p.s_[ku - 1] + segment_length(p.curve_, p.u_[ku - 1], p.u_[ku]);
  }
  return p;
}

PathCurve PathCurve::line(const Vec3& from, const Vec3& to) {
  const Vec3 d = to - from;
  return from_parametric(
      [from, d](double u) {
        return ParametricPoint{from + u * d, d, Vec3::Zero()};
      },
      0.0, 1.0, 1);
}

PathCurve PathCurve::arc(const Vec3& from, double heading, double radius, double angle,
                         double climb) {
  const double sgn = angle >= 0.0 ? 1.0 : -1.0;
  const double span = std::abs(angle);
  const double dz = span > 0.0 ? climb / span : 0.0;
  const Vec3 n0 = left_of(heading);
  return from_parametric(
      [=](double u) {
        const double th = heading + sgn * u;
        ParametricPoint p;
        p.c = from + sgn * radius * (n0 - left_of(th));
        p.c.z() = from.z() + dz * u;
        p.dc = radius * heading_dir(th);
        p.dc.z() = dz;
        p.ddc = sgn * radius * left_of(th);
        return p;
      },
      0.0, span, std::max(16, static_cast<int>(span * 64)));
}

PathCurve PathCurve::figure8(const Vec3& from, double heading, double length, double width,
                             double climb) {
  const Vec3 f = heading_dir(heading), l = left_of(heading);
  const double a = length / 2.0, b = width / 2.0, dz = climb / (2.0 * kPi);
  return from_parametric(
      [=](double u) {
        ParametricPoint p;
        p.c = from + a * std::sin(u) * f + b * std::sin(2.0 * u) * l;
        p.c.z() = from.z() + dz * u;
        p.dc = a * std::cos(u) * f + 2.0 * b * std::cos(2.0 * u) * l;
        p.dc.z() = dz;
        p.ddc = -a * std::sin(u) * f - 4.0 * b * std::sin(2.0 * u) * l;
        return p;
      },
      0.0, 2.0 * kPi, 1024);
}

Result<PathCurve> PathCurve::spline_through(const std::vector<Vec3>& points) {
  if (points.size() < 2) return unexpected(std::string("a path needs at least two points"));
  std::vector<double> u(points.size(), 0.0);
  for (std::size_t k = 1; k < points.size(); ++k) {
    const double d = (points[k] - points[k - 1]).norm();
    if (d < 1e-6) {
      return unexpected("waypoints " + std::to_string(k - 1) + " and " + std::to_string(k) +
                        " are the same point");
    }
    u[k] = u[k - 1] + d;
  }
  if (points.size() == 2) {
    PathCurve p = line(points[0], points[1]);
    p.waypoint_s_ = {0.0, p.length()};
    return p;
  }
  std::array<CubicSpline1D, 3> axes;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> y(points.size());
    for (std::size_t k = 0; k < points.size(); ++k) y[k] = points[k][a];
    axes[static_cast<std::size_t>(a)] = CubicSpline1D(u, std::move(y));
  }
  const int intervals = static_cast<int>(std::clamp(u.back() / 0.02, 256.0, 20000.0));
  PathCurve p = from_parametric(
      [axes](double uu) {
        ParametricPoint pp;
        for (int a = 0; a < 3; ++a) {
          axes[static_cast<std::size_t>(a)].eval(uu, pp.c[a], pp.dc[a], pp.ddc[a]);
        }
        return pp;
      },
      0.0, u.back(), intervals);
  for (double uk : u) {
    // The table's u grid does not hold the knots; integrate the remainder.
    const auto it = std::upper_bound(p.u_.begin(), p.u_.end(), uk);
    const auto k = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, it - p.u_.begin() - 1));
    p.waypoint_s_.push_back(p.s_[k] + segment_length(p.curve_, p.u_[k], uk));
  }
  return p;
}

double PathCurve::param_at(double s) const {
  if (s <= 0.0) return u_.front();
  if (s >= s_.back()) return u_.back();
  const auto it = std::upper_bound(s_.begin(), s_.end(), s);
  const auto k = static_cast<std::size_t>(it - s_.begin() - 1);
  const double frac = (s - s_[k]) / (s_[k + 1] - s_[k]);
  double u = u_[k] + frac * (u_[k + 1] - u_[k]);
  // Newton on S(u) - s; the table interval is short, so two or three steps suffice.
  for (int i = 0; i < 4; ++i) {
    const double err = s_[k] + segment_length(curve_, u_[k], u) - s;
    const double speed = curve_(u).dc.norm();
    if (speed <= 0.0) break;
    const double step = err / speed;
    u = std::clamp(u - step, u_[k], u_[k + 1]);
    if (std::abs(step) < 1e-12) break;
  }
  return u;
}

CurvePoint PathCurve::at(double s) const {
  const ParametricPoint p = curve_(param_at(s));
  const double speed = p.dc.norm();
  CurvePoint out;
  out.position = p.c;
  out.tangent = p.dc / speed;
  out.curvature = (p.ddc - p.ddc.dot(out.tangent) * out.tangent) / (speed * speed);
  return out;
}

CubicSpline1D::CubicSpline1D(std::vector<double> x, std::vector<double> y)
    : x_(std::move(x)), y_(std::move(y)), m_(x_.size(), 0.0) {
  assert(x_.size() == y_.size() && x_.size() >= 2);
  const std::size_t n = x_.size();
  if (n < 3) return;
  // Thomas algorithm for the natural spline's second derivatives (m_0 = m_{n-1} = 0).
  std::vector<double> c(n, 0.0), d(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = x_[i] - x_[i - 1], h1 = x_[i + 1] - x_[i];
    const double a = h0, b = 2.0 * (h0 + h1), cc = h1;
    const double r = 6.0 * ((y_[i + 1] - y_[i]) / h1 - (y_[i] - y_[i - 1]) / h0);
    const double denom = b - a * c[i - 1];
    c[i] = cc / denom;
    d[i] = (r - a * d[i - 1]) / denom;
  }
  for (std::size_t i = n - 2; i >= 1; --i) {
    m_[i] = d[i] - c[i] * m_[i + 1];
    if (i == 1) break;
  }
}

void CubicSpline1D::eval(double x, double& y, double& dy, double& ddy) const {
  const std::size_t n = x_.size();
  if (x <= x_.front() || x >= x_.back()) {
    // Beyond the ends: the end value with the end slope (second derivative is 0 there).
    const bool lo = x <= x_.front();
    const std::size_t i = lo ? 0 : n - 2;
    const double h = x_[i + 1] - x_[i];
    const double slope = (y_[i + 1] - y_[i]) / h;
    const double end_slope = lo ? slope - h * (2.0 * m_[0] + m_[1]) / 6.0
                                : slope + h * (m_[n - 2] + 2.0 * m_[n - 1]) / 6.0;
    const double x0 = lo ? x_.front() : x_.back();
    y = (lo ? y_.front() : y_.back()) + end_slope * (x - x0);
    dy = end_slope;
    ddy = 0.0;
    return;
  }
  const auto it = std::upper_bound(x_.begin(), x_.end(), x);
  const auto i = static_cast<std::size_t>(it - x_.begin() - 1);
  const double h = x_[i + 1] - x_[i];
  const double a = (x_[i + 1] - x) / h, b = (x - x_[i]) / h;
  y = a * y_[i] + b * y_[i + 1] +
      ((a * a * a - a) * m_[i] + (b * b * b - b) * m_[i + 1]) * h * h / 6.0;
  dy = (y_[i + 1] - y_[i]) / h - (3.0 * a * a - 1.0) / 6.0 * h * m_[i] +
       (3.0 * b * b - 1.0) / 6.0 * h * m_[i + 1];
  ddy = a * m_[i] + b * m_[i + 1];
}

}  // namespace flockd::formation
