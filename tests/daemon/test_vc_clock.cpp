// The VC's time scaling: tau advances at a rate s(t) in [0, 1]; pause and resume ramp s
// smoothly, so the VC slows down and stops on its own path with continuous velocity and
// acceleration (v = p'(tau) s, a = p''(tau) s^2 + p'(tau) s').
#include <doctest/doctest.h>

#include <cmath>

#include "daemon/vc_clock.hpp"
#include "tests/formation/jerk_test_support.hpp"

using namespace flockd;
using formation::Vec3;

namespace {

// 3 m straight on, then a quarter circle to the left: curvature, so p'' != 0 mid-arc.
formation::VcTrajectory line_and_arc() {
  formation::TrajectorySpec spec;
  spec.start = Vec3(0, 0, 1);
  spec.limits.max_speed = 0.5;
  spec.limits.max_accel = 1.0;
  spec.segments.push_back(formation::LineSegment{Vec3(3, 0, 1), 0.0});
  spec.segments.push_back(formation::ArcSegment{2.0, formation::kPi / 2.0, 0.0});
  auto t = formation::VcTrajectory::build(spec);
  REQUIRE_MESSAGE(t.has_value(), (t ? "" : t.error()));
  return std::move(*t);
}

formation::VcTrajectory straight_line() {
  formation::TrajectorySpec spec;
  spec.start = Vec3(0, 0, 1);
  spec.limits.max_speed = 0.5;
  spec.limits.max_accel = 1.0;
  spec.segments.push_back(formation::LineSegment{Vec3(4, 0, 1), 0.0});
  auto t = formation::VcTrajectory::build(spec);
  REQUIRE_MESSAGE(t.has_value(), (t ? "" : t.error()));
  return std::move(*t);
}

// The middle of the arc: after the line (and any turn inserted before it).
double mid_arc_tau(const formation::VcTrajectory& traj) {
  for (const auto& s : traj.segments()) {
    if (s.kind == "arc") return 0.5 * (s.t_begin + s.t_end);
  }
  FAIL("no arc segment");
  return 0.0;
}

void check_same(const formation::VcState& a, const formation::VcState& b, double tol = 1e-12) {
  CHECK((a.position - b.position).norm() <= tol);
  CHECK((a.velocity - b.velocity).norm() <= tol);
  CHECK((a.acceleration - b.acceleration).norm() <= tol);
  CHECK(std::abs(formation::wrap_angle(a.yaw - b.yaw)) <= tol);
  CHECK(std::abs(a.yaw_rate - b.yaw_rate) <= tol);
  CHECK(std::abs(a.yaw_accel - b.yaw_accel) <= tol);
}

// j = p''' s^3 + 3 p'' s s' + p' s'', checked integrated over 50 ms pieces.
void check_jerk(const daemon::VcClock& c, double t0, double t1) {
  const auto e = formation::testing::integrated_jerk_errors([&](double t) { return c.state(t); },
                                                            t0, t1, 0.05);
  CHECK(e.largest > 0.0);  // the window has jerk to check
  CHECK(e.worst < 1e-5);
  CHECK(e.worst_yaw < 1e-5);
}

// Over [t0, t1]: velocity is the derivative of position, acceleration that of velocity
// (central differences), and the VC is on its path at tau(t).
void check_kinematics(const daemon::VcClock& c, double t0, double t1) {
  const auto& traj = c.trajectory();
  constexpr double h = 1e-4;
  double worst_v = 0.0, worst_a = 0.0, worst_path = 0.0, worst_yaw = 0.0;
  for (double t = t0 + h; t <= t1 - h; t += 0.01) {
    const auto q = c.state(t);
    const auto qm = c.state(t - h), qp = c.state(t + h);
    const Vec3 v_num = (qp.position - qm.position) / (2 * h);
    const Vec3 a_num = (qp.velocity - qm.velocity) / (2 * h);
    const double yr_num = formation::wrap_angle(qp.yaw - qm.yaw) / (2 * h);
    worst_v = std::max(worst_v, (v_num - q.velocity).norm());
    worst_a = std::max(worst_a, (a_num - q.acceleration).norm());
    worst_yaw = std::max(worst_yaw, std::abs(yr_num - q.yaw_rate));
    worst_path = std::max(worst_path, (q.position - traj.sample(c.tau(t)).position).norm());
  }
  CHECK(worst_v < 1e-4);
  CHECK(worst_a < 2e-3);
  CHECK(worst_yaw < 1e-4);
  CHECK(worst_path < 1e-12);
  check_jerk(c, t0, t1);
}

}  // namespace

