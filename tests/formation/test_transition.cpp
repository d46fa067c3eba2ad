#include <doctest/doctest.h>

#include "formation/transition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <vector>

namespace {

using flockd::formation::ArcSegment;
using flockd::formation::FormationLimits;
using flockd::formation::FormationShape;
using flockd::formation::KeepOut;
namespace formation = flockd::formation;
using flockd::formation::kPi;
using flockd::formation::LineAxis;
using flockd::formation::LineSegment;
using flockd::formation::plan_transition;
using flockd::formation::ShapeKind;
using flockd::formation::ShapeSpec;
using flockd::formation::Slot;
using flockd::formation::SlotState;
using flockd::formation::TrajectorySpec;
using flockd::formation::Transition;
using flockd::formation::TransitionLimits;
using flockd::formation::TransitionRequest;
using flockd::formation::TransitionStrategy;
using flockd::formation::VcAt;
using flockd::formation::VcState;
using flockd::formation::VcTrajectory;
using flockd::formation::Vec3;

constexpr double kInf = std::numeric_limits<double>::infinity();

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

std::vector<Slot> polygon_side(double side, std::size_t n) {
  ShapeSpec spec;
  spec.kind = ShapeKind::polygon;
  spec.side = side;
  auto s = FormationShape(spec, FormationLimits{0.5, std::nullopt}).slots(n);
  REQUIRE(s.has_value());
  return *s;
}

VcTrajectory build(const TrajectorySpec& spec) {
  auto t = VcTrajectory::build(spec);
  if (!t) FAIL("build failed: " << t.error());
  return std::move(*t);
}

// The VC flying a long straight line at 0.5 m/s along +x, yaw 0.
const VcTrajectory& straight_line() {
  static const VcTrajectory t = [] {
    TrajectorySpec spec;
    spec.start = Vec3(0, 0, 1);
    spec.limits.max_speed = 0.5;
    spec.segments = {LineSegment{Vec3(30, 0, 1), 0.0}};
    return build(spec);
  }();
  return t;
}

// A long arc, flown path-facing, so the VC turns as well as moves.
const VcTrajectory& long_arc() {
  static const VcTrajectory t = [] {
    TrajectorySpec spec;
    spec.start = Vec3(-2, 1, 1.2);
    spec.start_yaw = 0.5;
    spec.limits.max_speed = 0.6;
    spec.segments = {ArcSegment{3.0, 3.0 * kPi, 0.0}};
    return build(spec);
  }();
  return t;
}

VcAt vc_of(const VcTrajectory& t) {
  return [&t](double x) { return t.sample(x); };
}

std::vector<SlotState> at_rest(const std::vector<Slot>& s) {
  std::vector<SlotState> out;
  for (const auto& x : s) out.push_back(SlotState::at_rest(x));
  return out;
}

Transition plan_ok(const TransitionRequest& req, const TransitionLimits& lim = {}) {
  auto r = plan_transition(req, lim);
  if (!r) FAIL("plan failed: " << r.error());
  return std::move(*r);
}

// Minimum over every injective map drones -> slots of the sum of squared distances.
void brute(const std::vector<Vec3>& from, const std::vector<Vec3>& to, std::size_t i,
           std::vector<char>& used, double sum, double& best) {
  if (i == from.size()) {
    best = std::min(best, sum);
    return;
  }
  for (std::size_t j = 0; j < to.size(); ++j) {
    if (used[j]) continue;
    used[j] = 1;
    brute(from, to, i + 1, used, sum + (from[i] - to[j]).squaredNorm(), best);
    used[j] = 0;
  }
}

double brute_force_cost(const TransitionRequest& req) {
  std::vector<Vec3> from, to;
  for (const auto& s : req.from) from.push_back(s.offset);
  for (const auto& s : req.to) to.push_back(s.offset);
  std::vector<char> used(to.size(), 0);
  double best = kInf;
  brute(from, to, 0, used, 0.0, best);
  return best;
}

double plan_cost(const TransitionRequest& req, const Transition& plan) {
  double c = 0.0;
  for (std::size_t i = 0; i < req.from.size(); ++i) {
    c += (req.from[i].offset - plan.targets()[i].offset).squaredNorm();
  }
  return c;
}

// The assignment maps drones to distinct requested slots and targets() follow it.
void check_assignment(const TransitionRequest& req, const Transition& plan) {
  REQUIRE(plan.assignment().size() == req.from.size());
  REQUIRE(plan.targets().size() == req.from.size());
  std::vector<char> seen(req.to.size(), 0);
  for (std::size_t i = 0; i < req.from.size(); ++i) {
    const int j = plan.assignment()[i];
    REQUIRE(j >= 0);
    REQUIRE(static_cast<std::size_t>(j) < req.to.size());
    CHECK_FALSE(seen[static_cast<std::size_t>(j)]);
    seen[static_cast<std::size_t>(j)] = 1;
    CHECK((plan.targets()[i].offset - req.to[static_cast<std::size_t>(j)].offset).norm() == 0.0);
  }
}

// What the plan does, sampled independently of its own report.
struct Dense {
  double pair_margin = kInf;         // min over pairs and time of d - min(d_min, d_start)
  double min_separation = kInf;      // min over pairs and time
  double keep_out_clearance = kInf;  // min world distance to a sphere surface while it counts
  double max_speed = 0.0, max_accel = 0.0;  // in the VC frame
  double max_jump = 0.0;                    // largest offset change between samples
  double end_error = 0.0;                   // |offset - target| at and after t_end, plus |velocity|
};

Dense dense_check(const TransitionRequest& req, const Transition& plan, const VcAt& vc,
                  double step) {
  Dense d;
  const std::size_t n = req.from.size();
  double t_last = plan.t_end();
  for (const auto& k : req.keep_outs) {
    if (std::isfinite(k.until)) t_last = std::max(t_last, k.until);
  }
  std::vector<SlotState> s(n), prev(n);
  plan.sample_all(req.t_start, prev);
  const auto steps = static_cast<std::size_t>(std::ceil((t_last - req.t_start) / step));
  bool settled = false;  // past t_end and sampled once there: the slots no longer move
  for (std::size_t k = 0; k <= steps; ++k) {
    const double t = std::min(t_last, req.t_start + static_cast<double>(k) * step);
    if (!settled) {
      plan.sample_all(t, s);
      settled = t > plan.t_end();
      for (std::size_t i = 0; i < n; ++i) {
        d.max_jump = std::max(d.max_jump, (s[i].offset - prev[i].offset).norm());
        if (t <= plan.t_end()) {
          d.max_speed = std::max(d.max_speed, s[i].velocity.norm());
          d.max_accel = std::max(d.max_accel, s[i].acceleration.norm());
        }
        for (std::size_t j = i + 1; j < n; ++j) {
          const double dist = (s[i].offset - s[j].offset).norm();
          const double start = (req.from[i].offset - req.from[j].offset).norm();
          d.min_separation = std::min(d.min_separation, dist);
          d.pair_margin = std::min(d.pair_margin, dist - std::min(req.d_min, start));
        }
      }
      prev = s;
    }
    if (!req.keep_outs.empty()) {
      const VcState v = vc(t);
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3 world = v.pose() * s[i].offset;
        for (const auto& ko : req.keep_outs) {
          if (t > ko.until) continue;
          d.keep_out_clearance =
              std::min(d.keep_out_clearance, (world - ko.center).norm() - ko.radius);
        }
      }
    }
  }
  for (double t : {plan.t_end(), plan.t_end() + 1.0}) {
    for (std::size_t i = 0; i < n; ++i) {
      const SlotState e = plan.sample(i, t);
      d.end_error = std::max(d.end_error, (e.offset - plan.targets()[i].offset).norm() +
                                              e.velocity.norm() + e.acceleration.norm());
    }
  }
  return d;
}

