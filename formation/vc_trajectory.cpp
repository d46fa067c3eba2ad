#include "formation/vc_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "formation/hermite.hpp"
#include "formation/motion_profile.hpp"
#include "formation/path_curve.hpp"

namespace flockd::formation {

std::string_view to_string(YawMode m) {
  switch (m) {
    case YawMode::path_facing:
      return "path_facing";
    case YawMode::fixed:
      return "fixed";
    case YawMode::waypoints:
      return "waypoints";
  }
  return "?";
}

std::optional<YawMode> yaw_mode_from_string(std::string_view s) {
  for (auto m : {YawMode::path_facing, YawMode::fixed, YawMode::waypoints}) {
    if (to_string(m) == s) return m;
  }
  return std::nullopt;
}

std::string_view segment_name(const SegmentSpec& s) {
  struct Namer {
    std::string_view operator()(const WaypointsSegment&) const { return "waypoints"; }
    std::string_view operator()(const LineSegment&) const { return "line"; }
    std::string_view operator()(const ArcSegment&) const { return "arc"; }
    std::string_view operator()(const Figure8Segment&) const { return "figure8"; }
    std::string_view operator()(const RotateSegment&) const { return "rotate"; }
    std::string_view operator()(const HoldSegment&) const { return "hold"; }
  };
  return std::visit(Namer{}, s);
}

namespace {

constexpr double kFineDt = 0.001;  // profile resolution (s)
constexpr int kKnotStride = 10;    // knots every 10 ms
constexpr double kKnotDt = kFineDt * kKnotStride;

std::string format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

// Yaw along a path as a function of arc length.
struct YawAlongPath {
  enum class Kind { hold, tangent, spline } kind = Kind::hold;
  CubicSpline1D spline;
};

// d(heading of the horizontal tangent)/ds.
double tangent_yaw_rate(const CurvePoint& c) {
  const double h2 = c.tangent.x() * c.tangent.x() + c.tangent.y() * c.tangent.y();
  if (h2 < 1e-6) return 0.0;
  return (c.tangent.x() * c.curvature.y() - c.tangent.y() * c.curvature.x()) / h2;
}

double unwrap_near(double angle, double reference) {
  return reference + wrap_angle(angle - reference);
}

}  // namespace

class TrajectoryBuilder {
 public:
  TrajectoryBuilder(const TrajectorySpec& spec, double scale) : spec_(spec), scale_(scale) {
    pos_ = spec.start;
    yaw_ = spec.start_yaw;
    lim_ = spec.limits;
    if (lim_.max_jerk <= 0.0) lim_.max_jerk = 4.0 * lim_.max_accel;
  }

  Result<VcTrajectory> build() {
    push_knot({pos_, Vec3::Zero(), Vec3::Zero(), yaw_, 0.0, 0.0});
    for (std::size_t i = 0; i < spec_.segments.size(); ++i) {
      if (auto ok = append(spec_.segments[i]); !ok) {
        return unexpected(
            format("segment %zu (%s): ", i, std::string(segment_name(spec_.segments[i])).c_str()) +
            ok.error());
      }
    }
    traj_.knot_dt_ = kKnotDt;
    traj_.duration_ = kKnotDt * static_cast<double>(traj_.knots_.size() - 1);
    for (const auto& k : traj_.knots_) {
      traj_.peak_speed_ = std::max(traj_.peak_speed_, k.v.norm());
      traj_.peak_accel_ = std::max(traj_.peak_accel_, k.a.norm());
      traj_.peak_yaw_rate_ = std::max(traj_.peak_yaw_rate_, std::abs(k.yaw_rate));
    }
    return std::move(traj_);
  }

 private:
  using Knot = VcTrajectory::Knot;

  void push_knot(const Knot& k) { traj_.knots_.push_back(k); }
  double now() const { return kKnotDt * static_cast<double>(traj_.knots_.size() - 1); }

