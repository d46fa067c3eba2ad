#include <doctest/doctest.h>

#include "formation/references.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace {

using flockd::formation::ArcSegment;
using flockd::formation::compute_references;
using flockd::formation::Figure8Segment;
using flockd::formation::FormationLimits;
using flockd::formation::FormationShape;
using flockd::formation::kPi;
using flockd::formation::LineSegment;
using flockd::formation::Pose;
using flockd::formation::Reference;
using flockd::formation::reference_for;
using flockd::formation::ShapeKind;
using flockd::formation::ShapeSpec;
using flockd::formation::Slot;
using flockd::formation::SlotState;
using flockd::formation::TrajectorySpec;
using flockd::formation::VcState;
using flockd::formation::VcTrajectory;
using flockd::formation::Vec3;
using flockd::formation::wrap_angle;
using flockd::formation::YawMode;

VcState vc_at(const Vec3& p, const Vec3& v, const Vec3& a, double yaw, double w, double alpha) {
  VcState s;
  s.position = p;
  s.velocity = v;
  s.acceleration = a;
  s.yaw = yaw;
  s.yaw_rate = w;
  s.yaw_accel = alpha;
  return s;
}

SlotState slot_at(const Vec3& r) {
  return SlotState::at_rest(Slot{r, 0.0});
}

// A curved, climbing, turning trajectory.
VcTrajectory curved() {
  TrajectorySpec spec;
  spec.start = Vec3(1, -2, 1);
  spec.start_yaw = 0.2;
  spec.yaw = YawMode::path_facing;
  spec.limits.max_speed = 0.8;
  spec.segments = {ArcSegment{1.2, kPi, 0.5}, Figure8Segment{3.0, 2.0, -0.3},
                   LineSegment{Vec3(0, 0, 1.5), 0.0}, ArcSegment{0.7, -1.5 * kPi, 0.0}};
  auto t = VcTrajectory::build(spec);
  if (!t) FAIL("build failed: " << t.error());
  return std::move(*t);
}

std::vector<Slot> layered_slots() {
  ShapeSpec spec;
  spec.kind = ShapeKind::layers;
  spec.layer_count = 2;
  spec.layer_spacing = 0.6;
  spec.radius = 1.0;
  FormationLimits lim;
  lim.d_min = 0.5;
  auto s = FormationShape(spec, lim).slots(7);
  REQUIRE(s.has_value());
  return *s;
}

}  // namespace