// Rest-to-rest quintic in step: the peaks are 15/8 d/T and 10/sqrt(3) d/T^2.
double expected_duration(const TransitionRequest& req, const Transition& plan,
                         const TransitionLimits& lim) {
  double dmax = 0.0;
  for (std::size_t i = 0; i < req.from.size(); ++i) {
    dmax = std::max(dmax, (plan.targets()[i].offset - req.from[i].offset).norm());
  }
  return std::max({lim.min_duration, 1.875 * dmax / lim.max_relative_speed,
                   std::sqrt(10.0 / std::sqrt(3.0) * dmax / lim.max_relative_accel)});
}

// Square of side 2 minus the failed drone, at rest, to a triangle of side 2.
TransitionRequest square_to_triangle(std::size_t failed, double t_start) {
  const auto square = polygon_side(2.0, 4);
  TransitionRequest req;
  for (std::size_t i = 0; i < 4; ++i) {
    if (i != failed) req.from.push_back(SlotState::at_rest(square[i]));
  }
  req.to = polygon_side(2.0, 3);
  req.d_min = 0.5;
  req.t_start = t_start;
  req.vc_at = vc_of(straight_line());
  return req;
}

// Closest approach of two drones moving straight, in step, from a to b.
double straight_closest(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1) {
  const Vec3 d0 = a0 - b0, delta = (a1 - b1) - d0;
  const double h = std::clamp(-d0.dot(delta) / delta.squaredNorm(), 0.0, 1.0);
  return (d0 + h * delta).norm();
}

Vec3 rotz(const Vec3& v, double a) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y(),
          v.z()};
}

}  // namespace

// What the mission plans an evasion from a lost drone with (daemon/mission.cpp: the drones'
// own limits, a reshape in flight's 6 s, checks every 10 ms around a drift).
TransitionLimits evasion_limits() {
  TransitionLimits lim;
  lim.max_relative_speed = 3.0;
  lim.max_relative_accel = 4.8;
  lim.max_duration = 6.0;
  lim.check_step = 0.01;
  return lim;
}

// A request starting at t_start whose VC flies +x at 1 m/s at 1.2 m.
TransitionRequest flying_along_x(double t_start) {
  TransitionRequest req;
  req.t_start = t_start;
  req.d_min = 0.5;
  req.vc_at = [](double t) {
    VcState v;
    v.position = {t, 0.0, 1.2};
    v.velocity = {1.0, 0.0, 0.0};
    return v;
  };
  return req;
}

// A lost drone's drift as the mission makes it (radius 0.6 m growing 0.15 m/s, 30 % of the
// way braked, flying +x at 1 m/s), from `center` at t0, motors off at fall_at.
KeepOut drift_from(const Vec3& center, double t0, double fall_at) {
  KeepOut drift;
  drift.t0 = t0;
  drift.center = center;
  drift.velocity = {1.0, 0.0, 0.0};
  drift.radius = 0.6;
  drift.growth = 0.15;
  drift.fall_at = fall_at;
  drift.floor_z = 0.0;
  drift.slow = [](double) { return 0.3; };
  return drift;
}