  Status append(const SegmentSpec& seg) {
    if (const auto* w = std::get_if<WaypointsSegment>(&seg)) return append_waypoints(*w);
    if (const auto* l = std::get_if<LineSegment>(&seg)) {
      Vec3 to = l->to.value_or(pos_ + l->length * Vec3(std::cos(yaw_), std::sin(yaw_), 0.0));
      if ((to - pos_).norm() < 1e-6) return unexpected(std::string("the line has no length"));
      return append_path(PathCurve::line(pos_, to), "line", nullptr);
    }
    if (const auto* a = std::get_if<ArcSegment>(&seg)) {
      if (!(a->radius > 0.0)) return unexpected(std::string("radius must be > 0"));
      if (a->angle == 0.0) return unexpected(std::string("angle must not be 0"));
      return append_path(PathCurve::arc(pos_, yaw_, a->radius, a->angle, a->climb), "arc", nullptr);
    }
    if (const auto* f = std::get_if<Figure8Segment>(&seg)) {
      if (!(f->length > 0.0) || !(f->width > 0.0)) {
        return unexpected(std::string("length and width must be > 0"));
      }
      return append_path(PathCurve::figure8(pos_, yaw_, f->length, f->width, f->climb), "figure8",
                         nullptr);
    }
    if (const auto* r = std::get_if<RotateSegment>(&seg)) {
      if (r->angle != 0.0) return append_rotate(r->angle, false);
      return {};
    }
    const auto& h = std::get<HoldSegment>(seg);
    if (!(h.duration >= 0.0)) return unexpected(std::string("duration must be >= 0"));
    if (!(now() + h.duration <= kMaxTrajectoryDuration)) return too_long();
    append_hold(h.duration);
    return {};
  }

  Status append_waypoints(const WaypointsSegment& w) {
    std::vector<Vec3> pts;
    std::vector<double> yaws;
    const bool with_yaw = spec_.yaw == YawMode::waypoints && !w.yaws.empty();
    if (with_yaw && w.yaws.size() != w.points.size()) {
      return unexpected(format("%zu yaws for %zu waypoints", w.yaws.size(), w.points.size()));
    }
    // The spline starts where the VC is; a first waypoint there is the same point.
    std::size_t first = 0;
    if (!w.points.empty() && (w.points.front() - pos_).norm() < 0.01) first = 1;
    pts.push_back(pos_);
    // Yaws unwrapped from the VC's current yaw on, so a waypoint yaw that equals it up to
    // whole turns does not turn the formation around.
    yaws.push_back(with_yaw && first == 1 ? unwrap_near(w.yaws.front(), yaw_) : yaw_);
    for (std::size_t k = first; k < w.points.size(); ++k) {
      pts.push_back(w.points[k]);
      if (with_yaw) yaws.push_back(w.yaws[k]);
    }
    if (pts.size() < 2) return unexpected(std::string("needs at least one point to go to"));
    auto curve = PathCurve::spline_through(pts);
    if (!curve) return unexpected(curve.error());
    YawAlongPath yaw;
    if (with_yaw) {
      // Shortest turn between consecutive waypoint yaws.
      for (std::size_t k = 1; k < yaws.size(); ++k) yaws[k] = unwrap_near(yaws[k], yaws[k - 1]);
      yaw.kind = YawAlongPath::Kind::spline;
      yaw.spline = CubicSpline1D(curve->waypoint_arclengths(), yaws);
    }
    return append_path(*curve, "waypoints", with_yaw ? &yaw : nullptr);
  }