TEST_SUITE("vc_clock") {
  TEST_CASE("at rest at the start of the trajectory until run()") {
    const auto traj = straight_line();
    const daemon::VcClock c(traj, 2.0);
    for (double t : {2.0, 2.3, 3.0, 10.0, 100.0}) {
      CAPTURE(t);
      CHECK(c.tau(t) == 0.0);
      CHECK(c.rate(t) == 0.0);
      CHECK_FALSE(c.finished(t));
      check_same(c.state(t), traj.sample(0.0));
      CHECK(c.state(t).velocity.norm() == 0.0);
    }
    CHECK(c.at_rest(100.0));
  }

  // Was a bug: at_rest(t') was false for a ramp's duration after construction (stopped,
  // not ramping), so go() on a fresh clock ramped instead of running.
  TEST_CASE("at rest right after construction") {
    const auto traj = straight_line();
    const daemon::VcClock c(traj, 2.0);
    CHECK(c.at_rest(2.0));
    CHECK(c.at_rest(2.0 + 0.5 * c.ramp_duration()));
  }

  TEST_CASE("after run(t0) tau advances 1:1 and the state is the trajectory's") {
    const auto traj = line_and_arc();
    daemon::VcClock c(traj, 0.0);
    const double t0 = 1.5;
    c.run(t0);
    CHECK_FALSE(c.at_rest(t0 + 0.5));
    for (double dt = 0.0; dt < traj.duration(); dt += 0.37) {
      const double t = t0 + dt;
      CAPTURE(t);
      CHECK(c.tau(t) == doctest::Approx(dt).epsilon(1e-12));
      CHECK(c.rate(t) == 1.0);
      check_same(c.state(t), traj.sample(dt), 1e-9);
    }
  }

  TEST_CASE("pause: the VC decelerates smoothly and stops on its path") {
    const auto traj = line_and_arc();
    daemon::VcClock c(traj, 0.0);
    c.run(0.0);
    const double tp = mid_arc_tau(traj);  // mid-arc: p'' != 0, yaw turning
    const auto before = c.state(tp);
    REQUIRE(before.velocity.norm() > 0.3);
    REQUIRE(before.acceleration.norm() > 0.05);
    c.ramp_to(tp, 0.0);
    const double T = c.ramp_duration();
    REQUIRE(T >= 0.5);
    REQUIRE(T <= 10.0);

    // Continuous across the ramp start.
    check_same(c.state(tp), before, 1e-12);
    const auto just_after = c.state(tp + 1e-6);
    CHECK((just_after.velocity - before.velocity).norm() < 1e-5);
    CHECK((just_after.acceleration - before.acceleration).norm() < 1e-4);

    // v = p' s, a = p'' s^2 + p' s' through the ramp: the derivatives agree.
    check_kinematics(c, tp, tp + T);
    // The rate falls monotonically from 1 to 0.
    double last = 1.0;
    for (double t = tp; t <= tp + T; t += 0.01) {
      const double s = c.rate(t);
      CHECK(s <= last + 1e-12);
      CHECK(s >= 0.0);
      last = s;
    }
    // The extra deceleration p' s' stays within the trajectory's acceleration limit.
    double extra = 0.0;
    for (double t = tp; t <= tp + T; t += 0.005) {
      const auto q = c.state(t);
      const auto p = traj.sample(c.tau(t));
      const double s = c.rate(t);
      extra = std::max(extra, (q.acceleration - p.acceleration * s * s).norm());
    }
    CHECK(extra <= 1.0 + 1e-6);

    // Stopped: at rest, on the path, half a ramp of tau further on.
    CHECK_FALSE(c.at_rest(tp + 0.5 * T));
    CHECK(c.at_rest(tp + T + 1e-9));
    const double tau_stop = tp + 0.5 * T;
    CHECK(c.tau(tp + T) == doctest::Approx(tau_stop).epsilon(1e-12));
    for (double t : {tp + T, tp + T + 1.0, tp + T + 100.0}) {
      CAPTURE(t);
      CHECK(c.rate(t) == 0.0);
      CHECK(c.tau(t) == doctest::Approx(tau_stop).epsilon(1e-12));
      const auto q = c.state(t);
      CHECK(q.velocity.norm() < 1e-12);
      CHECK(q.acceleration.norm() < 1e-12);
      CHECK(std::abs(q.yaw_rate) < 1e-12);
      CHECK((q.position - traj.sample(tau_stop).position).norm() < 1e-12);
    }
    CHECK_FALSE(c.finished(tp + T + 100.0));
  }

  TEST_CASE("resume ramps the rate back to 1 and the VC flies on from where it stopped") {
    const auto traj = line_and_arc();
    daemon::VcClock c(traj, 0.0);
    c.run(0.0);
    const double tp = 3.0;  // on the line
    c.ramp_to(tp, 0.0);
    const double T = c.ramp_duration();
    const double tr = tp + T + 2.0;  // held for 2 s
    const double tau_stop = c.tau(tr);
    const auto held = c.state(tr);
    c.ramp_to(tr, 1.0);
    check_same(c.state(tr), held, 1e-12);
    CHECK(c.rate(tr) == 0.0);
    CHECK_FALSE(c.at_rest(tr + 0.01));
    check_kinematics(c, tr, tr + T);
    double last = 0.0;
    for (double t = tr; t <= tr + T; t += 0.01) {
      CHECK(c.rate(t) >= last - 1e-12);
      last = c.rate(t);
    }
    // Continuous across the ramp's end, then 1:1 again.
    const auto end_m = c.state(tr + T - 1e-6), end_p = c.state(tr + T + 1e-6);
    CHECK((end_m.velocity - end_p.velocity).norm() < 1e-5);
    CHECK((end_m.acceleration - end_p.acceleration).norm() < 1e-3);
    CHECK(c.rate(tr + T + 0.1) == 1.0);
    const double tau_after = tau_stop + 0.5 * T;
    CHECK(c.tau(tr + T) == doctest::Approx(tau_after).epsilon(1e-12));
    CHECK(c.tau(tr + T + 1.0) == doctest::Approx(tau_after + 1.0).epsilon(1e-12));
    check_same(c.state(tr + T + 1.0), traj.sample(tau_after + 1.0), 1e-9);
  }

  TEST_CASE("finished at the end; past the end the VC is at rest there") {
    const auto traj = straight_line();
    daemon::VcClock c(traj, 0.0);
    c.run(1.0);
    const double end = 1.0 + traj.duration();
    CHECK_FALSE(c.finished(end - 0.01));
    CHECK_FALSE(c.at_rest(end - 0.01));
    CHECK(c.finished(end));
    CHECK(c.at_rest(end));
    const auto last = traj.sample(traj.duration());
    CHECK((last.position - Vec3(4, 0, 1)).norm() < 1e-6);
    for (double t : {end, end + 0.5, end + 1000.0}) {
      CAPTURE(t);
      CHECK(c.finished(t));
      CHECK(c.at_rest(t));
      CHECK(c.tau(t) == traj.duration());
      CHECK(c.rate(t) == 0.0);
      const auto q = c.state(t);
      CHECK((q.position - last.position).norm() < 1e-12);
      CHECK(q.velocity.norm() < 1e-9);
      CHECK(q.acceleration.norm() < 1e-9);
    }
  }

  TEST_CASE("a pause late on the path stops at the end at the latest") {
    const auto traj = straight_line();
    daemon::VcClock c(traj, 0.0);
    c.run(0.0);
    const double tp = traj.duration() - 0.05;  // the trajectory itself is nearly at rest
    c.ramp_to(tp, 0.0);
    const double T = c.ramp_duration();
    for (double t = tp; t <= tp + T + 1.0; t += 0.01) {
      CHECK(c.tau(t) <= traj.duration());
      CHECK((c.state(t).position - traj.sample(c.tau(t)).position).norm() < 1e-12);
    }
    CHECK(c.at_rest(tp + T + 1e-9));
  }
}