TEST_SUITE("transition") {
  TEST_CASE("strategy names") {
    CHECK(to_string(TransitionStrategy::direct) == "direct");
    CHECK(to_string(TransitionStrategy::lengthened) == "lengthened");
    CHECK(to_string(TransitionStrategy::vertical_staged) == "vertical_staged");
    CHECK(to_string(TransitionStrategy::lateral_staged) == "lateral_staged");
    CHECK(to_string(TransitionStrategy::make_way) == "make_way");
    CHECK(to_string(TransitionStrategy::sequential) == "sequential");
  }

  TEST_CASE("square of 4 to triangle of 3 after a failure, VC flying at 0.5 m/s") {
    const TransitionLimits lim;
    for (std::size_t failed = 0; failed < 4; ++failed) {
      CAPTURE(failed);
      const TransitionRequest req = square_to_triangle(failed, 10.0);
      const Transition plan = plan_ok(req, lim);
      check_assignment(req, plan);
      CHECK(plan_cost(req, plan) == doctest::Approx(brute_force_cost(req)).epsilon(1e-12));
      CHECK(plan.strategy() == TransitionStrategy::direct);
      CHECK(plan.t_start() == 10.0);
      // The shortest blend the relative limits allow.
      CHECK(plan.duration() == doctest::Approx(expected_duration(req, plan, lim)).epsilon(1e-9));
      // Drone 0 (the front) failing leaves the longest move: 1.826 m between a side vertex
      // of the square and the triangle's front, 1.71 s at 2 m/s. The others fit in 1.5 s.
      if (failed == 0) {
        CHECK(plan.duration() == doctest::Approx(1.875 * std::sqrt(10.0 / 3.0) / 2.0));
      } else {
        CHECK(plan.duration() <= 1.5);
      }
      CHECK(plan.min_separation() >= 0.5);
      const Dense d = dense_check(req, plan, req.vc_at, 0.001);
      CHECK(d.min_separation >= 0.5);
      CHECK(d.min_separation == doctest::Approx(plan.min_separation()).epsilon(1e-3));
      CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
      CHECK(d.max_accel <= lim.max_relative_accel * 1.001);
      CHECK(d.end_error < 1e-12);
      CHECK(d.max_jump <= lim.max_relative_speed * 0.001 * 1.001);
      // The start is where the drones were.
      for (std::size_t i = 0; i < req.from.size(); ++i) {
        CHECK((plan.sample(i, 10.0).offset - req.from[i].offset).norm() < 1e-12);
        CHECK((plan.sample(i, 9.0).offset - req.from[i].offset).norm() < 1e-12);
      }
    }
  }

  TEST_CASE("square to triangle with a keep-out where the failed drone was") {
    const TransitionLimits lim;
    int would_enter = 0;
    for (std::size_t failed = 0; failed < 4; ++failed) {
      CAPTURE(failed);
      TransitionRequest req = square_to_triangle(failed, 10.0);
      const auto square = polygon_side(2.0, 4);
      const Vec3 last = straight_line().sample(10.0).pose() * square[failed].offset;
      req.keep_outs = {KeepOut{last, 0.5, 12.5}};
      const Transition plan = plan_ok(req, lim);
      CAPTURE(to_string(plan.strategy()));
      // The direct blend (the plan without the keep-out) checked against the keep-out here:
      // where it would enter the sphere the plan must be something else.
      TransitionRequest bare = req;
      bare.keep_outs.clear();
      const Transition direct = plan_ok(bare, lim);
      REQUIRE(direct.strategy() == TransitionStrategy::direct);
      if (dense_check(req, direct, req.vc_at, 0.001).keep_out_clearance < 0.0) {
        ++would_enter;
        CHECK(plan.strategy() != TransitionStrategy::direct);
      }
      check_assignment(req, plan);
      CHECK(plan.min_keep_out_clearance() >= 0.0);
      CHECK(plan.min_separation() >= 0.5 - 1e-6);
      const Dense d = dense_check(req, plan, req.vc_at, 0.001);
      CHECK(d.keep_out_clearance >= -1e-3);
      CHECK(d.min_separation >= 0.5 - 1e-3);
      CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
      CHECK(d.end_error < 1e-12);
      CHECK(plan.duration() <= lim.max_duration);
      // And at the 5 ms the plan checks itself.
      const Dense coarse = dense_check(req, plan, req.vc_at, 0.005);
      CHECK(coarse.keep_out_clearance >= -1e-3);
      CHECK(coarse.min_separation >= 0.5 - 1e-3);
    }
    // The VC carries the spot a front or side drone left backwards through the triangle's
    // slots: a direct blend would enter the sphere there (the rear one is left behind).
    CHECK(would_enter >= 3);
  }

  TEST_CASE("a keep-out on a target slot: wait it out, or refuse when it never ends") {
    // The VC holds still (turned, away from the origin); a sphere sits on the triangle's front
    // slot until t = 2.5 s.
    TransitionRequest req = square_to_triangle(2, 0.0);
    const VcTrajectory still = VcTrajectory::stationary(Vec3(4, -1, 1), 0.7);
    req.vc_at = vc_of(still);
    const Vec3 front = still.sample(0.0).pose() * req.to[0].offset;
    // 0.2 m: the square's front vertex, where drone 0 starts, is 0.26 m from that slot.
    req.keep_outs = {KeepOut{front, 0.2, 2.5}};
    const Transition plan = plan_ok(req, {});
    CAPTURE(to_string(plan.strategy()));
    CHECK(plan.strategy() != TransitionStrategy::direct);
    CHECK(plan.min_keep_out_clearance() >= 0.0);
    const Dense d = dense_check(req, plan, req.vc_at, 0.001);
    CHECK(d.keep_out_clearance >= -1e-3);
    CHECK(d.min_separation >= 0.5 - 1e-3);
    CHECK(d.end_error < 1e-12);
    // Whoever takes the front slot is there only after the sphere is gone.
    CHECK(plan.t_end() >= 2.5);

    // Forever: no plan can end inside the sphere. (A short max_duration keeps the search for
    // a plan that does not exist short.)
    req.keep_outs[0].until = kInf;
    TransitionLimits quick;
    quick.max_duration = 5.0;
    auto never = plan_transition(req, quick);
    REQUIRE_FALSE(never.has_value());
    CAPTURE(never.error());
    CHECK(contains(never.error(), "no safe transition found"));
    CHECK(contains(never.error(), "keep-out 0"));
  }

  TEST_CASE("drones that must pass each other get a safe non-direct plan") {
    TransitionLimits lim;
    SUBCASE("two drones, the pair turning by 80 deg") {
      TransitionRequest req;
      req.d_min = 0.5;
      req.from = at_rest({{Vec3(0.3, 0, 0), 0.0}, {Vec3(-0.3, 0, 0), 0.0}});
      const double a = 80.0 * kPi / 180.0;
      req.to = {{rotz(Vec3(0.3, 0, 0), a), 0.0}, {rotz(Vec3(-0.3, 0, 0), a), 0.0}};
      // The optimal assignment keeps each drone's own side, and the straight blend
      // squeezes the pair to 0.6 cos 40 deg = 0.46 m.
      CHECK(straight_closest(req.from[0].offset, req.to[0].offset, req.from[1].offset,
                             req.to[1].offset) == doctest::Approx(0.6 * std::cos(a / 2.0)));
      const Transition plan = plan_ok(req, lim);
      CHECK(plan.assignment() == std::vector<int>{0, 1});
      CHECK(plan.strategy() != TransitionStrategy::direct);
      CHECK(plan.min_separation() >= 0.5 - 1e-6);
      const Dense d = dense_check(req, plan, {}, 0.001);
      CHECK(d.min_separation >= 0.5 - 1e-3);
      CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
      CHECK(d.end_error < 1e-12);
      CHECK(d.max_jump <= lim.max_relative_speed * 0.001 * 1.001);
    }
    SUBCASE("three drones in a line turning by 80 deg about the middle one") {
      TransitionRequest req;
      req.d_min = 0.5;
      ShapeSpec line;
      line.kind = ShapeKind::line;
      line.spacing = 0.6;
      line.axis = LineAxis::lateral;
      auto from = FormationShape(line, FormationLimits{0.5, std::nullopt}).slots(3);
      line.phase = -80.0 * kPi / 180.0;
      auto to = FormationShape(line, FormationLimits{0.5, std::nullopt}).slots(3);
      REQUIRE(from.has_value());
      REQUIRE(to.has_value());
      req.from = at_rest(*from);
      req.to = *to;
      const Transition plan = plan_ok(req, lim);
      CHECK(plan_cost(req, plan) == doctest::Approx(brute_force_cost(req)).epsilon(1e-12));
      // The direct blend of that assignment would break d_min.
      double closest = kInf;
      for (std::size_t i = 0; i < 3; ++i) {
        for (std::size_t j = i + 1; j < 3; ++j) {
          closest =
              std::min(closest, straight_closest(req.from[i].offset, plan.targets()[i].offset,
                                                 req.from[j].offset, plan.targets()[j].offset));
        }
      }
      CHECK(closest < 0.5);
      CHECK(plan.strategy() != TransitionStrategy::direct);
      CHECK(plan.min_separation() >= 0.5 - 1e-6);
      const Dense d = dense_check(req, plan, {}, 0.001);
      CHECK(d.min_separation >= 0.5 - 1e-3);
      CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
      CHECK(d.end_error < 1e-12);
    }
  }

  TEST_CASE("a lost drone in a layer: the drones in its way step aside, away from it") {
    // Two layers 0.8 m apart flying +x at 1 m/s (the VC at 1.2 m): the top one's front
    // drone is lost, 0.3 s before the plan starts, at (0.69, 0, 0.4) in the VC frame. In
    // the VC frame it falls back through the top layer if it slows, then falls through the
    // bottom one. The new slots (a square in the x-z plane) are on its line: every plan that
    // goes there first crosses it (a 1-0-9 layered loss in a random sweep came 0.42 m).
    TransitionRequest req = flying_along_x(10.0);
    req.from = at_rest({{{-0.35, -0.6, 0.4}, 0.0},
                        {{-0.35, 0.6, 0.4}, 0.0},
                        {{0.6, 0.0, -0.4}, 0.0},
                        {{-0.6, 0.0, -0.4}, 0.0}});
    req.to = {{{-0.6, 0.0, 0.4}, 0.0},
              {{0.6, 0.0, 0.4}, 0.0},
              {{0.6, 0.0, -0.4}, 0.0},
              {{-0.6, 0.0, -0.4}, 0.0}};
    KeepOut drift = drift_from({9.7 + 0.69, 0.0, 1.6}, 9.7, 11.7);
    // On the floor at 11.7 + sqrt(2 * 1.6 / 9.81) = 12.2711 s, 2.5711 s after t0; its
    // radius then is 0.6 + 0.15 * 2.5711 = 0.9857 m, and the drones wait 0.1 m outside it.
    drift.until = 13.2711;
    req.keep_outs = {drift};
    req.best_effort = true;
    const Transition plan = plan_ok(req, evasion_limits());
    CAPTURE(to_string(plan.strategy()));
    REQUIRE(plan.strategy() == TransitionStrategy::make_way);
    CHECK(plan.keeps_clear());
    // Where they wait, by hand: the line through the lost drone along the VC's motion is
    // y = 0; each moves to 1.0857 m from it on its own side (the two right behind or below
    // it, at y = 0, to the side away from the formation's middle: there, +y).
    const double reach = 0.6 + 0.15 * (2.0 + std::sqrt(2.0 * 1.6 / 9.81)) + 0.1;
    const std::vector<Vec3> wait = {
        {-0.35, -reach, 0.4}, {-0.35, reach, 0.4}, {0.6, reach, -0.4}, {-0.6, reach, -0.4}};
    REQUIRE(plan.stages().size() >= 2);
    for (std::size_t i = 0; i < 4; ++i) {
      CAPTURE(i);
      CHECK((plan.stages()[0].to[i].offset - wait[i]).norm() < 1e-9);
    }
    // Checked here every millisecond against the drift's reach, every drone, until it stops
    // mattering: clear of it (of the radius it has when the plan starts, 0.645 m: what the
    // planner holds a plan to), and of each other.
    double worst = kInf, closest = kInf;
    std::vector<SlotState> s(4);
    for (double t = req.t_start; t <= drift.until; t += 0.001) {
      plan.sample_all(t, s);
      const VcState v = req.vc_at(t);
      const double grown = 0.15 * (std::min(t, 12.2711) - req.t_start);
      for (std::size_t i = 0; i < 4; ++i) {
        worst = std::min(worst, drift.clearance(v.pose() * s[i].offset, t) + grown);
        for (std::size_t j = i + 1; j < 4; ++j)
          closest = std::min(closest, (s[i].offset - s[j].offset).norm());
      }
    }
    CHECK(worst >= -1e-3);
    CHECK(closest >= 0.5 - 1e-3);
    CHECK(plan.duration() <= 6.0);
  }

  TEST_CASE("rise_slots: the drones in a drift's way climb just over its reach") {
    // A flat ring's neighbours, flying +x at 1 m/s at 1.2 m: a drift (radius 0.6 m, growing
    // 0.15 m/s, motors off 2 s after t0) at (0.4, 0.33, 0) in the VC frame. The drone 0.4 m
    // behind it and 0.33 m aside is in its way (behind its front, 0.33 m < its reach aside,
    // not above it); the one 1.2 m aside is not. By hand, its reach is
    // 0.6 + 0.15 * (2 + sqrt(2 * 1.2 / 9.81)) + 0.1 = 1.0742 m: the one in the way climbs
    // to that height over the drift, straight up; the other stays.
    TransitionRequest req = flying_along_x(10.0);
    req.from = at_rest({{{0.0, 0.0, 0.0}, 0.0}, {{0.4, -0.87, 0.0}, 0.0}});
    req.keep_outs = {drift_from({10.4, 0.33, 1.2}, 10.0, 12.0)};
    const double reach = 0.6 + 0.15 * (2.0 + std::sqrt(2.0 * 1.2 / 9.81)) + 0.1;
    const auto up = rise_slots(req);
    REQUIRE(up.has_value());
    CHECK((up->at(0).offset - Vec3(0.0, 0.0, reach)).norm() < 1e-9);
    CHECK((up->at(1).offset - Vec3(0.4, -0.87, 0.0)).norm() < 1e-9);
    SUBCASE("one below the drift: climbing cannot help it") {
      req.from[1].offset = {0.2, 0.3, -0.8};
      CHECK_FALSE(rise_slots(req).has_value());
    }
    SUBCASE("nobody in its way") {
      req.from[0].offset = {0.0, -1.5, 0.0};
      CHECK_FALSE(rise_slots(req).has_value());
    }
  }

  TEST_CASE("the ground: no plan takes a drone below it, however it starts") {
    // One drone 0.5 m up (the VC at 1.2 m, the slot at -0.7), sinking at 3 m/s, to stop
    // where it is. The shortest blend from that motion carries it below the VC frame's
    // -1.2 (the floor at world z = 0) before it comes back; with the ground at 0.1 m, any
    // plan returned keeps it above that, checked here every millisecond.
    TransitionLimits lim;
    lim.max_relative_speed = 3.0;
    lim.max_relative_accel = 4.8;
    TransitionRequest req;
    req.t_start = 0.0;
    req.d_min = 0.5;
    req.vc_at = [](double) {
      VcState v;
      v.position = {0.0, 0.0, 1.2};
      return v;
    };
    SlotState s = SlotState::at_rest({{0.0, 0.0, -0.7}, 0.0});
    s.velocity = {0.0, 0.0, -3.0};
    req.from = {s};
    req.to = {{{0.0, 0.0, -0.7}, 0.0}};
    const auto lowest = [&](const Transition& plan) {
      double z = kInf;
      for (double t = plan.t_start(); t <= plan.t_end(); t += 0.001)
        z = std::min(z, 1.2 + plan.sample(0, t).offset.z());
      return z;
    };
    const Transition free = plan_ok(req, lim);
    CHECK(lowest(free) < 0.0);  // the check below can fail: without a ground it goes under
    req.ground = 0.1;
    const auto held = plan_transition(req, lim);
    if (held) {
      CHECK(lowest(*held) >= 0.1 - 1e-3);
    } else {
      CAPTURE(held.error());
      CHECK(held.error().find("ground") != std::string::npos);
    }
  }

  TEST_CASE("best effort around a drift: into the arena's margin at worst, never its walls") {
    // A column flying +x at 1 m/s along y = 0, 0.5 m under the ceiling's margin, beside a
    // wall at y = 0.9 (margin 0.3 m); its leader lost 0.3 s ago, its follower 0.55 m behind
    // it and already inside its reach. No plan keeps clear of that: the one chosen may go
    // into the margin, but no drone may pass the wall or the ceiling itself.
    for (const double wall_y : {0.9, -0.9}) {
      CAPTURE(wall_y);
      formation::ArenaSpec room;
      room.min = {-50.0, wall_y > 0 ? -20.0 : wall_y, 0.0};
      room.max = {50.0, wall_y > 0 ? wall_y : 20.0, 2.0};
      room.margin = 0.3;
      TransitionRequest req;
      req.t_start = 10.0;
      req.d_min = 0.5;
      req.best_effort = true;
      req.vc_at = [](double t) {
        VcState v;
        v.position = {t, 0.0, 1.2};
        v.velocity = {1.0, 0.0, 0.0};
        return v;
      };
      req.from = at_rest({{{-0.55, 0.0, 0.0}, 0.0}, {{-1.35, 0.0, 0.0}, 0.0}});
      req.to = {{{0.0, 0.0, 0.0}, 0.0}, {{-0.8, 0.0, 0.0}, 0.0}};
      KeepOut drift;
      drift.t0 = 9.7;
      drift.center = {9.7, 0.0, 1.2};
      drift.velocity = {1.0, 0.0, 0.0};
      drift.radius = 0.6;
      drift.growth = 0.15;
      drift.fall_at = 11.7;
      drift.slow = [](double) { return 0.3; };
      drift.until = 13.2;
      req.keep_outs = {drift, KeepOut::outside(room)};
      const Transition plan = plan_ok(req, evasion_limits());
      CAPTURE(to_string(plan.strategy()));
      CHECK_FALSE(plan.keeps_clear());
      // Every millisecond, every drone: inside the walls and under the ceiling (the margin
      // may be used, not more).
      double worst_wall = kInf, worst_ceiling = kInf;
      std::vector<SlotState> s(2);
      for (double t = req.t_start; t <= plan.t_end() + 1.0; t += 0.001) {
        plan.sample_all(t, s);
        for (std::size_t i = 0; i < 2; ++i) {
          const Vec3 p = req.vc_at(t).pose() * s[i].offset;
          worst_wall = std::min(worst_wall, wall_y > 0 ? wall_y - p.y() : p.y() - wall_y);
          worst_ceiling = std::min(worst_ceiling, 2.0 - p.z());
        }
      }
      CHECK(worst_wall >= -1e-9);
      CHECK(worst_ceiling >= -1e-9);
    }
  }

  TEST_CASE("a pair closer than d_min at the start may not get closer") {
    TransitionRequest req;
    req.d_min = 0.5;
    req.from = at_rest({{Vec3(0.15, 0, 0), 0.0}, {Vec3(-0.15, 0, 0), 0.0}});
    req.to = {{Vec3(1, 0, 0), 0.0}, {Vec3(-1, 0, 0), 0.0}};
    const Transition plan = plan_ok(req, {});
    CHECK(plan.strategy() == TransitionStrategy::direct);
    const Dense d = dense_check(req, plan, {}, 0.001);
    CHECK(d.pair_margin >= -1e-9);
    CHECK(d.min_separation == doctest::Approx(0.3));
  }

  TEST_CASE("assignment is optimal against brute force") {
    std::mt19937 rng(4242);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    std::uniform_int_distribution<int> nd(1, 5), extra(0, 2);
    for (int k = 0; k < 100; ++k) {
      TransitionRequest req;
      req.d_min = 0.0;  // only the assignment matters here
      const int n = nd(rng), m = n + extra(rng);
      for (int i = 0; i < n; ++i)
        req.from.push_back(SlotState::at_rest({Vec3(u(rng), u(rng), 0), 0}));
      for (int j = 0; j < m; ++j) req.to.push_back({Vec3(u(rng), u(rng), 0.5 * u(rng)), 0});
      const Transition plan = plan_ok(req, {});
      check_assignment(req, plan);
      CHECK(plan_cost(req, plan) == doctest::Approx(brute_force_cost(req)).epsilon(1e-12));
    }
  }

  TEST_CASE("a transition from moving slots continues their motion smoothly") {
    // Halfway through one transition, re-plan to another shape.
    const TransitionLimits lim;
    TransitionRequest first;
    first.d_min = 0.5;
    first.from = at_rest(polygon_side(1.0, 4));
    first.to = polygon_side(1.6, 4);
    const Transition a = plan_ok(first, lim);
    const double t_mid = 0.5 * (a.t_start() + a.t_end());
    TransitionRequest second;
    second.d_min = 0.5;
    second.t_start = t_mid;
    second.from.resize(4);
    a.sample_all(t_mid, second.from);
    REQUIRE(second.from[0].velocity.norm() > 0.1);
    second.to = polygon_side(0.8, 5);
    const Transition b = plan_ok(second, lim);
    check_assignment(second, b);
    // Position, velocity continuous at the hand-over.
    constexpr double h = 1e-4;
    for (std::size_t i = 0; i < 4; ++i) {
      const SlotState s0 = b.sample(i, t_mid), s1 = b.sample(i, t_mid + h);
      CHECK((s0.offset - second.from[i].offset).norm() < 1e-12);
      CHECK((s0.velocity - second.from[i].velocity).norm() < 1e-9);
      CHECK(((s1.offset - s0.offset) / h - second.from[i].velocity).norm() < 1e-2);
      CHECK((s1.velocity - second.from[i].velocity).norm() < 4.0 * lim.max_relative_accel * h);
    }
    const Dense d = dense_check(second, b, {}, 0.001);
    CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
    CHECK(d.max_accel <= lim.max_relative_accel * 1.001);
    CHECK(d.pair_margin >= -1e-3);
    CHECK(d.end_error < 1e-12);
  }

  TEST_CASE("errors and trivial requests") {
    TransitionRequest req;
    req.from = at_rest(polygon_side(1.0, 4));
    req.to = polygon_side(1.0, 3);
    auto few = plan_transition(req, {});
    REQUIRE_FALSE(few.has_value());
    CHECK(contains(few.error(), "4 drones but only 3 slots"));

    req.to = polygon_side(1.0, 4);
    req.keep_outs = {KeepOut{Vec3(5, 5, 5), 0.5, kInf}};
    auto no_vc = plan_transition(req, {});
    REQUIRE_FALSE(no_vc.has_value());
    CHECK(contains(no_vc.error(), "VC"));

    TransitionRequest empty;
    empty.t_start = 3.0;
    auto e = plan_transition(empty, {});
    REQUIRE(e.has_value());
    CHECK(e->duration() == 0.0);
    CHECK(e->t_end() == 3.0);

    // Already in place: a minimal-duration hold, exactly at the slots.
    TransitionRequest same;
    same.from = at_rest(polygon_side(1.0, 3));
    same.to = polygon_side(1.0, 3);
    const Transition s = plan_ok(same, {});
    CHECK(s.duration() == doctest::Approx(TransitionLimits{}.min_duration));
    CHECK(s.assignment() == std::vector<int>{0, 1, 2});
    const Dense d = dense_check(same, s, {}, 0.001);
    CHECK(d.max_jump < 1e-12);

    // Too long for max_duration.
    TransitionLimits slow;
    slow.max_relative_speed = 0.1;
    slow.max_duration = 5.0;
    TransitionRequest far;
    far.from = at_rest({{Vec3(0, 0, 0), 0.0}});
    far.to = {{Vec3(3, 0, 0), 0.0}};
    auto f = plan_transition(far, slow);
    REQUIRE_FALSE(f.has_value());
    CHECK(contains(f.error(), "max_duration"));
  }

  TEST_CASE("yaw blends the short way to the slot's yaw") {
    TransitionRequest req;
    req.from = {SlotState::at_rest({Vec3(0, 0, 0), 3.0})};
    req.to = {{Vec3(0.5, 0, 0), -3.0}};
    const Transition plan = plan_ok(req, {});
    const SlotState mid = plan.sample(0, 0.5 * plan.t_end());
    // From 3.0 to -3.0 through pi: the yaw goes up, not down through 0.
    CHECK(mid.yaw > 3.0);
    CHECK(mid.yaw_rate > 0.0);
    const SlotState end = plan.sample(0, plan.t_end());
    CHECK(std::cos(end.yaw) == doctest::Approx(std::cos(-3.0)));
    CHECK(std::sin(end.yaw) == doctest::Approx(std::sin(-3.0)));
  }

  TEST_CASE("property: every plan returned is safe when checked densely") {
    std::mt19937 rng(20240611);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    // A reshape in flight that needs more than 5 s is refused; this also bounds how long a
    // refusal takes to search (the search's cost grows with the square of max_duration).
    TransitionLimits lim;
    lim.max_duration = 5.0;
    constexpr double d_min = 0.5;
    int ok = 0, failed = 0, with_keep_out = 0, not_direct = 0, cases = 0;
    std::string first_error;
    for (int c = 0; c < 200; ++c) {
      CAPTURE(c);
      ++cases;
      const int n = std::uniform_int_distribution<int>(2, 8)(rng);
      const bool keep_out = unit(rng) < 0.3;
      // Start offsets at least d_min apart (one more when a drone is to fail).
      std::vector<Vec3> starts;
      const int want = n + (keep_out ? 1 : 0);
      while (static_cast<int>(starts.size()) < want) {
        const Vec3 p(4.0 * unit(rng) - 2.0, 4.0 * unit(rng) - 2.0, 0.6 * unit(rng) - 0.3);
        bool far_enough = true;
        for (const auto& q : starts) far_enough = far_enough && (p - q).norm() >= d_min;
        if (far_enough) starts.push_back(p);
      }
      // A feasible target shape with a random spacing.
      ShapeSpec shape;
      const int kind = std::uniform_int_distribution<int>(0, 2)(rng);
      const int slots = n + std::uniform_int_distribution<int>(0, 1)(rng);
      if (kind == 0) {
        shape.kind = ShapeKind::polygon;
        shape.radius = d_min / (2.0 * std::sin(kPi / std::max(2, slots))) * (1.0 + 0.6 * unit(rng));
      } else if (kind == 1) {
        shape.kind = ShapeKind::line;
        shape.spacing = d_min * (1.0 + unit(rng));
        shape.axis = unit(rng) < 0.5 ? LineAxis::lateral : LineAxis::longitudinal;
      } else {
        shape.kind = ShapeKind::grid;
        shape.spacing = d_min * (1.0 + unit(rng));
      }
      shape.phase = unit(rng) < 0.3 ? 2.0 * kPi * unit(rng) : 0.0;
      auto targets = FormationShape(shape, FormationLimits{d_min, std::nullopt})
                         .slots(static_cast<std::size_t>(slots));
      REQUIRE(targets.has_value());

      const VcTrajectory& traj = unit(rng) < 0.5 ? straight_line() : long_arc();
      TransitionRequest req;
      req.d_min = d_min;
      req.to = *targets;
      req.t_start = (traj.duration() - 12.0) * unit(rng);
      req.vc_at = vc_of(traj);
      std::size_t dead = 0;
      if (keep_out) dead = std::uniform_int_distribution<std::size_t>(0, starts.size() - 1)(rng);
      for (std::size_t i = 0; i < starts.size(); ++i) {
        if (keep_out && i == dead) continue;
        req.from.push_back(SlotState::at_rest({starts[i], 0.0}));
      }
      if (keep_out) {
        ++with_keep_out;
        const Vec3 world = traj.sample(req.t_start).pose() * starts[dead];
        req.keep_outs = {KeepOut{world, 0.4, req.t_start + 1.0 + 2.0 * unit(rng)}};
      }

      auto r = plan_transition(req, lim);
      if (!r) {
        ++failed;
        if (first_error.empty()) first_error = r.error();
        continue;
      }
      ++ok;
      if (r->strategy() != TransitionStrategy::direct) ++not_direct;
      check_assignment(req, *r);
      if (req.to.size() <= 7) {
        CHECK(plan_cost(req, *r) == doctest::Approx(brute_force_cost(req)).epsilon(1e-9));
      }
      const Dense d = dense_check(req, *r, req.vc_at, 0.005);
      CHECK(d.pair_margin >= -1e-3);
      if (keep_out) CHECK(d.keep_out_clearance >= -1e-3);
      CHECK(d.max_speed <= lim.max_relative_speed * 1.001);
      CHECK(d.max_accel <= lim.max_relative_accel * 1.001);
      CHECK(d.end_error < 1e-12);
      CHECK(r->duration() <= lim.max_duration + 1e-9);
      // The plan's own report is no rosier than what it does.
      CHECK(r->min_separation() <= d.min_separation + 1e-3);
    }
    MESSAGE("property: " << ok << " ok, " << failed << " refused (" << first_error << "), "
                         << with_keep_out << " with a keep-out, " << not_direct
                         << " not direct, of " << cases);
    CHECK(ok >= 180);
  }

  TEST_CASE("property: re-planning from moving slots stays safe") {
    // A first transition, interrupted at a random time by a second to another shape; in one
    // case out of six with a keep-out on the way, the VC flying the straight line.
    std::mt19937 rng(777);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    TransitionLimits lim;
    lim.max_duration = 5.0;
    constexpr double d_min = 0.5;
    int ok = 0, plain = 0, plain_ok = 0, with_keep_out = 0, keep_out_ok = 0;
    constexpr int kCases = 36;
    for (int c = 0; c < kCases; ++c) {
      CAPTURE(c);
      const int n = std::uniform_int_distribution<int>(2, 6)(rng);
      auto shape = [&](int slots) {
        ShapeSpec s;
        if (unit(rng) < 0.5) {
          s.kind = ShapeKind::polygon;
          s.radius = d_min / (2.0 * std::sin(kPi / std::max(2, slots))) * (1.0 + unit(rng));
        } else {
          s.kind = ShapeKind::grid;
          s.spacing = d_min * (1.0 + unit(rng));
        }
        s.phase = 2.0 * kPi * unit(rng);
        auto r = FormationShape(s, FormationLimits{d_min, std::nullopt})
                     .slots(static_cast<std::size_t>(slots));
        REQUIRE(r.has_value());
        return *r;
      };
      TransitionRequest first;
      first.d_min = d_min;
      first.t_start = 5.0;
      first.from = at_rest(shape(n));
      first.to = shape(n);
      auto a = plan_transition(first, lim);
      REQUIRE(a.has_value());
      TransitionRequest second;
      second.d_min = d_min;
      second.t_start = a->t_start() + unit(rng) * a->duration();
      second.from.resize(static_cast<std::size_t>(n));
      a->sample_all(second.t_start, second.from);
      second.to = shape(n + std::uniform_int_distribution<int>(0, 1)(rng));
      const bool keep_out = c % 6 == 5;
      if (keep_out) {
        // Somewhere between a drone and a slot, in the VC frame at the start.
        const auto i = std::uniform_int_distribution<std::size_t>(0, second.from.size() - 1)(rng);
        const Vec3 centre = second.from[i].offset +
                            unit(rng) * (second.to[i].offset - second.from[i].offset) +
                            Vec3(0.6 * unit(rng) - 0.3, 0.6 * unit(rng) - 0.3, 0.0);
        second.vc_at = vc_of(straight_line());
        second.keep_outs = {KeepOut{straight_line().sample(second.t_start).pose() * centre, 0.25,
                                    second.t_start + 0.5 + 2.0 * unit(rng)}};
        ++with_keep_out;
      } else {
        ++plain;
      }
      auto b = plan_transition(second, lim);
      if (!b) continue;
      ++ok;
      if (keep_out) {
        ++keep_out_ok;
      } else {
        ++plain_ok;
      }
      check_assignment(second, *b);
      const Dense d = dense_check(second, *b, second.vc_at, 0.0025);
      CHECK(d.pair_margin >= -1e-3);
      if (keep_out) CHECK(d.keep_out_clearance >= -1e-3);
      // From a moving start the duration is searched on 65 samples of each blend with 0.1 %
      // slack, so the true peak between those samples may be a little higher.
      CHECK(d.max_speed <= lim.max_relative_speed * 1.01);
      CHECK(d.max_accel <= lim.max_relative_accel * 1.01);
      CHECK(d.end_error < 1e-12);
      for (std::size_t i = 0; i < second.from.size(); ++i) {
        const SlotState s0 = b->sample(i, second.t_start);
        CHECK((s0.offset - second.from[i].offset).norm() < 1e-12);
        CHECK((s0.velocity - second.from[i].velocity).norm() < 1e-9);
      }
    }
    MESSAGE("re-plan property: " << plain_ok << " of " << plain << " planned without keep-outs, "
                                 << keep_out_ok << " of " << with_keep_out << " with");
    CHECK(plain_ok >= plain * 9 / 10);
    CHECK(keep_out_ok > 0);
  }

  TEST_CASE("a path keep-out: along its samples, then a ballistic fall, by hand") {
    // A lost drone flying its uploaded trajectory on (onboard mode): 1 m/s along x at 1.5 m,
    // motors off at t = 1 s. Then it keeps 1 m/s across while it falls from 1.5 m:
    // sqrt(2 x 1.5 / 9.81) = 0.5530 s, landing at x = 1.5530.
    KeepOut k;
    k.radius = 0.6;
    k.t0 = 0.0;
    k.fall_at = 1.0;
    k.floor_z = 0.0;
    for (int i = 0; i <= 10; ++i) k.path.emplace_back(0.1 * i, Vec3(0.1 * i, 0.0, 1.5));
    k.center = k.path.front().second;
    CHECK(k.drifts());
    CHECK(k.down_at() == doctest::Approx(1.0 + std::sqrt(3.0 / 9.81)));
    const auto [a, b] = k.ends_at(0.55);
    CHECK((a - Vec3(0.55, 0.0, 1.5)).norm() < 1e-12);
    CHECK((b - a).norm() < 1e-12);
    // 0.2 s into the fall: 0.2 m further, 0.5 x 9.81 x 0.04 = 0.1962 m lower.
    CHECK((k.ends_at(1.2).first - Vec3(1.2, 0.0, 1.5 - 0.1962)).norm() < 1e-9);
    // Down, and it stays there.
    const Vec3 down(1.0 + std::sqrt(3.0 / 9.81), 0.0, 0.0);
    CHECK((k.ends_at(2.0).first - down).norm() < 1e-9);
    CHECK((k.ends_at(5.0).first - down).norm() < 1e-9);
    // Before its first sample it is at the first.
    CHECK((k.ends_at(-1.0).first - Vec3(0.0, 0.0, 1.5)).norm() < 1e-12);
    CHECK(k.clearance(Vec3(0.55, 0.3, 1.5), 0.55) == doctest::Approx(0.3 - 0.6));
  }
}