  // A path flown rest to rest, turning in place first if its start needs another yaw.
  Status append_path(const PathCurve& curve, const char* kind, const YawAlongPath* given) {
    YawAlongPath yaw;
    if (given) {
      yaw = *given;
    } else if (spec_.yaw == YawMode::path_facing) {
      yaw.kind = YawAlongPath::Kind::tangent;
    }
    const double length = curve.length();
    double start_yaw = yaw_;
    if (yaw.kind == YawAlongPath::Kind::tangent) {
      const Vec3 t = curve.at(0.0).tangent;
      if (t.head<2>().norm() > 1e-3) start_yaw = std::atan2(t.y(), t.x());
    } else if (yaw.kind == YawAlongPath::Kind::spline) {
      double y, dy, ddy;
      yaw.spline.eval(0.0, y, dy, ddy);
      start_yaw = y;
    }
    if (!std::isfinite(length) || !std::isfinite(start_yaw)) {
      return unexpected(std::string("the path's length is not finite"));
    }
    if (std::abs(wrap_angle(start_yaw - yaw_)) > 1e-3) {
      if (auto ok = append_rotate(wrap_angle(start_yaw - yaw_), true); !ok) return ok;
    }

    // Yaw and its first two derivatives in s.
    auto yaw_at = [&](double s, const CurvePoint& c, double prev, double& psi, double& dpsi,
                      double& ddpsi) {
      switch (yaw.kind) {
        case YawAlongPath::Kind::hold:
          psi = prev;
          dpsi = ddpsi = 0.0;
          return;
        case YawAlongPath::Kind::spline:
          yaw.spline.eval(s, psi, dpsi, ddpsi);
          return;
        case YawAlongPath::Kind::tangent: {
          const double h2 = c.tangent.head<2>().squaredNorm();
          psi = h2 < 1e-6 ? prev : unwrap_near(std::atan2(c.tangent.y(), c.tangent.x()), prev);
          dpsi = tangent_yaw_rate(c);
          const double h = 1e-3;
          const double s0 = std::max(0.0, s - h), s1 = std::min(length, s + h);
          ddpsi = s1 > s0 ? (tangent_yaw_rate(curve.at(s1)) - tangent_yaw_rate(curve.at(s0))) /
                                (s1 - s0)
                          : 0.0;
          return;
        }
      }
    };

    // Speed caps from curvature (normal acceleration), yaw rate and yaw acceleration.
    // length is finite (checked above), so the cast is defined.
    const auto n = static_cast<std::size_t>(std::clamp(length / 0.01, 2.0, 20000.0)) + 1;
    std::vector<double> cap(n), kappa(n);
    const double vmax = lim_.max_speed * scale_, amax = lim_.max_accel * scale_ * scale_;
    const double wmax = lim_.max_yaw_rate * scale_, alpha = lim_.max_yaw_accel * scale_ * scale_;
    double prev = yaw_;
    for (std::size_t k = 0; k < n; ++k) {
      const double s = length * static_cast<double>(k) / static_cast<double>(n - 1);
      const CurvePoint c = curve.at(s);
      double psi, dpsi, ddpsi;
      yaw_at(s, c, prev, psi, dpsi, ddpsi);
      prev = psi;
      kappa[k] = c.curvature.norm();
      double v = vmax;
      if (kappa[k] > 1e-9) v = std::min(v, std::sqrt(0.8 * amax / kappa[k]));
      if (std::abs(dpsi) > 1e-9) v = std::min(v, wmax / std::abs(dpsi));
      if (std::abs(ddpsi) > 1e-9) v = std::min(v, std::sqrt(0.5 * alpha / std::abs(ddpsi)));
      cap[k] = v;
    }
    const auto profile =
        plan_profile(length, cap, kappa,
                     {vmax, amax, lim_.max_jerk * scale_ * scale_, kMaxTrajectoryDuration - now()},
                     kFineDt, kKnotStride);
    if (profile.count == 0) return too_long();

    const double t0 = now();
    prev = yaw_;
    const std::size_t m = profile.count;
    const std::size_t padded = round_up(m);
    // Reserved, but growing geometrically: a path of many segments must not copy the
    // table once per segment.
    const std::size_t needed = traj_.knots_.size() + padded / kKnotStride;
    if (needed > traj_.knots_.capacity()) {
      traj_.knots_.reserve(std::max(needed, 2 * traj_.knots_.capacity()));
    }
    for (std::size_t j = kKnotStride; j < padded; j += kKnotStride) {
      const bool rest = j >= m;
      const std::size_t k = j / kKnotStride;
      const double s = rest ? length : profile.s[k];
      const double v = rest ? 0.0 : profile.v[k];
      const double a = rest ? 0.0 : profile.a[k];
      const CurvePoint c = curve.at(s);
      double psi, dpsi, ddpsi;
      yaw_at(s, c, prev, psi, dpsi, ddpsi);
      prev = psi;
      push_knot({c.position, c.tangent * v, c.tangent * a + c.curvature * v * v, psi, dpsi * v,
                 ddpsi * v * v + dpsi * a});
    }
    pos_ = traj_.knots_.back().p;
    yaw_ = traj_.knots_.back().yaw;
    traj_.segments_.push_back({kind, t0, now(), length, false});
    return {};
  }

  Status too_long() const {
    return unexpected(format("the trajectory would take longer than %.0f s (from %.1f s on)",
                             kMaxTrajectoryDuration, now()));
  }