TEST_SUITE("references") {
  TEST_CASE("VC spinning in place: speed w r, centripetal w^2 r toward the centre") {
    for (double w : {0.5, -1.0, 2.0}) {
      CAPTURE(w);
      const VcState vc = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.0, w, 0.0);
      const Reference r = reference_for(vc, slot_at(Vec3(1, 0, 0)));
      CHECK((r.position - Vec3(1, 0, 0)).norm() < 1e-15);
      CHECK((r.velocity - Vec3(0, w, 0)).norm() < 1e-15);
      CHECK(r.velocity.norm() == doctest::Approx(std::abs(w)));
      CHECK((r.acceleration - Vec3(-w * w, 0, 0)).norm() < 1e-15);
      CHECK(r.yaw_rate == w);

      // Slot at radius 2, VC facing +y: the slot sits at (0, 2), moves along -x for w > 0.
      const VcState turned = vc_at(Vec3(3, 4, 1), Vec3::Zero(), Vec3::Zero(), kPi / 2.0, w, 0.0);
      const Reference q = reference_for(turned, slot_at(Vec3(2, 0, 0)));
      CHECK((q.position - Vec3(3, 6, 1)).norm() < 1e-12);
      CHECK((q.velocity - Vec3(-2.0 * w, 0, 0)).norm() < 1e-12);
      CHECK((q.acceleration - Vec3(0, -2.0 * w * w, 0)).norm() < 1e-12);
      CHECK(q.yaw == doctest::Approx(kPi / 2.0));
    }
  }

  TEST_CASE("a slot on the spin axis only translates") {
    const VcState vc = vc_at(Vec3(1, 1, 1), Vec3(0.3, 0, 0), Vec3(0, 0.2, 0), 0.4, 1.5, 0.7);
    const Reference r = reference_for(vc, slot_at(Vec3(0, 0, 0.8)));
    CHECK((r.position - Vec3(1, 1, 1.8)).norm() < 1e-15);
    CHECK((r.velocity - Vec3(0.3, 0, 0)).norm() < 1e-15);
    CHECK((r.acceleration - Vec3(0, 0.2, 0)).norm() < 1e-15);
  }

  TEST_CASE("angular acceleration adds alpha x r") {
    const VcState vc = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.0, 0.0, 0.8);
    const Reference r = reference_for(vc, slot_at(Vec3(1.5, 0, 0)));
    CHECK(r.velocity.norm() < 1e-15);
    CHECK((r.acceleration - Vec3(0, 1.2, 0)).norm() < 1e-15);
  }

  TEST_CASE("translation only: the VC's velocity and acceleration, rotated offset") {
    const VcState vc =
        vc_at(Vec3(5, 0, 2), Vec3(0.5, -0.2, 0.1), Vec3(0.1, 0.3, -0.2), kPi, 0.0, 0.0);
    SlotState s = slot_at(Vec3(1, 0.5, -0.25));
    s.yaw = 0.5;
    s.yaw_rate = 0.25;
    const Reference r = reference_for(vc, s);
    CHECK((r.position - Vec3(4, -0.5, 1.75)).norm() < 1e-12);
    CHECK((r.velocity - vc.velocity).norm() < 1e-15);
    CHECK((r.acceleration - vc.acceleration).norm() < 1e-15);
    // Yaw wraps to (-pi, pi].
    CHECK(r.yaw == doctest::Approx(-kPi + 0.5));
    CHECK(r.yaw_rate == 0.25);
  }

  TEST_CASE("reference yaw is wrapped whatever the VC's and the slot's yaw") {
    // The VC's yaw is continuous (unwrapped) along a trajectory: it can be many turns.
    for (double vc_yaw : {0.5, 0.5 + 6.0 * kPi, 0.5 - 10.0 * kPi, kPi, -kPi, 3.0}) {
      for (double slot_yaw : {0.0, 3.0, -3.0, kPi, 7.0, -20.0}) {
        CAPTURE(vc_yaw);
        CAPTURE(slot_yaw);
        const VcState vc = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), vc_yaw, 0.0, 0.0);
        SlotState s = slot_at(Vec3(1, 0, 0));
        s.yaw = slot_yaw;
        const Reference r = reference_for(vc, s);
        CHECK(r.yaw > -kPi);
        CHECK(r.yaw <= kPi);
        // The same angle, 2 pi apart or not: its cosine and sine agree to rounding (the sine
        // is 0 at the multiples of pi, where a relative Approx would mean nothing).
        CHECK(std::abs(std::cos(r.yaw) - std::cos(vc_yaw + slot_yaw)) < 1e-9);
        CHECK(std::abs(std::sin(r.yaw) - std::sin(vc_yaw + slot_yaw)) < 1e-9);
        // The position turns with the VC's yaw, multiple turns or not.
        CHECK((r.position - Vec3(std::cos(vc_yaw), std::sin(vc_yaw), 0)).norm() < 1e-9);
        std::vector<Reference> out(1);
        compute_references(vc, std::span<const SlotState>(&s, 1), out);
        CHECK(out[0].yaw == r.yaw);
      }
    }
  }

  TEST_CASE("position is sigma_VC * G_i") {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    for (int k = 0; k < 200; ++k) {
      const VcState vc = vc_at(Vec3(u(rng), u(rng), u(rng)), Vec3(u(rng), u(rng), u(rng)),
                               Vec3(u(rng), u(rng), u(rng)), u(rng), u(rng), u(rng));
      const Slot g{Vec3(u(rng), u(rng), u(rng)), u(rng)};
      const Reference r = reference_for(vc, SlotState::at_rest(g));
      CHECK(((vc.pose() * g.pose()).translation - r.position).norm() < 1e-12);
      CHECK(std::abs(wrap_angle((vc.pose() * g.pose()).yaw() - r.yaw)) < 1e-12);
      CHECK(r.yaw > -kPi);
      CHECK(r.yaw <= kPi);
      // v = v_VC + w x r, a = a_VC + alpha x r + w x (w x r), r in the world frame.
      const Vec3 rw = vc.pose().rotation * g.offset;
      const Vec3 w = vc.angular_velocity(), al = vc.angular_acceleration();
      CHECK((r.velocity - (vc.velocity + w.cross(rw))).norm() < 1e-12);
      CHECK((r.acceleration - (vc.acceleration + al.cross(rw) + w.cross(w.cross(rw)))).norm() <
            1e-12);
    }
  }

  TEST_CASE("pairwise distances between references are invariant under VC motion") {
    const VcTrajectory t = curved();
    const std::vector<Slot> slots = layered_slots();
    std::vector<SlotState> states;
    for (const auto& s : slots) states.push_back(SlotState::at_rest(s));
    std::vector<Reference> refs(slots.size());
    double worst = 0.0;
    int samples = 0;
    for (double x = 0.0; x <= t.duration(); x += t.duration() / 300.0) {
      compute_references(t.sample(x), states, refs);
      ++samples;
      for (std::size_t i = 0; i < slots.size(); ++i) {
        for (std::size_t j = i + 1; j < slots.size(); ++j) {
          const double d = (refs[i].position - refs[j].position).norm();
          const double g = (slots[i].offset - slots[j].offset).norm();
          worst = std::max(worst, std::abs(d - g));
        }
      }
    }
    CHECK(samples > 250);
    CHECK(worst < 1e-9);
  }

  TEST_CASE("references agree with the numerical derivatives of P_i(t) = sigma(t) G_i") {
    const VcTrajectory t = curved();
    const std::vector<Slot> slots = layered_slots();
    std::mt19937 rng(77);
    std::uniform_real_distribution<double> u(0.01, t.duration() - 0.01);
    constexpr double h = 1e-5;
    double worst_v = 0.0, worst_a = 0.0, worst_w = 0.0, max_v = 0.0, max_a = 0.0;
    for (int k = 0; k < 200; ++k) {
      const double x = u(rng);
      const VcState lo = t.sample(x - h), mid = t.sample(x), hi = t.sample(x + h);
      for (const auto& g : slots) {
        // The pose of the drone straight from the paper's product, no feed-forward.
        const Pose p_lo = lo.pose() * g.pose(), p_hi = hi.pose() * g.pose();
        const Vec3 v_num = (p_hi.translation - p_lo.translation) / (2.0 * h);
        const Reference r = reference_for(mid, SlotState::at_rest(g));
        const Reference r_lo = reference_for(lo, SlotState::at_rest(g));
        const Reference r_hi = reference_for(hi, SlotState::at_rest(g));
        const Vec3 a_num = (r_hi.velocity - r_lo.velocity) / (2.0 * h);
        const double w_num = wrap_angle(p_hi.yaw() - p_lo.yaw()) / (2.0 * h);
        worst_v = std::max(worst_v, (v_num - r.velocity).norm());
        worst_a = std::max(worst_a, (a_num - r.acceleration).norm());
        worst_w = std::max(worst_w, std::abs(w_num - r.yaw_rate));
        max_v = std::max(max_v, r.velocity.norm());
        max_a = std::max(max_a, r.acceleration.norm());
      }
    }
    CHECK(worst_v < 1e-6);
    CHECK(worst_a < 1e-3);
    CHECK(worst_w < 1e-6);
    // The sample is not trivial: the drones do move and accelerate.
    CHECK(max_v > 0.5);
    CHECK(max_a > 0.3);

    // And the acceleration is the second derivative of the paper's position.
    constexpr double h2 = 1e-3;
    double worst_pp = 0.0;
    for (int k = 0; k < 100; ++k) {
      const double x = u(rng);
      for (const auto& g : slots) {
        const Vec3 p0 = (t.sample(x - h2).pose() * g.pose()).translation;
        const Vec3 p1 = (t.sample(x).pose() * g.pose()).translation;
        const Vec3 p2 = (t.sample(x + h2).pose() * g.pose()).translation;
        const Vec3 a_num = (p2 - 2.0 * p1 + p0) / (h2 * h2);
        worst_pp = std::max(
            worst_pp,
            (a_num - reference_for(t.sample(x), SlotState::at_rest(g)).acceleration).norm());
      }
    }
    CHECK(worst_pp < 1e-2);
  }

  TEST_CASE("moving slots: known answers for R r', the Coriolis term and R r''") {
    // VC at rest facing +y; the slot moves along its x: the world sees +y.
    SlotState s;
    s.offset = Vec3(1, 0, 0);
    s.velocity = Vec3(0.5, 0, 0);
    s.acceleration = Vec3(0, 0.25, 0);
    const VcState still = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), kPi / 2.0, 0.0, 0.0);
    const Reference r = reference_for(still, s);
    CHECK((r.velocity - Vec3(0, 0.5, 0)).norm() < 1e-12);
    CHECK((r.acceleration - Vec3(-0.25, 0, 0)).norm() < 1e-12);

    // Spinning VC, slot at the centre moving outward along x at u: Coriolis 2 w x r'.
    SlotState c;
    c.velocity = Vec3(0.3, 0, 0);
    const VcState spin = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.0, 2.0, 0.0);
    const Reference q = reference_for(spin, c);
    CHECK((q.velocity - Vec3(0.3, 0, 0)).norm() < 1e-12);
    CHECK((q.acceleration - Vec3(0, 2.0 * 2.0 * 0.3, 0)).norm() < 1e-12);
  }

  TEST_CASE("moving slots agree with numerical differentiation") {
    // Everything cubic in time with known rates, so every third derivative is non-zero:
    // VC p(t), yaw(t); slot r(t) in the VC.
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int k = 0; k < 50; ++k) {
      const Vec3 p0(u(rng), u(rng), u(rng)), v0(u(rng), u(rng), u(rng)), a0(u(rng), u(rng), u(rng)),
          j0(u(rng), u(rng), u(rng));
      const double y0 = 3.0 * u(rng), w0 = u(rng), al = u(rng), yj = u(rng);
      const Vec3 r0(u(rng), u(rng), u(rng)), r1(u(rng), u(rng), u(rng)), r2(u(rng), u(rng), u(rng)),
          r3(u(rng), u(rng), u(rng));
      const double sy0 = u(rng), sw = u(rng);
      auto vc = [&](double t) {
        VcState s = vc_at(p0 + v0 * t + 0.5 * a0 * t * t + j0 * (t * t * t / 6.0),
                          v0 + a0 * t + 0.5 * j0 * t * t, a0 + j0 * t,
                          y0 + w0 * t + 0.5 * al * t * t + yj * (t * t * t / 6.0),
                          w0 + al * t + 0.5 * yj * t * t, al + yj * t);
        s.jerk = j0;
        s.yaw_jerk = yj;
        return s;
      };
      auto slot = [&](double t) {
        SlotState s;
        s.offset = r0 + r1 * t + 0.5 * r2 * t * t + r3 * (t * t * t / 6.0);
        s.velocity = r1 + r2 * t + 0.5 * r3 * t * t;
        s.acceleration = r2 + r3 * t;
        s.jerk = r3;
        s.yaw = sy0 + sw * t;
        s.yaw_rate = sw;
        return s;
      };
      const double t = 0.5 * (u(rng) + 1.0);
      constexpr double h = 1e-5;
      const Reference lo = reference_for(vc(t - h), slot(t - h));
      const Reference mid = reference_for(vc(t), slot(t));
      const Reference hi = reference_for(vc(t + h), slot(t + h));
      CHECK(((hi.position - lo.position) / (2.0 * h) - mid.velocity).norm() < 1e-7);
      CHECK(((hi.velocity - lo.velocity) / (2.0 * h) - mid.acceleration).norm() < 1e-6);
      CHECK(((hi.acceleration - lo.acceleration) / (2.0 * h) - mid.jerk).norm() < 1e-6);
      CHECK(std::abs(wrap_angle(hi.yaw - lo.yaw) / (2.0 * h) - mid.yaw_rate) < 1e-7);
      CHECK(mid.yaw_rate == doctest::Approx(w0 + al * t + 0.5 * yj * t * t + sw).scale(0));
    }
  }

  TEST_CASE("jerk: a circle's -w^3 z x r, and a still VC's slot jerk as it is") {
    // A slot 1.5 m out on a VC spinning at 2 rad/s: uniform circular motion, whose jerk is
    // the centripetal acceleration turned a quarter ahead: w^3 r = 12 m/s^3 along -y here.
    const Reference c = reference_for(
        vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.0, 2.0, 0.0), slot_at(Vec3(1.5, 0, 0)));
    CHECK(std::abs(c.jerk.x()) < 1e-12);
    CHECK(c.jerk.y() == doctest::Approx(-12.0));
    CHECK(c.jerk.z() == doctest::Approx(0.0));
    // The VC turned 90 degrees and still: the slot's own jerk, rotated.
    SlotState s = slot_at(Vec3(1, 0, 0));
    s.jerk = Vec3(3.0, 0.0, -1.0);
    const Reference r =
        reference_for(vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), kPi / 2, 0, 0), s);
    CHECK(std::abs(r.jerk.x()) < 1e-12);
    CHECK(r.jerk.y() == doctest::Approx(3.0));
    CHECK(r.jerk.z() == doctest::Approx(-1.0));
    // A VC's own jerk passes through.
    VcState v = vc_at(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.3, 0, 0);
    v.jerk = Vec3(0.5, -0.25, 2.0);
    CHECK((reference_for(v, slot_at(Vec3::Zero())).jerk - v.jerk).norm() < 1e-12);
  }

  TEST_CASE("compute_references is reference_for on each slot") {
    const VcState vc = vc_at(Vec3(1, 2, 3), Vec3(0.1, 0.2, 0), Vec3(0, 0, 0.1), 0.3, 0.4, -0.2);
    std::vector<SlotState> states(4);
    for (std::size_t i = 0; i < states.size(); ++i) {
      states[i].offset = Vec3(static_cast<double>(i), 1.0, -0.5);
      states[i].velocity = Vec3(0, 0.1 * static_cast<double>(i), 0);
      states[i].yaw = 0.1 * static_cast<double>(i);
    }
    std::vector<Reference> out(states.size());
    compute_references(vc, states, out);
    for (std::size_t i = 0; i < states.size(); ++i) {
      const Reference r = reference_for(vc, states[i]);
      CHECK((out[i].position - r.position).norm() == 0.0);
      CHECK((out[i].velocity - r.velocity).norm() == 0.0);
      CHECK((out[i].acceleration - r.acceleration).norm() == 0.0);
      CHECK(out[i].yaw == r.yaw);
    }
  }
}
