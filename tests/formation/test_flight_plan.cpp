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
using flockd::formation::FlightPhase;
using flockd::formation::FlightPlan;
using flockd::formation::FlightPlanSpec;
using flockd::formation::kPi;
using flockd::formation::LineSegment;
using flockd::formation::Reference;
using flockd::formation::ShapeKind;
using flockd::formation::Slot;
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
    const FlightPlanSpec spec = three_drone_spec();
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
}