  Status append_rotate(double angle, bool inserted) {
    const double wmax = lim_.max_yaw_rate * scale_, alpha = lim_.max_yaw_accel * scale_ * scale_;
    // The same fine grid as for paths, so the profile can use the whole acceleration.
    const auto n = static_cast<std::size_t>(std::clamp(std::abs(angle) / 0.002, 2.0, 20000.0)) + 1;
    const std::vector<double> cap(n, wmax), kappa(n, 0.0);
    const auto profile = plan_profile(std::abs(angle), cap, kappa,
                                      {wmax, alpha, 4.0 * alpha, kMaxTrajectoryDuration - now()},
                                      kFineDt, kKnotStride);
    if (profile.count == 0) return too_long();
    const double sgn = angle >= 0.0 ? 1.0 : -1.0;
    const double t0 = now(), yaw0 = yaw_;
    const std::size_t m = profile.count;
    for (std::size_t j = kKnotStride; j < round_up(m); j += kKnotStride) {
      const bool rest = j >= m;
      const std::size_t k = j / kKnotStride;
      const double s = rest ? std::abs(angle) : profile.s[k];
      push_knot({pos_, Vec3::Zero(), Vec3::Zero(), yaw0 + sgn * s, rest ? 0.0 : sgn * profile.v[k],
                 rest ? 0.0 : sgn * profile.a[k]});
    }
    yaw_ = yaw0 + angle;
    traj_.knots_.back().yaw = yaw_;
    traj_.segments_.push_back({"rotate", t0, now(), std::abs(angle), inserted});
    return {};
  }

  void append_hold(double duration) {
    const double t0 = now();
    const auto count = static_cast<std::size_t>(std::lround(duration / kKnotDt));
    for (std::size_t i = 0; i < count; ++i)
      push_knot({pos_, Vec3::Zero(), Vec3::Zero(), yaw_, 0, 0});
    traj_.segments_.push_back({"hold", t0, now(), 0.0, false});
  }

  // Sample count padded with rest samples so the segment ends on a knot.
  static std::size_t round_up(std::size_t m) {
    const std::size_t intervals = m - 1;
    const std::size_t whole = (intervals + kKnotStride - 1) / kKnotStride * kKnotStride;
    return whole + 1;
  }

