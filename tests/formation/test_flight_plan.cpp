#include <doctest/doctest.h>

#include "formation/flight_plan.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace {

using flockd::formation::analyse;
using flockd::formation::ArcSegment;
using flockd::formation::FlightPhase;
using flockd::formation::FlightPlan;
using flockd::formation::FlightPlanSpec;
using flockd::formation::KeepOut;
using flockd::formation::kPi;
using flockd::formation::LandingMode;
using flockd::formation::LandingRequest;
using flockd::formation::LineAxis;
using flockd::formation::LineSegment;
using flockd::formation::plan_landing;
using flockd::formation::Reference;
using flockd::formation::ShapeKind;
using flockd::formation::ShapeSpec;
using flockd::formation::Slot;
using flockd::formation::SlotState;
using flockd::formation::VcState;
using flockd::formation::Vec3;
using flockd::formation::wrap_angle;
using flockd::formation::YawMode;

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// Three drones on the ground 1 m apart behind the VC's start; a polygon of radius d_max = 1
// around a VC that flies 4 m along +x at up to 1 m/s.
FlightPlanSpec three_drone_spec() {
  FlightPlanSpec spec;
  spec.initial_positions = {Vec3(-2, -1, 0), Vec3(-2, 0, 0), Vec3(-2, 1, 0)};
  spec.shape.kind = ShapeKind::polygon;  // radius: d_max
  spec.limits.d_min = 0.5;
  spec.limits.d_max = 1.0;
  spec.trajectory.start = Vec3(0, 0, 1);
  spec.trajectory.yaw = YawMode::path_facing;
  spec.trajectory.limits.max_speed = 1.0;
  spec.trajectory.segments = {LineSegment{Vec3(4, 0, 1), 0.0}};
  spec.transition.max_relative_speed = 0.8;  // assembly slower than the flight
  spec.takeoff_height = 1.0;
  spec.takeoff_speed = 0.5;
  spec.land_speed = 0.4;
  return spec;
}

FlightPlan build_ok(const FlightPlanSpec& spec) {
  auto p = FlightPlan::build(spec);
  if (!p) FAIL("build failed: " << p.error());
  return std::move(*p);
}

std::vector<Reference> refs_at(const FlightPlan& p, double t) {
  std::vector<Reference> out(p.drones());
  p.sample(t, out);
  return out;
}

// n drones on the ground in rows of four, 1 m apart, behind the VC's start.
std::vector<Vec3> ground_rows(std::size_t n) {
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < n; ++i) {
    out.emplace_back(-4.0 - static_cast<double>(i / 4), -1.5 + static_cast<double>(i % 4), 0.0);
  }
  return out;
}

// The shapes formation_shape offers, each with a geometry feasible at d_min 0.5 for 3 to 12
// drones, and layered ones of two and three layers.
struct NamedShape {
  std::string name;
  ShapeSpec spec;
};
std::vector<NamedShape> every_shape() {
  std::vector<NamedShape> out;
  ShapeSpec s;
  s.kind = ShapeKind::polygon;
  s.side = 1.0;
  out.push_back({"polygon", s});
  s = {};
  s.kind = ShapeKind::line;
  s.spacing = 0.8;
  out.push_back({"line lateral", s});
  s.axis = LineAxis::longitudinal;
  out.push_back({"line longitudinal", s});
  s.axis = LineAxis::vertical;  // every drone above the next
  s.spacing = 0.6;
  out.push_back({"line vertical", s});
  s = {};
  s.kind = ShapeKind::grid;
  s.spacing = 0.8;
  out.push_back({"grid", s});
  s.kind = ShapeKind::wedge;
  out.push_back({"wedge", s});
  s = {};
  s.kind = ShapeKind::layers;
  s.layer_count = 2;
  s.layer_spacing = 1.0;
  s.side = 1.0;
  out.push_back({"layers: 2 of polygon", s});
  s.layer_count = 3;
  s.layer_spacing = 0.7;
  s.layer_shape = ShapeKind::line;
  s.spacing = 0.8;
  out.push_back({"layers: 3 of line", s});
  s.layer_count = 2;
  s.layer_spacing = 0.6;
  s.layer_shape = ShapeKind::grid;
  out.push_back({"layers: 2 of grid", s});
  s.layer_count = 4;
  s.layer_spacing = 0.6;
  s.layer_shape = ShapeKind::wedge;
  out.push_back({"layers: 4 of wedge", s});
  s = {};
  s.kind = ShapeKind::offsets;  // pairs stacked 0.8 m apart on a hexagon
  for (int k = 0; k < 6; ++k) {
    const double th = 2.0 * kPi * k / 6.0;
    for (double z : {-0.4, 0.4}) {
      s.offsets.push_back(Slot{Vec3(std::cos(th), std::sin(th), z), 0.0});
    }
  }
  out.push_back({"offsets: stacked pairs", s});
  return out;
}

