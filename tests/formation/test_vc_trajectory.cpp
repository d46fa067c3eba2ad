#include <doctest/doctest.h>

#include "formation/vc_trajectory.hpp"
#include "tests/formation/jerk_test_support.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using flockd::formation::ArcSegment;
using flockd::formation::Figure8Segment;
using flockd::formation::HoldSegment;
using flockd::formation::kPi;
using flockd::formation::LineSegment;
using flockd::formation::RotateSegment;
using flockd::formation::segment_name;
using flockd::formation::SegmentSpec;
using flockd::formation::TrajectoryLimits;
using flockd::formation::TrajectorySpec;
using flockd::formation::VcState;
using flockd::formation::VcTrajectory;
using flockd::formation::Vec3;
using flockd::formation::WaypointsSegment;
using flockd::formation::wrap_angle;
using flockd::formation::yaw_mode_from_string;
using flockd::formation::YawMode;

VcTrajectory build_ok(const TrajectorySpec& spec) {
  auto r = VcTrajectory::build(spec);
  if (!r) FAIL("build failed: " << r.error());
  return std::move(*r);
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// Peaks over a dense sampling (between the knots too, not only on them).
struct Peaks {
  double speed = 0.0, accel = 0.0, yaw_rate = 0.0, yaw_accel = 0.0;
};

Peaks scan(const VcTrajectory& t, double dt) {
  Peaks p;
  const auto steps = static_cast<int>(std::ceil(t.duration() / dt));
  for (int k = 0; k <= steps; ++k) {
    const VcState s = t.sample(std::min(t.duration(), k * dt));
    p.speed = std::max(p.speed, s.velocity.norm());
    p.accel = std::max(p.accel, s.acceleration.norm());
    p.yaw_rate = std::max(p.yaw_rate, std::abs(s.yaw_rate));
    p.yaw_accel = std::max(p.yaw_accel, std::abs(s.yaw_accel));
  }
  return p;
}

// Largest change of each quantity between consecutive samples `dt` apart over [t0, t1].
struct Jumps {
  double p = 0.0, v = 0.0, a = 0.0, yaw = 0.0, yaw_rate = 0.0, yaw_accel = 0.0;
};

Jumps jumps(const VcTrajectory& t, double t0, double t1, double dt) {
  Jumps j;
  VcState prev = t.sample(t0);
  const auto steps = static_cast<int>(std::ceil((t1 - t0) / dt));
  for (int k = 1; k <= steps; ++k) {
    const VcState s = t.sample(t0 + k * dt);
    j.p = std::max(j.p, (s.position - prev.position).norm());
    j.v = std::max(j.v, (s.velocity - prev.velocity).norm());
    j.a = std::max(j.a, (s.acceleration - prev.acceleration).norm());
    j.yaw = std::max(j.yaw, std::abs(s.yaw - prev.yaw));
    j.yaw_rate = std::max(j.yaw_rate, std::abs(s.yaw_rate - prev.yaw_rate));
    j.yaw_accel = std::max(j.yaw_accel, std::abs(s.yaw_accel - prev.yaw_accel));
    prev = s;
  }
  return j;
}

// Jumps over the step dt must stay within what the limits allow over dt.
void check_continuous(const VcTrajectory& t, double t0, double t1, const TrajectoryLimits& l) {
  constexpr double dt = 0.001;
  const double jerk = l.max_jerk > 0.0 ? l.max_jerk : 4.0 * l.max_accel;
  const Jumps j = jumps(t, std::max(0.0, t0), std::min(t.duration(), t1), dt);
  CAPTURE(t0);
  CAPTURE(t1);
  CHECK(j.p <= 1.01 * l.max_speed * dt);
  CHECK(j.v <= 1.05 * l.max_accel * dt);
  CHECK(j.a <= 3.0 * jerk * dt);
  CHECK(j.yaw <= 1.01 * l.max_yaw_rate * dt);
  CHECK(j.yaw_rate <= 1.5 * l.max_yaw_accel * dt);
  CHECK(j.yaw_accel <= 3.0 * 4.0 * l.max_yaw_accel * dt);
}

TrajectorySpec base_spec(double max_speed = 0.5) {
  TrajectorySpec s;
  s.start = Vec3(0, 0, 1);
  s.start_yaw = 0.0;
  s.yaw = YawMode::path_facing;
  s.limits.max_speed = max_speed;
  return s;
}

// Time of the closest approach to `p`: a coarse scan, then golden-section refinement.
double closest_time(const VcTrajectory& t, const Vec3& p) {
  double best = 0.0, best_d = 1e300;
  for (double x = 0.0; x <= t.duration(); x += 0.01) {
    const double d = (t.sample(x).position - p).norm();
    if (d < best_d) {
      best_d = d;
      best = x;
    }
  }
  double a = std::max(0.0, best - 0.01), b = std::min(t.duration(), best + 0.01);
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int k = 0; k < 80; ++k) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if ((t.sample(c).position - p).norm() < (t.sample(d).position - p).norm()) {
      b = d;
    } else {
      a = c;
    }
  }
  return (a + b) / 2.0;
}

}  // namespace