  const TrajectorySpec& spec_;
  double scale_;
  TrajectoryLimits lim_;
  Vec3 pos_;
  double yaw_;
  VcTrajectory traj_;
};

namespace {

bool within_bounds(const Vec3& p) {
  return p.allFinite() && p.cwiseAbs().maxCoeff() <= kMaxCoordinate;
}

std::string out_of_bounds(const char* what) {
  return format("%s is not a point within %.0f m of the origin on every axis", what,
                kMaxCoordinate);
}

// What in a segment is not finite or out of the bounds: a spline through a point 1e17 m
// away has a NaN length, and a NaN reaching an unsigned conversion is undefined.
std::optional<std::string> unbounded_number(const SegmentSpec& seg) {
  const double kMaxAngle = 2.0 * kPi * 100.0;  // a hundred turns
  const auto bounded = [](double v, double limit) {
    return std::isfinite(v) && std::abs(v) <= limit;
  };
  if (const auto* w = std::get_if<WaypointsSegment>(&seg)) {
    for (std::size_t k = 0; k < w->points.size(); ++k) {
      if (!within_bounds(w->points[k])) return out_of_bounds(format("waypoint %zu", k).c_str());
    }
    for (double y : w->yaws) {
      if (!bounded(y, kMaxAngle)) return std::string("a waypoint's yaw is not finite or too large");
    }
  } else if (const auto* l = std::get_if<LineSegment>(&seg)) {
    if (l->to && !within_bounds(*l->to)) return out_of_bounds("to");
    if (!bounded(l->length, 2.0 * kMaxCoordinate)) return std::string("length is out of bounds");
  } else if (const auto* a = std::get_if<ArcSegment>(&seg)) {
    if (!bounded(a->radius, kMaxCoordinate) || !bounded(a->angle, kMaxAngle) ||
        !bounded(a->climb, kMaxCoordinate)) {
      return std::string("radius, angle or climb is not finite or out of bounds");
    }
  } else if (const auto* f = std::get_if<Figure8Segment>(&seg)) {
    if (!bounded(f->length, kMaxCoordinate) || !bounded(f->width, kMaxCoordinate) ||
        !bounded(f->climb, kMaxCoordinate)) {
      return std::string("length, width or climb is not finite or out of bounds");
    }
  } else if (const auto* r = std::get_if<RotateSegment>(&seg)) {
    if (!bounded(r->angle, kMaxAngle)) return std::string("angle is not finite or out of bounds");
  } else if (const auto& h = std::get<HoldSegment>(seg);
             !bounded(h.duration, kMaxTrajectoryDuration)) {
    return std::string("duration is not finite or out of bounds");
  }
  return std::nullopt;
}

Status check_spec(const TrajectorySpec& spec) {
  const auto& l = spec.limits;
  if (!(l.max_speed > 0.0)) return unexpected(std::string("max_speed must be > 0"));
  if (!(l.max_accel > 0.0)) return unexpected(std::string("max_accel must be > 0"));
  if (l.max_jerk < 0.0) return unexpected(std::string("max_jerk must be >= 0"));
  if (!(l.max_yaw_rate > 0.0)) return unexpected(std::string("max_yaw_rate must be > 0"));
  if (!(l.max_yaw_accel > 0.0)) return unexpected(std::string("max_yaw_accel must be > 0"));
  for (double v : {l.max_speed, l.max_accel, l.max_jerk, l.max_yaw_rate, l.max_yaw_accel}) {
    if (!std::isfinite(v)) return unexpected(std::string("a limit is not finite"));
  }
  if (!within_bounds(spec.start)) return unexpected(out_of_bounds("start"));
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    if (auto why = unbounded_number(spec.segments[i])) {
      return unexpected(
          format("segment %zu (%s): ", i, std::string(segment_name(spec.segments[i])).c_str()) +
          *why);
    }
  }
  return {};
}

// Limits are met on every knot, with a small tolerance for the discretisation.
bool within_limits(const VcTrajectory& t, const TrajectoryLimits& l) {
  constexpr double kTol = 1.002;
  return t.peak_speed() <= l.max_speed * kTol && t.peak_accel() <= l.max_accel * kTol &&
         t.peak_yaw_rate() <= l.max_yaw_rate * kTol;
}

}  // namespace

Result<VcTrajectory> VcTrajectory::build(const TrajectorySpec& spec) {
  if (auto ok = check_spec(spec); !ok) return unexpected(ok.error());
  // The smoothing can push a profile slightly past a curvature-driven cap; plan again with
  // tighter internal limits until every knot is within the real ones.
  double scale = 1.0;
  for (int attempt = 0; attempt < 16; ++attempt) {
    auto built = TrajectoryBuilder(spec, scale).build();
    if (!built) return built;
    if (within_limits(*built, spec.limits)) return built;
    scale *= 0.95;
  }
  return unexpected(std::string("could not meet the speed and acceleration limits"));
}

VcTrajectory VcTrajectory::stationary(const Vec3& position, double yaw) {
  VcTrajectory t;
  t.knots_.push_back({position, Vec3::Zero(), Vec3::Zero(), yaw, 0.0, 0.0});
  return t;
}

VcState VcTrajectory::sample(double t) const {
  VcState out;
  if (knots_.size() == 1 || t <= 0.0) {
    const Knot& k = knots_.front();
    return {k.p, k.v, k.a, k.yaw, k.yaw_rate, k.yaw_accel};
  }
  if (t >= duration_) {
    const Knot& k = knots_.back();
    return {k.p, k.v, k.a, k.yaw, k.yaw_rate, k.yaw_accel};
  }
  const auto i = std::min(static_cast<std::size_t>(t / knot_dt_), knots_.size() - 2);
  const double u = (t - knot_dt_ * static_cast<double>(i)) / knot_dt_;
  const Knot& k0 = knots_[i];
  const Knot& k1 = knots_[i + 1];
  const Hermite5 h(u);
  h.eval(k0.p, k0.v, k0.a, k1.p, k1.v, k1.a, knot_dt_, out.position, out.velocity, out.acceleration,
         out.jerk);
  h.eval(k0.yaw, k0.yaw_rate, k0.yaw_accel, k1.yaw, k1.yaw_rate, k1.yaw_accel, knot_dt_, out.yaw,
         out.yaw_rate, out.yaw_accel, out.yaw_jerk);
  return out;
}

}  // namespace flockd::formation