// The spec of a flight of `n` drones in `shape` along a line and a 120 deg turn, so that the
// formation lands turned against the way it assembled.
FlightPlanSpec shape_spec(const ShapeSpec& shape, std::size_t n) {
  FlightPlanSpec spec;
  spec.initial_positions = ground_rows(n);
  spec.shape = shape;
  spec.limits.d_min = 0.5;
  spec.limits.d_max.reset();
  spec.trajectory.start = Vec3(0, 0, 4);
  spec.trajectory.yaw = YawMode::path_facing;
  spec.trajectory.limits.max_speed = 1.0;
  spec.trajectory.segments = {LineSegment{std::nullopt, 3.0},
                              ArcSegment{2.0, 2.0 * kPi / 3.0, 0.0}};
  spec.transition.max_duration = 60.0;
  return spec;
}

struct LandingCheck {
  double closest = std::numeric_limits<double>::infinity();
  double closest_t = 0.0;
  std::size_t closest_i = 0, closest_j = 0;
};

// Every pair, flying or landed, every 5 ms from the end of the flight to the end, and a
// little after.
LandingCheck check_landing(const FlightPlan& p) {
  LandingCheck c;
  const std::size_t n = p.drones();
  std::vector<Reference> r(n);
  for (double t = p.t_land(); t <= p.duration() + 0.5; t += 0.005) {
    p.sample(t, r);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) {
        const double d = (r[i].position - r[j].position).norm();
        if (d < c.closest) c = {d, t, i, j};
      }
    }
  }
  return c;
}

}  // namespace