TEST_SUITE("vc_trajectory") {
  TEST_CASE("names round trip") {
    for (auto m : {YawMode::path_facing, YawMode::fixed, YawMode::waypoints}) {
      CHECK(yaw_mode_from_string(to_string(m)) == m);
    }
    CHECK_FALSE(yaw_mode_from_string("spin").has_value());
    CHECK(segment_name(SegmentSpec{LineSegment{}}) == "line");
    CHECK(segment_name(SegmentSpec{ArcSegment{}}) == "arc");
    CHECK(segment_name(SegmentSpec{Figure8Segment{}}) == "figure8");
    CHECK(segment_name(SegmentSpec{RotateSegment{}}) == "rotate");
    CHECK(segment_name(SegmentSpec{HoldSegment{}}) == "hold");
    CHECK(segment_name(SegmentSpec{WaypointsSegment{}}) == "waypoints");
  }

  TEST_CASE("paper experiment: 15 m line at 0.5, 1 and 2 m/s") {
    for (double v : {0.5, 1.0, 2.0}) {
      CAPTURE(v);
      TrajectorySpec spec = base_spec(v);
      spec.segments = {LineSegment{Vec3(15, 0, 1), 0.0}};
      const VcTrajectory t = build_ok(spec);
      const double a = spec.limits.max_accel;

      // Starts at rest at the start, ends at rest at (15, 0, 1).
      const VcState s0 = t.sample(0.0);
      CHECK((s0.position - Vec3(0, 0, 1)).norm() < 1e-12);
      CHECK(s0.velocity.norm() < 1e-12);
      CHECK(s0.acceleration.norm() < 1e-12);
      const VcState s1 = t.sample(t.duration());
      CHECK((s1.position - Vec3(15, 0, 1)).norm() < 1e-9);
      CHECK(s1.velocity.norm() < 1e-12);
      CHECK(s1.acceleration.norm() < 1e-12);
      CHECK(s1.yaw == doctest::Approx(0.0));

      // The cruise reaches the cap, and nothing exceeds the limits.
      CHECK(std::abs(t.peak_speed() - v) <= 0.005 * v);
      CHECK(t.peak_accel() <= a * 1.002);
      const Peaks p = scan(t, 0.005);
      CHECK(std::abs(p.speed - v) <= 0.005 * v);
      CHECK(p.accel <= a * 1.002);
      // And the acceleration budget is used: not planned needlessly slow.
      CHECK(p.accel >= 0.95 * a);

      // Trapezoid time L/v + v/a, plus the 2a/j of the jerk-limiting average.
      const double trapezoid = 15.0 / v + v / a;
      CHECK(t.duration() >= trapezoid);
      CHECK(t.duration() <= trapezoid + 2.0 * a / (4.0 * a) + 0.05);

      // Straight, level and never backwards.
      double x_prev = -1.0;
      for (double x = 0.0; x <= t.duration(); x += 0.05) {
        const VcState s = t.sample(x);
        CHECK(std::abs(s.position.y()) < 1e-9);
        CHECK(std::abs(s.position.z() - 1.0) < 1e-9);
        CHECK(s.velocity.x() >= -1e-9);
        CHECK(s.position.x() >= x_prev - 1e-12);
        x_prev = s.position.x();
      }
      REQUIRE(t.segments().size() == 1);
      CHECK(t.segments()[0].kind == "line");
      CHECK(t.segments()[0].length == doctest::Approx(15.0));
      CHECK(t.segments()[0].t_end == doctest::Approx(t.duration()));
    }
  }

  TEST_CASE("paper experiment: 20 m half circle flown path-facing at 0.5, 1 and 2 m/s") {
    for (double v : {0.5, 1.0, 2.0}) {
      CAPTURE(v);
      TrajectorySpec spec = base_spec(v);
      const double r = 20.0 / kPi;
      spec.segments = {ArcSegment{r, kPi, 0.0}};
      const VcTrajectory t = build_ok(spec);
      REQUIRE(t.segments().size() == 1);  // starts along the heading: no turn inserted
      CHECK(t.segments()[0].length == doctest::Approx(20.0).epsilon(1e-6));

      const Vec3 centre(0, r, 1);
      int checked = 0;
      double worst_radius = 0.0, worst_yaw = 0.0, worst_rate = 0.0;
      for (double x = 0.0; x <= t.duration(); x += 0.01) {
        const VcState s = t.sample(x);
        worst_radius = std::max(worst_radius, std::abs((s.position - centre).norm() - r));
        CHECK(s.position.z() == doctest::Approx(1.0));
        if (s.velocity.norm() > 0.05) {
          ++checked;
          const double heading = std::atan2(s.velocity.y(), s.velocity.x());
          worst_yaw = std::max(worst_yaw, std::abs(wrap_angle(s.yaw - heading)));
          // A left turn at speed v on radius r: yaw rate v / r.
          worst_rate = std::max(worst_rate, std::abs(s.yaw_rate - s.velocity.norm() / r));
        }
      }
      CHECK(checked > 500);
      CHECK(worst_radius < 1e-5);
      CHECK(worst_yaw < 1e-3);
      CHECK(worst_rate < 1e-3);
      const VcState end = t.sample(t.duration());
      CHECK((end.position - Vec3(0, 2.0 * r, 1)).norm() < 1e-6);
      CHECK(std::abs(wrap_angle(end.yaw - kPi)) < 1e-6);
      CHECK(end.velocity.norm() < 1e-12);
      const Peaks p = scan(t, 0.005);
      CHECK(std::abs(p.speed - v) <= 0.005 * v);
      CHECK(p.accel <= spec.limits.max_accel * 1.002);
      CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
    }
  }

  TEST_CASE("yaw on a full circle equals the tangent, both directions") {
    for (double dir : {1.0, -1.0}) {
      CAPTURE(dir);
      TrajectorySpec spec = base_spec(0.5);
      spec.start_yaw = 0.3;
      spec.segments = {ArcSegment{1.5, dir * 2.0 * kPi, 0.0}};
      const VcTrajectory t = build_ok(spec);
      for (double x = 0.0; x <= t.duration(); x += 0.01) {
        const VcState s = t.sample(x);
        if (s.velocity.norm() > 0.05) {
          CHECK(std::abs(wrap_angle(s.yaw - std::atan2(s.velocity.y(), s.velocity.x()))) < 1e-3);
          CHECK(s.yaw_rate ==
                doctest::Approx(dir * s.velocity.norm() / 1.5).epsilon(1e-3).scale(0));
        }
      }
      const VcState end = t.sample(t.duration());
      CHECK((end.position - spec.start).norm() < 1e-6);
      CHECK(std::abs(wrap_angle(end.yaw - 0.3)) < 1e-6);
      // The yaw is continuous: it ends one full turn further.
      CHECK(end.yaw - 0.3 == doctest::Approx(dir * 2.0 * kPi).epsilon(1e-6));
    }
  }

  TEST_CASE("continuity across joins and knots") {
    TrajectorySpec spec = base_spec(0.8);
    // rotate (inserted) -> line -> arc -> rotate -> hold -> figure8 (rotate inserted).
    spec.segments = {LineSegment{Vec3(0, 3, 1), 0.0}, ArcSegment{1.0, -kPi / 2.0, 0.5},
                     RotateSegment{1.0}, HoldSegment{0.5}, Figure8Segment{3.0, 1.5, 0.0}};
    const VcTrajectory t = build_ok(spec);
    const auto& segs = t.segments();
    REQUIRE(segs.size() == 7);
    CHECK(segs[0].kind == "rotate");
    CHECK(segs[0].inserted);
    CHECK(segs[1].kind == "line");
    CHECK(segs[2].kind == "arc");
    CHECK(segs[3].kind == "rotate");
    CHECK_FALSE(segs[3].inserted);
    CHECK(segs[4].kind == "hold");
    CHECK(segs[5].kind == "rotate");
    CHECK(segs[5].inserted);
    CHECK(segs[6].kind == "figure8");
    for (std::size_t i = 1; i < segs.size(); ++i) {
      CHECK(segs[i].t_begin == doctest::Approx(segs[i - 1].t_end));
    }
    CHECK(segs.back().t_end == doctest::Approx(t.duration()));
    // Every join, at 1 ms.
    for (const auto& s : segs) check_continuous(t, s.t_begin - 0.3, s.t_begin + 0.3, spec.limits);
    // And windows at 1 ms at random times (many knots each).
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> at(0.0, t.duration());
    for (int k = 0; k < 20; ++k) {
      const double x = at(rng);
      check_continuous(t, x, x + 0.2, spec.limits);
    }
    // Each join is at rest.
    for (const auto& s : segs) {
      const VcState st = t.sample(s.t_begin);
      CHECK(st.velocity.norm() < 1e-9);
      CHECK(std::abs(st.yaw_rate) < 1e-9);
    }
  }

  TEST_CASE("velocity and acceleration are the derivatives of position and velocity") {
    TrajectorySpec spec = base_spec(0.7);
    spec.segments = {ArcSegment{0.8, kPi, 0.4}, Figure8Segment{3.0, 2.0, -0.4},
                     LineSegment{std::nullopt, 2.0},
                     WaypointsSegment{{Vec3(3, 1, 1.5), Vec3(4, 3, 1), Vec3(2, 4, 1.2)}, {}}};
    const VcTrajectory t = build_ok(spec);
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> u(0.001, t.duration() - 0.001);
    constexpr double h = 1e-5;
    double worst_v = 0.0, worst_a = 0.0, worst_w = 0.0, worst_al = 0.0;
    for (int k = 0; k < 400; ++k) {
      const double x = u(rng);
      const VcState s = t.sample(x), lo = t.sample(x - h), hi = t.sample(x + h);
      worst_v = std::max(worst_v, ((hi.position - lo.position) / (2 * h) - s.velocity).norm());
      worst_a = std::max(worst_a, ((hi.velocity - lo.velocity) / (2 * h) - s.acceleration).norm());
      worst_w = std::max(worst_w, std::abs((hi.yaw - lo.yaw) / (2 * h) - s.yaw_rate));
      worst_al = std::max(worst_al, std::abs((hi.yaw_rate - lo.yaw_rate) / (2 * h) - s.yaw_accel));
    }
    CHECK(worst_v < 1e-6);
    CHECK(worst_a < 1e-3);
    CHECK(worst_w < 1e-6);
    CHECK(worst_al < 1e-3);
  }

  TEST_CASE("the jerk integrates to the acceleration's change (it jumps at knots)") {
    TrajectorySpec spec = base_spec(0.7);
    spec.segments = {ArcSegment{0.8, kPi, 0.4}, Figure8Segment{3.0, 2.0, -0.4}};
    const VcTrajectory t = build_ok(spec);
    const auto e = flockd::formation::testing::integrated_jerk_errors(
        [&](double x) { return t.sample(x); }, 0.0, t.duration(), 0.1);
    CHECK(e.largest > 0.1);  // curves and speed changes: there is jerk to check
    CHECK(e.worst < 1e-6);
    CHECK(e.worst_yaw < 1e-5);
    // At rest before the start and after the end.
    CHECK(t.sample(-1.0).jerk.norm() == 0.0);
    CHECK(t.sample(t.duration() + 1.0).jerk.norm() == 0.0);
  }

  TEST_CASE("helix climbs by climb") {
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {ArcSegment{1.0, 2.0 * kPi, 1.5}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 1);
    CHECK(t.segments()[0].length ==
          doctest::Approx(std::hypot(2.0 * kPi * 1.0, 1.5)).epsilon(1e-6));
    const VcState end = t.sample(t.duration());
    CHECK((end.position - Vec3(0, 0, 2.5)).norm() < 1e-6);
    double z_prev = 1.0;
    for (double x = 0.0; x <= t.duration(); x += 0.02) {
      const VcState s = t.sample(x);
      CHECK(s.position.z() >= z_prev - 1e-9);
      z_prev = s.position.z();
      // On the cylinder of radius 1 around (0, 1).
      CHECK(std::hypot(s.position.x(), s.position.y() - 1.0) == doctest::Approx(1.0).epsilon(1e-6));
    }
    // Halfway along the length, halfway up.
    const double half = t.duration() / 2.0;  // the profile is symmetric
    CHECK(t.sample(half).position.z() == doctest::Approx(1.75).epsilon(1e-3));
    const Peaks p = scan(t, 0.005);
    CHECK(p.speed <= 0.5 * 1.002);
    CHECK(p.accel <= spec.limits.max_accel * 1.002);
  }

  TEST_CASE("figure8 returns to its start, with the right extents") {
    TrajectorySpec spec = base_spec(0.5);
    spec.yaw = YawMode::fixed;
    spec.segments = {Figure8Segment{4.0, 2.0, 0.0}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 1);  // fixed yaw: no turn inserted
    const VcState end = t.sample(t.duration());
    CHECK((end.position - spec.start).norm() < 1e-6);
    CHECK(end.velocity.norm() < 1e-12);
    double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
    bool left_first = false, decided = false;
    for (double x = 0.0; x <= t.duration(); x += 0.005) {
      const VcState s = t.sample(x);
      xmin = std::min(xmin, s.position.x());
      xmax = std::max(xmax, s.position.x());
      ymin = std::min(ymin, s.position.y());
      ymax = std::max(ymax, s.position.y());
      CHECK(s.yaw == doctest::Approx(0.0));  // fixed
      if (!decided && std::abs(s.position.y()) > 0.05) {
        decided = true;
        left_first = s.position.y() > 0.0;
      }
    }
    CHECK(xmax - xmin == doctest::Approx(4.0).epsilon(1e-3));
    CHECK(ymax - ymin == doctest::Approx(2.0).epsilon(1e-3));
    CHECK(left_first);

    // With a climb it comes back above the start.
    spec.segments = {Figure8Segment{4.0, 2.0, 0.6}};
    const VcTrajectory up = build_ok(spec);
    CHECK((up.sample(up.duration()).position - (spec.start + Vec3(0, 0, 0.6))).norm() < 1e-6);
  }

  TEST_CASE("figure8 path-facing: a turn is inserted, then the yaw follows the tangent") {
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {Figure8Segment{4.0, 2.0, 0.0}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 2);
    CHECK(t.segments()[0].inserted);
    // Lemniscate tangent at the start: (a, 2 b) = (2, 2), i.e. 45 deg.
    CHECK(t.segments()[0].length == doctest::Approx(kPi / 4.0).epsilon(1e-6));
    for (double x = t.segments()[1].t_begin; x <= t.duration(); x += 0.01) {
      const VcState s = t.sample(x);
      if (s.velocity.norm() > 0.05) {
        CHECK(std::abs(wrap_angle(s.yaw - std::atan2(s.velocity.y(), s.velocity.x()))) < 2e-3);
      }
    }
    const Peaks p = scan(t, 0.005);
    CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
    CHECK(p.accel <= spec.limits.max_accel * 1.002);
  }

  TEST_CASE("rotate in place: yaw changes by the angle within the yaw-rate limit") {
    for (double angle : {2.0, -2.0, 0.3, 4.0 * kPi}) {
      CAPTURE(angle);
      TrajectorySpec spec = base_spec(0.5);
      spec.start_yaw = 0.5;
      spec.segments = {RotateSegment{angle}};
      const VcTrajectory t = build_ok(spec);
      REQUIRE(t.segments().size() == 1);
      CHECK(t.segments()[0].kind == "rotate");
      CHECK_FALSE(t.segments()[0].inserted);
      CHECK(t.segments()[0].length == doctest::Approx(std::abs(angle)));
      const VcState end = t.sample(t.duration());
      CHECK(end.yaw == doctest::Approx(0.5 + angle).epsilon(1e-9));
      CHECK(end.yaw_rate == 0.0);
      for (double x = 0.0; x <= t.duration(); x += 0.01) {
        const VcState s = t.sample(x);
        CHECK((s.position - spec.start).norm() < 1e-12);
        CHECK(s.velocity.norm() < 1e-12);
        // Monotone towards the target.
        CHECK(s.yaw_rate * angle >= -1e-9);
      }
      CHECK(t.peak_yaw_rate() <= spec.limits.max_yaw_rate * 1.002);
      const Peaks p = scan(t, 0.002);
      CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
      CHECK(p.yaw_accel <= spec.limits.max_yaw_accel * 1.002);
      // At least the time at full rate.
      CHECK(t.duration() >= std::abs(angle) / spec.limits.max_yaw_rate);
    }
  }

  // Regression: the rotate's speed profile was planned on a grid of only 3 points, so the yaw
  // accelerated at w^2 / angle instead of max_yaw_accel, never cruised at max_yaw_rate and a
  // 2 rad turn took 3.05 s instead of 2.27 s. Expected: the trapezoid time angle / w + w / alpha
  // plus the 2 alpha / j of the smoothing (j = 4 alpha), peak rate w, peak yaw accel alpha.
  TEST_CASE("rotate in place uses the yaw acceleration budget") {
    for (double angle : {2.0, 4.0 * kPi}) {
      CAPTURE(angle);
      TrajectorySpec spec = base_spec(0.5);
      spec.segments = {RotateSegment{angle}};
      const VcTrajectory t = build_ok(spec);
      const double w = spec.limits.max_yaw_rate, alpha = spec.limits.max_yaw_accel;
      const double expected = angle / w + w / alpha + 0.5;
      CHECK(t.duration() == doctest::Approx(expected).epsilon(0.03));
      const Peaks p = scan(t, 0.002);
      CHECK(p.yaw_rate >= 0.995 * w);
      CHECK(p.yaw_accel >= 0.95 * alpha);
    }
  }

  TEST_CASE("path-facing on a tight arc: yaw rate and yaw acceleration within the limits") {
    for (double r : {0.3, 0.1}) {
      CAPTURE(r);
      TrajectorySpec spec = base_spec(1.0);
      spec.limits.max_accel = 2.0;
      spec.segments = {ArcSegment{r, kPi, 0.0}};
      const VcTrajectory t = build_ok(spec);
      const Peaks p = scan(t, 0.001);
      CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
      CHECK(p.yaw_accel <= spec.limits.max_yaw_accel * 1.01);
      CHECK(p.accel <= spec.limits.max_accel * 1.002);
      // The yaw rate is what limits the speed here: v <= max_yaw_rate * r.
      CHECK(p.speed <= spec.limits.max_yaw_rate * r * 1.002);
    }
  }

  TEST_CASE("waypoint yaws equal to the current yaw up to 2 pi do not make the yaw jump") {
    // Regression: the first waypoint's yaw was not unwrapped against the VC's yaw, so the yaw
    // jumped by 2 pi in one 10 ms knot interval (yaw rate 1178 rad/s). The VC faces 180 deg; the
    // first waypoint is where it stands, with yaw -170 deg (10 deg further on). Expected: a
    // 10 deg turn, a continuous yaw and |yaw rate| <= max_yaw_rate.
    TrajectorySpec spec = base_spec(0.5);
    spec.yaw = YawMode::waypoints;
    spec.start_yaw = kPi;
    spec.segments = {WaypointsSegment{{Vec3(0, 0, 1), Vec3(-3, 0, 1), Vec3(-3, 3, 1)},
                                      {-kPi + 0.1745, kPi, -kPi / 2.0}}};
    const VcTrajectory t = build_ok(spec);
    const Jumps j = jumps(t, 0.0, t.duration(), 0.001);
    CHECK(j.yaw <= 1.01 * spec.limits.max_yaw_rate * 0.001);
    const Peaks p = scan(t, 0.001);
    CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
    CHECK(std::abs(wrap_angle(t.sample(t.duration()).yaw + kPi / 2.0)) < 1e-6);
    REQUIRE(t.segments().size() == 2);
    CHECK(t.segments()[0].inserted);
    CHECK(t.segments()[0].length == doctest::Approx(0.1745).epsilon(1e-6).scale(0));

    // A first waypoint yaw of 2 pi while facing 0: the same heading, nothing to turn.
    spec.start_yaw = 0.0;
    spec.segments = {
        WaypointsSegment{{Vec3(0, 0, 1), Vec3(3, 0, 1), Vec3(3, 3, 1)}, {2.0 * kPi, 0.3, 1.0}}};
    const VcTrajectory same = build_ok(spec);
    CHECK(same.segments().size() == 1);
    CHECK(jumps(same, 0.0, same.duration(), 0.001).yaw <= 1.01 * spec.limits.max_yaw_rate * 0.001);
    CHECK(scan(same, 0.001).yaw_rate <= spec.limits.max_yaw_rate * 1.002);
    CHECK(std::abs(wrap_angle(same.sample(same.duration()).yaw - 1.0)) < 1e-6);
  }

  TEST_CASE("hold keeps still for its duration") {
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {LineSegment{Vec3(1, 0, 1), 0.0}, HoldSegment{2.0},
                     LineSegment{Vec3(2, 0, 1), 0.0}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 3);
    const auto& h = t.segments()[1];
    CHECK(h.kind == "hold");
    CHECK(h.t_end - h.t_begin == doctest::Approx(2.0));
    for (double x = h.t_begin; x <= h.t_end; x += 0.01) {
      const VcState s = t.sample(x);
      CHECK((s.position - Vec3(1, 0, 1)).norm() < 1e-9);
      CHECK(s.velocity.norm() < 1e-12);
      CHECK(s.acceleration.norm() < 1e-12);
      CHECK(s.yaw == doctest::Approx(0.0));
    }
    // A hold alone.
    spec.segments = {HoldSegment{1.5}};
    const VcTrajectory only = build_ok(spec);
    CHECK(only.duration() == doctest::Approx(1.5));
    CHECK((only.sample(0.7).position - spec.start).norm() == 0.0);
  }

  TEST_CASE("a turn is inserted when the path starts in another direction") {
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {LineSegment{Vec3(0, 5, 1), 0.0}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 2);
    CHECK(t.segments()[0].kind == "rotate");
    CHECK(t.segments()[0].inserted);
    CHECK(t.segments()[0].length == doctest::Approx(kPi / 2.0));
    CHECK(t.segments()[1].kind == "line");
    CHECK_FALSE(t.segments()[1].inserted);
    // The turn happens in place, then the line is flown facing +y.
    const VcState mid_turn = t.sample(t.segments()[0].t_end / 2.0);
    CHECK((mid_turn.position - spec.start).norm() < 1e-12);
    CHECK(std::abs(mid_turn.yaw - kPi / 4.0) < 1e-3);  // rad
    for (double x = t.segments()[1].t_begin; x <= t.duration(); x += 0.05) {
      CHECK(t.sample(x).yaw == doctest::Approx(kPi / 2.0));
    }
    CHECK((t.sample(t.duration()).position - Vec3(0, 5, 1)).norm() < 1e-9);

    // Behind: a half turn (either way round).
    spec.segments = {LineSegment{Vec3(-5, 0, 1), 0.0}};
    const VcTrajectory back = build_ok(spec);
    REQUIRE(back.segments().size() == 2);
    CHECK(back.segments()[0].length == doctest::Approx(kPi));
    CHECK(std::abs(wrap_angle(back.sample(back.duration()).yaw - kPi)) < 1e-9);

    // Already facing it: nothing inserted.
    spec.segments = {LineSegment{Vec3(5, 0, 1), 0.0}};
    CHECK(build_ok(spec).segments().size() == 1);

    // Fixed yaw: never inserted, the yaw stays.
    spec.yaw = YawMode::fixed;
    spec.segments = {LineSegment{Vec3(0, 5, 1), 0.0}};
    const VcTrajectory fixed = build_ok(spec);
    REQUIRE(fixed.segments().size() == 1);
    for (double x = 0.0; x <= fixed.duration(); x += 0.05) {
      CHECK(fixed.sample(x).yaw == doctest::Approx(0.0));
    }
  }

  TEST_CASE("a vertical line keeps the yaw, path-facing or not") {
    TrajectorySpec spec = base_spec(0.5);
    spec.start_yaw = 0.8;
    spec.segments = {LineSegment{Vec3(0, 0, 3), 0.0}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 1);  // nothing to face: no turn
    for (double x = 0.0; x <= t.duration(); x += 0.05) {
      const VcState s = t.sample(x);
      CHECK(s.yaw == doctest::Approx(0.8));
      CHECK(s.position.head<2>().norm() < 1e-12);
    }
    CHECK((t.sample(t.duration()).position - Vec3(0, 0, 3)).norm() < 1e-9);
    CHECK(t.peak_speed() == doctest::Approx(0.5).epsilon(0.005).scale(0));
  }

  TEST_CASE("line by length follows the current heading") {
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {RotateSegment{kPi / 2.0}, LineSegment{std::nullopt, 3.0}};
    const VcTrajectory t = build_ok(spec);
    CHECK((t.sample(t.duration()).position - Vec3(0, 3, 1)).norm() < 1e-9);
    CHECK(t.segments().size() == 2);  // no turn inserted: already facing
  }

  TEST_CASE("waypoints yaw mode passes through the waypoint yaws") {
    TrajectorySpec spec = base_spec(0.5);
    spec.yaw = YawMode::waypoints;
    const std::vector<Vec3> pts = {Vec3(2, 0, 1), Vec3(4, 2, 1.5), Vec3(6, 2, 1)};
    const std::vector<double> yaws = {0.5, 1.0, -0.5};
    spec.segments = {WaypointsSegment{pts, yaws}};
    const VcTrajectory t = build_ok(spec);
    REQUIRE(t.segments().size() == 1);  // the start yaw is the VC's: no turn
    CHECK(t.segments()[0].kind == "waypoints");
    for (std::size_t k = 0; k < pts.size(); ++k) {
      CAPTURE(k);
      const double at = closest_time(t, pts[k]);
      const VcState s = t.sample(at);
      CHECK((s.position - pts[k]).norm() < 1e-3);
      CHECK(std::abs(wrap_angle(s.yaw - yaws[k])) < 2e-3);
    }
    CHECK(t.sample(0.0).yaw == doctest::Approx(0.0));
    const Peaks p = scan(t, 0.005);
    CHECK(p.yaw_rate <= spec.limits.max_yaw_rate * 1.002);
    CHECK(p.speed <= 0.5 * 1.002);
    CHECK(p.accel <= spec.limits.max_accel * 1.002);

    // A first waypoint at the start with another yaw: a turn there first.
    spec.segments = {
        WaypointsSegment{{Vec3(0, 0, 1), Vec3(3, 0, 1), Vec3(3, 3, 1)}, {1.0, 0.0, 2.0}}};
    const VcTrajectory turn = build_ok(spec);
    REQUIRE(turn.segments().size() == 2);
    CHECK(turn.segments()[0].inserted);
    CHECK(turn.segments()[0].length == doctest::Approx(1.0));
    CHECK(turn.sample(turn.segments()[1].t_begin).yaw == doctest::Approx(1.0));
    const double at = closest_time(turn, Vec3(3, 0, 1));
    CHECK(std::abs(wrap_angle(turn.sample(at).yaw - 0.0)) < 2e-3);
    CHECK(std::abs(wrap_angle(turn.sample(turn.duration()).yaw - 2.0)) < 1e-6);
    check_continuous(turn, 0.0, turn.duration(), spec.limits);
  }

  TEST_CASE("waypoints path-facing without yaws follows the tangent through the points") {
    TrajectorySpec spec = base_spec(0.5);
    const std::vector<Vec3> pts = {Vec3(2, 0, 1), Vec3(4, 2, 1), Vec3(6, 2, 1)};
    spec.segments = {WaypointsSegment{pts, {}}};
    const VcTrajectory t = build_ok(spec);
    for (const auto& p : pts) {
      CHECK((t.sample(closest_time(t, p)).position - p).norm() < 1e-3);
    }
    CHECK((t.sample(t.duration()).position - pts.back()).norm() < 1e-9);
    for (double x = 0.0; x <= t.duration(); x += 0.01) {
      const VcState s = t.sample(x);
      if (s.velocity.norm() > 0.05) {
        CHECK(std::abs(wrap_angle(s.yaw - std::atan2(s.velocity.y(), s.velocity.x()))) < 2e-3);
      }
    }
  }

  TEST_CASE("invalid specs return errors") {
    auto err = [](const TrajectorySpec& s) {
      auto r = VcTrajectory::build(s);
      REQUIRE_FALSE(r.has_value());
      return r.error();
    };
    TrajectorySpec spec = base_spec(0.5);
    spec.segments = {LineSegment{Vec3(1, 0, 1), 0.0}};

    TrajectorySpec s = spec;
    s.limits.max_speed = 0.0;
    CHECK(contains(err(s), "max_speed"));
    s = spec;
    s.limits.max_speed = -1.0;
    CHECK(contains(err(s), "max_speed"));
    s = spec;
    s.limits.max_accel = 0.0;
    CHECK(contains(err(s), "max_accel"));
    s = spec;
    s.limits.max_jerk = -1.0;
    CHECK(contains(err(s), "max_jerk"));
    s = spec;
    s.limits.max_yaw_rate = 0.0;
    CHECK(contains(err(s), "max_yaw_rate"));
    s = spec;
    s.limits.max_yaw_accel = 0.0;
    CHECK(contains(err(s), "max_yaw_accel"));
    s = spec;
    s.start = Vec3(0, std::nan(""), 1);
    CHECK(contains(err(s), "start"));

    s = spec;
    s.segments = {WaypointsSegment{{Vec3(1, 0, 1), Vec3(2, 0, 1), Vec3(2, 0, 1)}, {}}};
    std::string e = err(s);
    CAPTURE(e);
    CHECK(contains(e, "segment 0 (waypoints)"));
    CHECK(contains(e, "same point"));

    s = spec;
    s.segments = {LineSegment{Vec3(1, 0, 1), 0.0}, ArcSegment{0.0, kPi, 0.0}};
    e = err(s);
    CAPTURE(e);
    CHECK(contains(e, "segment 1 (arc)"));
    CHECK(contains(e, "radius"));
    s.segments = {ArcSegment{-1.0, kPi, 0.0}};
    CHECK(contains(err(s), "radius"));
    s.segments = {ArcSegment{1.0, 0.0, 0.0}};
    CHECK(contains(err(s), "angle"));
    s.segments = {LineSegment{Vec3(0, 0, 1), 0.0}};
    CHECK(contains(err(s), "no length"));
    s.segments = {Figure8Segment{4.0, 0.0, 0.0}};
    CHECK(contains(err(s), "width"));
    s.segments = {HoldSegment{-1.0}};
    CHECK(contains(err(s), "duration"));
    s.segments = {WaypointsSegment{{}, {}}};
    CHECK(contains(err(s), "segment 0 (waypoints)"));
    s.yaw = YawMode::waypoints;
    s.segments = {WaypointsSegment{{Vec3(1, 0, 1), Vec3(2, 0, 1)}, {0.0}}};
    CHECK(contains(err(s), "1 yaws for 2 waypoints"));
  }

  TEST_CASE("empty, stationary and clamped sampling") {
    TrajectorySpec spec = base_spec(0.5);
    spec.start_yaw = 0.7;
    const VcTrajectory empty = build_ok(spec);
    CHECK(empty.duration() == 0.0);
    CHECK((empty.sample(3.0).position - spec.start).norm() == 0.0);
    CHECK(empty.sample(3.0).yaw == 0.7);

    const VcTrajectory still = VcTrajectory::stationary(Vec3(1, 2, 3), -0.4);
    CHECK(still.duration() == 0.0);
    for (double x : {-1.0, 0.0, 5.0}) {
      const VcState s = still.sample(x);
      CHECK((s.position - Vec3(1, 2, 3)).norm() == 0.0);
      CHECK(s.yaw == -0.4);
      CHECK(s.velocity.norm() == 0.0);
    }

    spec.segments = {LineSegment{Vec3(2, 0, 1), 0.0}};
    const VcTrajectory t = build_ok(spec);
    CHECK((t.sample(-5.0).position - t.sample(0.0).position).norm() == 0.0);
    CHECK((t.sample(t.duration() + 5.0).position - Vec3(2, 0, 1)).norm() < 1e-9);
    const VcState p = t.sample(0.0);
    CHECK((p.pose().translation - p.position).norm() == 0.0);
    CHECK(p.pose().yaw() == doctest::Approx(p.yaw));
    CHECK(p.angular_velocity().head<2>().norm() == 0.0);
  }
}