TEST_SUITE("flight_plan") {
  TEST_CASE("phase names") {
    CHECK(to_string(FlightPhase::takeoff) == "takeoff");
    CHECK(to_string(FlightPhase::assemble) == "assemble");
    CHECK(to_string(FlightPhase::fly) == "fly");
    CHECK(to_string(FlightPhase::land) == "land");
    CHECK(to_string(FlightPhase::done) == "done");
  }

  TEST_CASE("three-drone polygon: phases in order at the right times") {
    FlightPlanSpec spec = three_drone_spec();
    spec.landing = LandingMode::in_place;  // the triangle's footprints are 1.73 m apart
    const FlightPlan p = build_ok(spec);
    REQUIRE(p.drones() == 3);
    // Take-off: a rest-to-rest quintic of 1 m peaking at 0.5 m/s: 1.875 * 1 / 0.5.
    CHECK(p.t_assemble() == doctest::Approx(3.75));
    CHECK(p.assembly().t_start() == doctest::Approx(p.t_assemble()));
    CHECK(p.t_fly() == doctest::Approx(p.assembly().t_end()));
    CHECK(p.t_fly() > p.t_assemble());
    CHECK(p.t_land() == doctest::Approx(p.t_fly() + p.trajectory().duration()));
    // Landing: 1 m at a peak of 0.4 m/s.
    CHECK(p.duration() - p.t_land() == doctest::Approx(1.875 / 0.4));

    CHECK(p.phase_at(0.0) == FlightPhase::takeoff);
    CHECK(p.phase_at(p.t_assemble() - 1e-6) == FlightPhase::takeoff);
    CHECK(p.phase_at(p.t_assemble()) == FlightPhase::assemble);
    CHECK(p.phase_at(p.t_fly() - 1e-6) == FlightPhase::assemble);
    CHECK(p.phase_at(p.t_fly()) == FlightPhase::fly);
    CHECK(p.phase_at(p.t_land() - 1e-6) == FlightPhase::fly);
    CHECK(p.phase_at(p.t_land()) == FlightPhase::land);
    CHECK(p.phase_at(p.duration() - 1e-6) == FlightPhase::land);
    CHECK(p.phase_at(p.duration()) == FlightPhase::done);
    CHECK(p.phase_at(p.duration() + 100.0) == FlightPhase::done);
    // Monotone over the whole flight.
    int last = 0;
    for (double t = 0.0; t <= p.duration() + 1.0; t += 0.01) {
      const int ph = static_cast<int>(p.phase_at(t));
      CHECK(ph >= last);
      last = ph;
    }
    CHECK(last == static_cast<int>(FlightPhase::done));
  }

  TEST_CASE("three-drone polygon: references at the phase boundaries") {
    FlightPlanSpec spec = three_drone_spec();
    spec.landing = LandingMode::in_place;
    spec.initial_yaws = {0.3, -0.2, 1.0};
    const FlightPlan p = build_ok(spec);

    // On the ground at rest.
    auto r0 = refs_at(p, 0.0);
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK((r0[i].position - spec.initial_positions[i]).norm() < 1e-12);
      CHECK(r0[i].velocity.norm() < 1e-12);
      CHECK(r0[i].yaw == doctest::Approx(spec.initial_yaws[i]));
    }
    // Hovering above the start when assembly begins.
    for (double t : {p.t_assemble() - 1e-9, p.t_assemble()}) {
      auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 3; ++i) {
        CHECK((r[i].position - (spec.initial_positions[i] + Vec3(0, 0, 1))).norm() < 1e-6);
        CHECK(r[i].velocity.norm() < 1e-6);
        CHECK(std::abs(wrap_angle(r[i].yaw - spec.initial_yaws[i])) < 1e-9);
      }
    }
    // At t_fly: sigma_VC(0) * G_i, at rest, facing the VC's way.
    const VcState vc0 = p.trajectory().sample(0.0);
    REQUIRE(p.slots().size() == 3);
    for (double t : {p.t_fly() - 1e-9, p.t_fly()}) {
      auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 3; ++i) {
        CHECK((r[i].position - vc0.pose() * p.slots()[i].offset).norm() < 1e-6);
        CHECK(r[i].velocity.norm() < 1e-6);
        CHECK(std::abs(wrap_angle(r[i].yaw - vc0.yaw)) < 1e-6);
      }
    }
    // The slots are the polygon's, each used once: radius 1, 120 deg apart.
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK(p.slots()[i].offset.norm() == doctest::Approx(1.0));
      for (std::size_t j = i + 1; j < 3; ++j) {
        CHECK((p.slots()[i].offset - p.slots()[j].offset).norm() ==
              doctest::Approx(std::sqrt(3.0)));
      }
    }
    // In flight: rigid, following the VC.
    for (double x = 0.0; x <= p.trajectory().duration(); x += 0.25) {
      const VcState vc = p.trajectory().sample(x);
      auto r = refs_at(p, p.t_fly() + x);
      for (std::size_t i = 0; i < 3; ++i) {
        CHECK((r[i].position - vc.pose() * p.slots()[i].offset).norm() < 1e-9);
        CHECK((r[i].velocity - vc.velocity).norm() < 1e-9);  // no rotation on a line
      }
      CHECK((p.vc_at(p.t_fly() + x).position - vc.position).norm() < 1e-12);
    }
    // The VC waits at its start before the flight and at its end after it.
    CHECK((p.vc_at(0.0).position - Vec3(0, 0, 1)).norm() < 1e-12);
    CHECK((p.vc_at(p.duration()).position - Vec3(4, 0, 1)).norm() < 1e-9);
    // Landing starts where the flight ended.
    const VcState vc_end = p.trajectory().sample(p.trajectory().duration());
    auto rl = refs_at(p, p.t_land());
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK((rl[i].position - vc_end.pose() * p.slots()[i].offset).norm() < 1e-6);
    }
    // At the end: at the initial height, at rest, below the end of the flight.
    for (double t : {p.duration(), p.duration() + 10.0}) {
      auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 3; ++i) {
        CHECK(r[i].position.z() == doctest::Approx(spec.initial_positions[i].z()));
        CHECK(r[i].velocity.norm() < 1e-12);
        CHECK(r[i].acceleration.norm() < 1e-12);
        const Vec3 above = vc_end.pose() * p.slots()[i].offset;
        CHECK(r[i].position.head<2>().isApprox(above.head<2>(), 1e-9));
      }
    }
  }

  TEST_CASE("references are continuous over the whole flight") {
    const FlightPlan p = build_ok(three_drone_spec());
    constexpr double dt = 0.001;
    auto prev = refs_at(p, 0.0);
    double worst_p = 0.0, worst_v = 0.0;
    for (double t = dt; t <= p.duration() + 0.5; t += dt) {
      auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 3; ++i) {
        worst_p = std::max(worst_p, (r[i].position - prev[i].position).norm());
        worst_v = std::max(worst_v, (r[i].velocity - prev[i].velocity).norm());
      }
      prev = r;
    }
    // Speed at most ~1 m/s and acceleration at most 4 m/s^2 anywhere.
    CHECK(worst_p <= 1.01 * dt);
    CHECK(worst_v <= 4.01 * dt);
  }

  TEST_CASE("analyse: peak speeds, closest approach, feasible") {
    const FlightPlanSpec spec = three_drone_spec();
    const FlightPlan p = build_ok(spec);
    const auto rep = analyse(p, spec.limits.d_min, 0.01);
    REQUIRE(rep.peak_speed.size() == 3);
    REQUIRE(rep.peak_accel.size() == 3);
    CHECK(rep.feasible);
    CHECK(rep.reason.empty());
    CHECK(rep.min_initial_separation == doctest::Approx(1.0));
    CHECK(rep.min_separation >= spec.limits.d_min);
    CHECK(rep.min_pair_i >= 0);
    CHECK(rep.min_pair_j > rep.min_pair_i);
    // The fastest part is the flight itself: the VC's 1 m/s (assembly <= 0.8, take-off 0.5,
    // landing 0.4).
    for (std::size_t i = 0; i < 3; ++i) {
      CAPTURE(i);
      CHECK(rep.peak_speed[i] == doctest::Approx(1.0).epsilon(0.005));
      CHECK(rep.peak_accel[i] >= 0.95 * spec.trajectory.limits.max_accel);
      CHECK(rep.peak_accel[i] <= spec.transition.max_relative_accel * 1.001);
    }
    // The closest approach, checked independently at 1 ms.
    double closest = std::numeric_limits<double>::infinity();
    double closest_t = 0.0;
    for (double t = 0.0; t <= p.duration(); t += 0.001) {
      auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 3; ++i) {
        for (std::size_t j = i + 1; j < 3; ++j) {
          const double d = (r[i].position - r[j].position).norm();
          if (d < closest) {
            closest = d;
            closest_t = t;
          }
        }
      }
    }
    CAPTURE(closest_t);
    CHECK(closest >= spec.limits.d_min);
    CHECK(rep.min_separation >= closest - 1e-9);
    CHECK(rep.min_separation <= closest + 0.01);
  }

  // The column rule, by hand: two drones in a longitudinal line 0.8 m apart, flown at up
  // to 1 m/s along +x (path-facing). Detected 0.3 s after a loss, the follower needs a gap
  // of 1 x 0.3 + 0.6 = 0.9 m: it has 0.8 m, straight behind, at 1 m/s in the cruise. At
  // 1.0 m apart it has enough; abreast (a lateral line) nobody trails anybody.
  TEST_CASE("column_exposure: a drone trailing another closer than speed x detection + keep-out") {
    FlightPlanSpec spec = three_drone_spec();
    spec.initial_positions = {Vec3(-2, -1, 0), Vec3(-2, 1, 0)};
    spec.shape.kind = ShapeKind::line;
    spec.shape.axis = LineAxis::longitudinal;
    spec.shape.spacing = 0.8;
    spec.trajectory.segments = {LineSegment{Vec3(8, 0, 1), 0.0}};
    const auto e = column_exposure(build_ok(spec), 0.3, 0.6, 0.05);
    REQUIRE(e.has_value());
    CHECK(e->gap == doctest::Approx(0.8).epsilon(1e-6));
    CHECK(std::abs(e->lateral) < 1e-6);
    CHECK(e->speed == doctest::Approx(1.0).epsilon(1e-6));
    CHECK(e->needed == doctest::Approx(0.9).epsilon(1e-6));
    // The one behind trails the one ahead: the leader's slot is further along +x.
    const FlightPlan plan = build_ok(spec);
    CHECK(plan.slots()[e->leader].offset.x() > plan.slots()[e->follower].offset.x());

    spec.shape.spacing = 1.0;
    CHECK_FALSE(column_exposure(build_ok(spec), 0.3, 0.6, 0.05).has_value());
    spec.shape.spacing = 0.8;
    CHECK(column_exposure(build_ok(spec), 0.1, 0.6, 0.05).has_value() == false);  // 0.7 m needed
    spec.shape.axis = LineAxis::lateral;
    CHECK_FALSE(column_exposure(build_ok(spec), 0.3, 0.6, 0.05).has_value());
  }

  TEST_CASE("analyse names the pair when a plan comes closer than asked") {
    FlightPlanSpec spec = three_drone_spec();
    spec.initial_positions = {Vec3(-3, -3, 0), Vec3(-3, 0, 0), Vec3(-3, 3, 0)};
    const FlightPlan p = build_ok(spec);
    // The formation's side is sqrt(3) = 1.732 m (and the assembly may pass closer still,
    // down to d_min); ask for 2 m.
    const auto rep = analyse(p, 2.0, 0.01);
    CHECK_FALSE(rep.feasible);
    CAPTURE(rep.reason);
    CHECK(rep.min_separation <= std::sqrt(3.0) + 1e-9);
    CHECK(rep.min_separation >= spec.limits.d_min);
    char expected[64];
    std::snprintf(expected, sizeof expected, "come %.3f m apart", rep.min_separation);
    CHECK(contains(rep.reason, expected));
    CHECK(contains(rep.reason, "d_min 2.000"));
    CHECK(contains(rep.reason, "drones " + std::to_string(rep.min_pair_i) + " and " +
                                   std::to_string(rep.min_pair_j)));
    CHECK(rep.min_initial_separation == doctest::Approx(3.0));
    // The same plan passes when asked for what it was built with.
    CHECK(analyse(p, spec.limits.d_min, 0.01).feasible);
  }

  TEST_CASE("uneven ground and a turned start: every drone lands at its own height") {
    FlightPlanSpec spec = three_drone_spec();
    spec.landing = LandingMode::in_place;
    spec.initial_positions = {Vec3(1, -2, 0.0), Vec3(0, -2, 0.3), Vec3(-1, -2, 0.0)};
    spec.trajectory.start_yaw = kPi / 2.0;
    spec.trajectory.segments = {LineSegment{Vec3(0, 3, 1), 0.0}};
    const FlightPlan p = build_ok(spec);
    REQUIRE(p.trajectory().segments().size() == 1);  // already facing +y
    const VcState vc0 = p.trajectory().sample(0.0);
    auto rf = refs_at(p, p.t_fly());
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK((rf[i].position - vc0.pose() * p.slots()[i].offset).norm() < 1e-6);
      CHECK(std::abs(wrap_angle(rf[i].yaw - kPi / 2.0)) < 1e-6);
    }
    // The hover point is take-off height above each drone's own start.
    auto ra = refs_at(p, p.t_assemble());
    CHECK(ra[1].position.z() == doctest::Approx(1.3));
    // The longest drop (1 m) sets the landing time for all.
    CHECK(p.duration() - p.t_land() == doctest::Approx(1.875 / 0.4));
    auto re = refs_at(p, p.duration());
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK(re[i].position.z() == doctest::Approx(spec.initial_positions[i].z()));
      CHECK(re[i].velocity.norm() < 1e-12);
    }
    CHECK(analyse(p, spec.limits.d_min, 0.01).feasible);
  }

  TEST_CASE("build errors") {
    FlightPlanSpec spec = three_drone_spec();
    SUBCASE("infeasible formation: pentagon of radius 0.3 with d_min 0.5") {
      spec.initial_positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0),
                                Vec3(4, 0, 0)};
      spec.shape.radius = 0.3;
      spec.limits.d_max.reset();
      auto p = FlightPlan::build(spec);
      REQUIRE_FALSE(p.has_value());
      CAPTURE(p.error());
      CHECK(contains(p.error(), "formation"));
      CHECK(contains(p.error(), "below d_min"));
    }
    SUBCASE("no drones") {
      spec.initial_positions.clear();
      auto p = FlightPlan::build(spec);
      REQUIRE_FALSE(p.has_value());
      CHECK(contains(p.error(), "no drones"));
    }
    SUBCASE("bad speeds") {
      spec.takeoff_speed = 0.0;
      CHECK_FALSE(FlightPlan::build(spec).has_value());
      spec.takeoff_speed = 0.5;
      spec.land_speed = -1.0;
      CHECK_FALSE(FlightPlan::build(spec).has_value());
    }
    SUBCASE("bad trajectory") {
      spec.trajectory.limits.max_speed = 0.0;
      auto p = FlightPlan::build(spec);
      REQUIRE_FALSE(p.has_value());
      CHECK(contains(p.error(), "trajectory"));
      CHECK(contains(p.error(), "max_speed"));
    }
    SUBCASE("an assembly longer than max_duration") {
      // 60 m away at a relative 0.8 m/s: 1.875 * 60 / 0.8 = 140 s, more than 30 s.
      for (auto& p : spec.initial_positions) p.x() -= 60.0;
      auto p = FlightPlan::build(spec);
      REQUIRE_FALSE(p.has_value());
      CAPTURE(p.error());
      CHECK(contains(p.error(), "assembly"));
      CHECK(contains(p.error(), "max_duration"));
    }
    SUBCASE("more drones than offsets") {
      spec.shape.kind = ShapeKind::offsets;
      spec.shape.offsets = {Slot{Vec3(1, 0, 0), 0.0}, Slot{Vec3(-1, 0, 0), 0.0}};
      auto p = FlightPlan::build(spec);
      REQUIRE_FALSE(p.has_value());
      CHECK(contains(p.error(), "only 2 slots"));
    }
  }

  // Was a bug: the landing went straight down from the slots, so a layered formation put
  // stacked drones on one spot (paper-12: drones 0 and 1 0.000 m apart at (0.75, -1.30, 0)).
  // Now every drone lands on its own pad (its initial position by default), and no pair,
  // flying or landed, comes closer than d_min on the way.
  TEST_CASE("landing, every shape, 3 to 12 drones: each on its own pad, never below d_min") {
    for (const auto& shape : every_shape()) {
      for (const std::size_t n : {3u, 5u, 8u, 12u}) {
        CAPTURE(shape.name);
        CAPTURE(n);
        const FlightPlanSpec spec = shape_spec(shape.spec, n);
        auto built = FlightPlan::build(spec);
        REQUIRE_MESSAGE(built.has_value(), (built ? "" : built.error()));
        const FlightPlan& p = *built;
        const LandingCheck c = check_landing(p);
        CAPTURE(c.closest_i);
        CAPTURE(c.closest_j);
        CAPTURE(c.closest_t);
        CHECK(c.closest >= spec.limits.d_min - 1e-6);
        const auto end = refs_at(p, p.duration());
        for (std::size_t i = 0; i < n; ++i) {
          CAPTURE(i);
          CHECK((end[i].position - spec.initial_positions[i]).norm() < 1e-9);
          CHECK(end[i].velocity.norm() < 1e-9);
          for (std::size_t j = i + 1; j < n; ++j) {
            CHECK((end[i].position - end[j].position).norm() >= spec.limits.d_min);
          }
        }
        const auto rep = analyse(p, spec.limits.d_min, 0.01);
        CAPTURE(rep.reason);
        CHECK(rep.feasible);
      }
    }
  }

  TEST_CASE("landing home: to the points above the pads, then straight down, all at once") {
    ShapeSpec layers;
    layers.kind = ShapeKind::layers;
    layers.side = 1.0;
    FlightPlanSpec spec = shape_spec(layers, 8);
    spec.trajectory.segments = {LineSegment{std::nullopt, 3.0}};  // no turn: no crossing
    const FlightPlan p = build_ok(spec);
    REQUIRE(p.landings().size() == 1);
    const auto& l = p.landings().front();
    CHECK(l.mode() == LandingMode::home);
    CHECK(l.notes().empty());
    REQUIRE(l.has_transfer());
    CHECK(l.t_start() == doctest::Approx(p.t_land()));
    CHECK(l.t_descent() == doctest::Approx(l.transfer().t_end()));
    CHECK(p.duration() == doctest::Approx(l.t_end()));
    CHECK(p.phase_at(l.t_descent()) == FlightPhase::land);
    // Every drone to its own pad, in the list's order (no re-assignment).
    for (std::size_t i = 0; i < 8; ++i) CHECK(l.transfer().assignment()[i] == static_cast<int>(i));
    // At the end of the transfer: takeoff_height above its pad, at rest; then down.
    const auto top = refs_at(p, l.t_descent());
    for (std::size_t i = 0; i < 8; ++i) {
      CAPTURE(i);
      CHECK((top[i].position - (spec.initial_positions[i] + Vec3(0, 0, 1))).norm() < 1e-6);
      CHECK(top[i].velocity.norm() < 1e-6);
      const auto& d = l.descents()[i];
      CHECK(d.t0 == doctest::Approx(l.t_descent()));
      CHECK(d.duration == doctest::Approx(1.875 / spec.land_speed));  // 1 m at 0.4 m/s
      for (double u : {0.25, 0.5, 0.75}) {
        const auto r = refs_at(p, d.t0 + u * d.duration);
        CHECK(r[i].position.head<2>().isApprox(spec.initial_positions[i].head<2>(), 1e-9));
        CHECK(r[i].velocity.z() < 0.0);
      }
    }
    CHECK(l.min_separation() >= spec.limits.d_min);
    // Continuous over the landing: speed within the setup phase's 1 m/s.
    auto prev = refs_at(p, p.t_land());
    for (double t = p.t_land() + 0.001; t <= p.duration(); t += 0.001) {
      const auto r = refs_at(p, t);
      for (std::size_t i = 0; i < 8; ++i)
        CHECK((r[i].position - prev[i].position).norm() < 1.01e-3);
      prev = r;
    }
  }

  TEST_CASE("landing on pads of their own: each drone on its pad, d_min kept") {
    ShapeSpec layers;
    layers.kind = ShapeKind::layers;
    layers.layer_count = 3;
    layers.side = 1.2;
    FlightPlanSpec spec = shape_spec(layers, 12);
    spec.landing = LandingMode::pads;
    for (std::size_t i = 0; i < 12; ++i) {  // a row ahead, 0.6 m apart, the last drone first
      spec.landing_pads.emplace_back(6.0, 3.3 - 0.6 * static_cast<double>(i), 0.2);
    }
    const FlightPlan p = build_ok(spec);
    CHECK(p.landings().front().mode() == LandingMode::pads);
    const LandingCheck c = check_landing(p);
    CAPTURE(c.closest_i);
    CAPTURE(c.closest_j);
    CHECK(c.closest >= spec.limits.d_min - 1e-6);
    const auto end = refs_at(p, p.duration() + 1.0);
    for (std::size_t i = 0; i < 12; ++i) {
      CAPTURE(i);
      CHECK((end[i].position - spec.landing_pads[i]).norm() < 1e-9);
    }
    CHECK(analyse(p, spec.limits.d_min, 0.01).feasible);
    SUBCASE("a pad per drone is needed") {
      spec.landing_pads.pop_back();
      auto q = FlightPlan::build(spec);
      REQUIRE_FALSE(q.has_value());
      CHECK(contains(q.error(), "12 drones but 11 landing pads"));
    }
  }

  TEST_CASE("landing in place: straight down when the footprints allow, else home") {
    SUBCASE("a pentagon: straight down from its slots") {
      ShapeSpec pentagon;
      pentagon.kind = ShapeKind::polygon;
      pentagon.side = 1.0;
      FlightPlanSpec spec = shape_spec(pentagon, 5);
      spec.landing = LandingMode::in_place;
      const FlightPlan p = build_ok(spec);
      CHECK(p.landings().front().mode() == LandingMode::in_place);
      CHECK_FALSE(p.landings().front().has_transfer());
      CHECK(p.landings().front().notes().empty());
      const auto above = refs_at(p, p.t_land());
      const auto end = refs_at(p, p.duration());
      for (std::size_t i = 0; i < 5; ++i) {
        CHECK(end[i].position.head<2>().isApprox(above[i].position.head<2>(), 1e-9));
        CHECK(end[i].position.z() == doctest::Approx(0.0));
      }
      CHECK(p.duration() - p.t_land() == doctest::Approx(1.875 * 4.0 / spec.land_speed));
      CHECK(analyse(p, spec.limits.d_min, 0.01).feasible);
    }
    SUBCASE("two layers: stacked footprints, so home, and says why") {
      ShapeSpec layers;
      layers.kind = ShapeKind::layers;
      layers.side = 1.0;
      FlightPlanSpec spec = shape_spec(layers, 6);
      spec.landing = LandingMode::in_place;
      const FlightPlan p = build_ok(spec);
      CHECK(p.landings().front().mode() == LandingMode::home);
      REQUIRE(p.landings().front().notes().size() == 1);
      CAPTURE(p.landings().front().notes()[0]);
      CHECK(contains(p.landings().front().notes()[0], "in_place: the footprints of drones"));
      CHECK(contains(p.landings().front().notes()[0],
                     "0.000 m apart horizontally, below d_min 0.500 m"));
      const auto end = refs_at(p, p.duration());
      for (std::size_t i = 0; i < 6; ++i) {
        CHECK((end[i].position - spec.initial_positions[i]).norm() < 1e-9);
      }
      CHECK(check_landing(p).closest >= spec.limits.d_min - 1e-6);
    }
  }

  TEST_CASE("no safe landing: the plan says why instead of landing drones on each other") {
    ShapeSpec layers;
    layers.kind = ShapeKind::layers;
    layers.side = 1.0;
    FlightPlanSpec spec = shape_spec(layers, 4);
    spec.landing = LandingMode::pads;
    spec.landing_pads = {Vec3(0, 0, 0), Vec3(0.3, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0)};
    auto p = FlightPlan::build(spec);
    REQUIRE_FALSE(p.has_value());
    CAPTURE(p.error());
    CHECK(contains(p.error(),
                   "landing: no safe landing: pads: the pads of drones 0 and 1 are "
                   "0.300 m apart horizontally"));
    CHECK(contains(p.error(), "in_place: the footprints of drones"));
  }

  TEST_CASE("plan_landing: drones on the ground count, and each drone keeps its own pad") {
    // Two drones side by side whose pads are swapped: the optimal assignment would let each
    // land on the other's pad; the landing sends each to its own, around the other.
    LandingRequest req;
    req.vc.position = Vec3(0, 0, 1);
    req.from = {SlotState::at_rest(Slot{Vec3(0, -0.5, 0), 0.0}),
                SlotState::at_rest(Slot{Vec3(0, 0.5, 0), 0.0})};
    req.pads = {Vec3(0, 1.0, 0), Vec3(0, -1.0, 0)};
    req.t_start = 10.0;
    auto plan = plan_landing(req);
    REQUIRE_MESSAGE(plan.has_value(), (plan ? "" : plan.error()));
    CHECK(plan->mode() == LandingMode::home);
    CHECK(plan->transfer().strategy() != flockd::formation::TransitionStrategy::direct);
    double closest = 1e9;
    for (double t = 10.0; t <= plan->t_end() + 0.5; t += 0.002) {
      closest =
          std::min(closest, (plan->sample(0, t).position - plan->sample(1, t).position).norm());
    }
    CHECK(closest >= req.d_min - 1e-6);
    CHECK((plan->sample(0, plan->t_end()).position - req.pads[0]).norm() < 1e-9);
    CHECK((plan->sample(1, plan->t_end()).position - req.pads[1]).norm() < 1e-9);
    CHECK(plan->min_separation() >= req.d_min - 1e-6);

    SUBCASE("a drone on the ground on a pad: no landing there, nor in place on top of it") {
      req.pads = {Vec3(0, -1.0, 0), Vec3(0, 1.0, 0)};
      req.keep_outs = {
          KeepOut{Vec3(0.1, 1.0, 0.0), req.d_min, std::numeric_limits<double>::infinity()}};
      req.from[1].offset = Vec3(0.1, 1.0, 0.0);  // right above it, in place too
      // Drone 0 can land (alone: one at a time); drone 1 waits where it is.
      auto p = plan_landing(req);
      REQUIRE_MESSAGE(p.has_value(), (p ? "" : p.error()));
      CHECK_FALSE(p->complete());
      CHECK(p->lands()[0]);
      CHECK_FALSE(p->lands()[1]);
      CHECK((p->sample(1, p->t_end() + 1.0).position - Vec3(0.1, 1.0, 1.0)).norm() < 1e-9);
      // Then drone 1 alone: not on its pad, not in place; the nearest free spot, on rings
      // every 0.25 m and 16 bearings from +x counter-clockwise: at 0.25 m every point is
      // within 0.35 m of the drone on the ground (keep-out radius 0.5); at 0.5 m the bearings
      // 0 to 67.5 deg come 0.41-0.47 m from it, 90 deg, (0, 1.5), sqrt(0.1^2 + 0.5^2) =
      // 0.51 m.
      LandingRequest alone = req;
      alone.from = {req.from[1]};
      alone.pads = {req.pads[1]};
      auto q = plan_landing(alone);
      REQUIRE_MESSAGE(q.has_value(), (q ? "" : q.error()));
      CAPTURE(q->summary());
      CHECK((q->sample(0, q->t_end() + 1.0).position - Vec3(0.0, 1.5, 0.0)).norm() < 1e-9);
      CHECK(contains(q->summary(), "drone 0's pad is taken"));
      CHECK(contains(q->summary(), "it lands at (0.00, 1.50) instead"));
      CHECK(q->notes().size() == 2);  // home and in_place, each with its reason
    }
    SUBCASE("stacked drones whose pads are both taken land beside them (no hour-long hover)") {
      // Two layers over one footprint (in place impossible), a lost drone on the ground
      // between their pads: before, both held until the mission timed out.
      req.from = {SlotState::at_rest(Slot{Vec3(0, 0, -0.4), 0.0}),
                  SlotState::at_rest(Slot{Vec3(0, 0, 0.4), 0.0})};
      req.pads = {Vec3(0, -0.5, 0), Vec3(0, 0.5, 0)};
      req.keep_outs = {
          KeepOut{Vec3(-0.18, 0.0, 0.0), 0.6, std::numeric_limits<double>::infinity()}};
      auto p = plan_landing(req);
      REQUIRE_MESSAGE(p.has_value(), (p ? "" : p.error()));
      CHECK(p->complete());
      const Vec3 a = p->sample(0, p->t_end() + 1.0).position;
      const Vec3 b = p->sample(1, p->t_end() + 1.0).position;
      CHECK((a - b).head<2>().norm() >= req.d_min - 1e-9);
      CHECK((a - req.keep_outs[0].center).norm() >= 0.6 - 1e-9);
      CHECK((b - req.keep_outs[0].center).norm() >= 0.6 - 1e-9);
      double nearest = 1e9;
      for (double t = 10.0; t <= p->t_end() + 0.5; t += 0.002) {
        nearest = std::min(nearest, (p->sample(0, t).position - p->sample(1, t).position).norm());
      }
      CHECK(nearest >= req.d_min - 1e-6);
    }
    SUBCASE("a drone on the ground under the way: passed at d_min or more") {
      req.pads = {Vec3(3, -0.5, 0), Vec3(3, 0.5, 0)};
      // A lost drone's fall (a column of keep-outs to the ground) across drone 1's way.
      for (double z = 0.0; z <= 0.61; z += 0.3) {
        req.keep_outs.push_back(
            KeepOut{Vec3(1.5, 0.5, z), 0.6, std::numeric_limits<double>::infinity()});
      }
      auto p = plan_landing(req);
      REQUIRE_MESSAGE(p.has_value(), (p ? "" : p.error()));
      CHECK(p->mode() == LandingMode::home);
      double clearance = 1e9;
      for (double t = 10.0; t <= p->t_end(); t += 0.002) {
        for (std::size_t i = 0; i < 2; ++i) {
          for (const auto& k : req.keep_outs) {
            clearance =
                std::min(clearance, (p->sample(i, t).position - k.center).norm() - k.radius);
          }
        }
      }
      CHECK(clearance >= -1e-6);
      CHECK((p->sample(1, p->t_end()).position - req.pads[1]).norm() < 1e-9);
    }
  }
}