// The numbers a spec may hold are bounded (kMaxCoordinate, kMaxTrajectoryDuration), so that
// building stays finite and small even when the spec does not come from a checked config.
TEST_CASE("a spec with a point 1e17 m away is refused, not built") {
  // The crash: the spline's length was NaN, and the NaN became a table size.
  TrajectorySpec spec;
  spec.segments.push_back(
      WaypointsSegment{{Vec3(0, 0, 1), Vec3(4, 0, 1), Vec3(6, 99999999999999995.0, 1.0)}, {}});
  auto built = VcTrajectory::build(spec);
  REQUIRE_FALSE(built.has_value());
  CHECK(built.error().find("segment 0 (waypoints): waypoint 2") != std::string::npos);
}

TEST_CASE("a spec that would take longer than kMaxTrajectoryDuration is refused") {
  SUBCASE("a crawl: 10 m at 1e-300 m/s") {
    TrajectorySpec spec;
    spec.limits.max_speed = 1e-300;
    spec.segments.push_back(LineSegment{Vec3(10, 0, 1), 0.0});
    auto built = VcTrajectory::build(spec);
    REQUIRE_FALSE(built.has_value());
    CHECK(built.error().find("longer than 1800 s") != std::string::npos);
  }
  SUBCASE("two holds of 1000 s: the second is too much") {
    TrajectorySpec spec;
    spec.segments.push_back(HoldSegment{1000.0});
    spec.segments.push_back(HoldSegment{1000.0});
    auto built = VcTrajectory::build(spec);
    REQUIRE_FALSE(built.has_value());
    CHECK(built.error().find("segment 1 (hold)") != std::string::npos);
  }
  SUBCASE("a NaN and an infinite number are refused by name") {
    TrajectorySpec spec;
    spec.segments.push_back(ArcSegment{std::nan(""), 1.0, 0.0});
    CHECK_FALSE(VcTrajectory::build(spec).has_value());
    spec.segments = {RotateSegment{std::numeric_limits<double>::infinity()}};
    CHECK_FALSE(VcTrajectory::build(spec).has_value());
    spec.segments = {LineSegment{Vec3(1, 0, 1), 0.0}};
    spec.limits.max_jerk = std::numeric_limits<double>::infinity();
    CHECK_FALSE(VcTrajectory::build(spec).has_value());
  }
}
