// The simulated firmware's trajectories: its poly4d evaluation, piece lookup, timescale,
// reversed and relative playback, the compressed format's Bezier pieces, and the memory
// subsystem that uploads them, against values worked out by hand from pptraj.c,
// pptraj_compressed.c, planner.c, crtp_commander_high_level.c and crtp_mem.c (firmware
// 2026.08). The memory images are built with flockd's trajectory/ encoders; every expected
// value is computed here from the polynomials' definitions.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/mem_codec.hpp"
#include "sim/onboard_trajectory.hpp"
#include "sim_test_support.hpp"
#include "trajectory/compressed_format.hpp"
#include "trajectory/poly4d_format.hpp"

namespace {

using namespace flockd;
using namespace flockd::sim;
using namespace flockd::sim::test;
using flockd::trajectory::CompressedCurve;
using flockd::trajectory::CompressedPiece;
using flockd::trajectory::CompressedTrajectory;
using flockd::trajectory::Poly4dPiece;

// Within eps * (1 + |v|): float evaluation, values of order 1.
doctest::Approx near(double v, double eps = 1e-5) {
  return doctest::Approx(v).epsilon(eps);
}

FwPoly4d fw_piece(const Poly4dPiece& p) {
  FwPoly4d f;
  f.p = p.coeffs;
  f.duration = p.duration;
  return f;
}

// x(t) = t over 1 s, then x(t) = 1 + 2t over 1 s; z = 1 throughout.
std::vector<Poly4dPiece> two_pieces() {
  Poly4dPiece a;
  a.coeffs[0][1] = 1.0f;
  a.coeffs[2][0] = 1.0f;
  a.duration = 1.0f;
  Poly4dPiece b;
  b.coeffs[0][0] = 1.0f;
  b.coeffs[0][1] = 2.0f;
  b.coeffs[2][0] = 1.0f;
  b.duration = 1.0f;
  return {a, b};
}

TrajectoryMemory memory_with(const std::vector<std::uint8_t>& bytes, std::size_t at = 0) {
  TrajectoryMemory m{};
  std::copy(bytes.begin(), bytes.end(), m.begin() + static_cast<std::ptrdiff_t>(at));
  return m;
}

}  // namespace

TEST_SUITE("onboard trajectory (firmware evaluation)") {
  TEST_CASE("poly4d_eval: position, derivatives and the jerk's body rates") {
    Poly4dPiece p;  // x = 1 + 2t + 3t^2, y = 0.5 t^3, z = 1, yaw = 0.1 t
    p.coeffs[0] = {1, 2, 3, 0, 0, 0, 0, 0};
    p.coeffs[1] = {0, 0, 0, 0.5f, 0, 0, 0, 0};
    p.coeffs[2][0] = 1.0f;
    p.coeffs[3][1] = 0.1f;
    p.duration = 2.0f;
    const FwTrajEval ev = poly4d_eval(fw_piece(p), 0.5f);
    CHECK(ev.pos.x() == near(2.75));  // 1 + 1 + 0.75
    CHECK(ev.pos.y() == near(0.0625));
    CHECK(ev.vel.x() == near(5.0));    // 2 + 6 t
    CHECK(ev.vel.y() == near(0.375));  // 1.5 t^2
    CHECK(ev.acc.x() == near(6.0));
    CHECK(ev.acc.y() == near(1.5));  // 3 t
    CHECK(ev.jerk.y() == near(3.0));
    CHECK(ev.yaw == near(0.05));

    // x = t^3 at t = 0: no acceleration, jerk 6 along x, facing x: the thrust turns about
    // body y at jerk / g (omega.y = h_w . x_body with h_w = jerk / |thrust|).
    Poly4dPiece q;
    q.coeffs[0][3] = 1.0f;
    q.coeffs[3][1] = 0.2f;  // yaw rate 0.2: omega.z = z_body.z * 0.2
    q.duration = 1.0f;
    const FwTrajEval e0 = poly4d_eval(fw_piece(q), 0.0f);
    CHECK(e0.omega.x() == near(0.0));
    CHECK(e0.omega.y() == near(6.0 / 9.81));
    CHECK(e0.omega.z() == near(0.2));
  }

  TEST_CASE("piece lookup: a time on a joint is the earlier piece; after the end, at rest") {
    const auto bytes = trajectory::encode_poly4d(two_pieces());
    const auto m = memory_with(bytes);
    FwPiecewise tr;
    tr.t_begin = 10.0f;
    tr.n_pieces = 2;
    CHECK(piecewise_eval(m, tr, 10.5f).pos.x() == near(0.5));
    CHECK(piecewise_eval(m, tr, 11.0f).pos.x() == near(1.0));  // t <= duration: piece 0
    const FwTrajEval mid = piecewise_eval(m, tr, 11.5f);
    CHECK(mid.pos.x() == near(2.0));  // 1 + 2 * 0.5
    CHECK(mid.vel.x() == near(2.0));
    const FwTrajEval after = piecewise_eval(m, tr, 13.0f);
    CHECK(after.pos.x() == near(3.0));
    CHECK(after.pos.z() == near(1.0));
    CHECK(after.vel.norm() == 0.0f);
    CHECK_FALSE(piecewise_is_finished(m, tr, 11.99f));
    CHECK(piecewise_is_finished(m, tr, 12.0f));
  }

  TEST_CASE("timescale 2: twice as long, half the speed") {
    const auto m = memory_with(trajectory::encode_poly4d(two_pieces()));
    FwPiecewise tr;
    tr.n_pieces = 2;
    tr.timescale = 2.0f;
    const FwTrajEval ev = piecewise_eval(m, tr, 1.0f);  // half of the stretched piece 0
    CHECK(ev.pos.x() == near(0.5));
    CHECK(ev.vel.x() == near(0.5));
    CHECK(piecewise_eval(m, tr, 3.0f).pos.x() == near(2.0));
    CHECK_FALSE(piecewise_is_finished(m, tr, 3.9f));
    CHECK(piecewise_is_finished(m, tr, 4.0f));
  }

  TEST_CASE("reversed: from the last piece's end back to the first's start") {
    const auto m = memory_with(trajectory::encode_poly4d(two_pieces()));
    FwPiecewise tr;
    tr.n_pieces = 2;
    const FwTrajEval start = piecewise_eval_reversed(m, tr, 0.0f);
    CHECK(start.pos.x() == near(3.0));
    CHECK(start.vel.x() == near(-2.0));
    CHECK(piecewise_eval_reversed(m, tr, 0.5f).pos.x() == near(2.0));
    const FwTrajEval late = piecewise_eval_reversed(m, tr, 1.5f);
    CHECK(late.pos.x() == near(0.5));
    CHECK(late.vel.x() == near(-1.0));
    const FwTrajEval end = piecewise_eval_reversed(m, tr, 5.0f);
    CHECK(end.pos.x() == near(0.0));
    CHECK(end.vel.norm() == 0.0f);
  }

  TEST_CASE("pieces that lie past the memory evaluate invalid") {
    const auto first = trajectory::encode_poly4d(std::vector<Poly4dPiece>{two_pieces()[0]});
    const auto m = memory_with(first, 4096 - 132);
    FwPiecewise tr;
    tr.offset = 4096 - 132;  // one piece fits, the second does not
    tr.n_pieces = 2;
    CHECK(piecewise_eval(m, tr, 0.5f).valid());
    CHECK_FALSE(piecewise_eval(m, tr, 1.5f).valid());
  }

  TEST_CASE("compressed: a linear x and a smoothstep y, then a constant piece, then rest") {
    CompressedTrajectory t;
    t.start = {0, 0, 1000, 0};
    CompressedPiece a;
    a.duration_ms = 1000;
    a.axes[0] = {CompressedCurve::linear, {1000}};
    // Control points 0, 0, 1, 1 m: y = 3 tau^2 - 2 tau^3.
    a.axes[1] = {CompressedCurve::cubic, {0, 1000, 1000}};
    CompressedPiece b;
    b.duration_ms = 500;
    b.axes[0] = {CompressedCurve::septic, std::vector<std::int16_t>(7, 1000)};
    t.pieces = {a, b};
    const auto bytes = trajectory::encode_compressed(t);
    REQUIRE(bytes);
    const auto m = memory_with(*bytes, 100);
    FwCompressed c;
    c.load(m, 100);
    c.t_begin = 2.0f;
    CHECK(c.duration() == near(1.5));
    FwTrajEval ev = c.eval(m, 2.5f);
    CHECK(ev.pos.x() == near(0.5));
    CHECK(ev.vel.x() == near(1.0));
    CHECK(ev.pos.y() == near(0.5));  // 3/4 - 2/8
    CHECK(ev.vel.y() == near(1.5));  // (6 tau - 6 tau^2) / 1 s
    CHECK(ev.pos.z() == near(1.0));
    ev = c.eval(m, 3.25f);  // the second piece: all control points at 1 m
    CHECK(ev.pos.x() == near(1.0));
    CHECK(ev.vel.x() == near(0.0, 1e-4));
    CHECK(ev.pos.y() == near(1.0));
    ev = c.eval(m, 9.0f);  // past the end marker: the end, held
    CHECK(ev.pos.x() == near(1.0));
    CHECK(ev.pos.y() == near(1.0));
    CHECK(ev.vel.norm() == 0.0f);
    // Back in time: the playhead rewinds.
    CHECK(c.eval(m, 2.25f).pos.x() == near(0.25));
    CHECK_FALSE(c.is_finished(3.49f));
    CHECK(c.is_finished(3.5f));
  }

  TEST_CASE("compressed yaw: a stored v is v / 10 degrees from 2026.08, 10 v radians before") {
    // One piece of 1 s, the yaw linear from `from` to `to` (stored units).
    const auto ramp = [](std::int16_t from, std::int16_t to) {
      CompressedTrajectory t;
      t.start = {0, 0, 0, from};
      CompressedPiece a;
      a.duration_ms = 1000;
      a.axes[3] = {CompressedCurve::linear, {to}};
      t.pieces = {a};
      return memory_with(*trajectory::encode_compressed(t));
    };
    FwCompressed c;
    const auto m = ramp(900, 1800);  // 90.0 to 180.0 degrees
    c.load(m, 0);
    CHECK(c.eval(m, 0.0f).yaw == near(std::numbers::pi / 2));
    CHECK(c.eval(m, 0.5f).yaw == near(3 * std::numbers::pi / 4));
    // pptraj_compressed.c before 7ce8c762: STORED_ANGLE_SCALE 0.1, yaw = v / 0.1.
    FwCompressed old;
    old.stored_angle_scale = stored_angle_scale_of("2026.04 +12");
    const auto m_old = ramp(9, 11);
    old.load(m_old, 0);
    CHECK(old.eval(m_old, 0.0f).yaw == near(90.0));
    CHECK(old.eval(m_old, 0.5f).yaw == near(100.0));
  }

  TEST_CASE("the stored yaw scale by firmware tag") {
    const float fixed = 1800.0f / std::numbers::pi_v<float>;
    CHECK(stored_angle_scale_of("2026.08") == fixed);
    CHECK(stored_angle_scale_of("2026.08-rc1") == fixed);  // git tag --contains 7ce8c762
    CHECK(stored_angle_scale_of("2026.08 +40") == fixed);
    CHECK(stored_angle_scale_of("2027.02") == fixed);
    CHECK(stored_angle_scale_of("2026.04") == 0.1f);
    CHECK(stored_angle_scale_of("2026.04 +12") == 0.1f);  // before or after the fix: unknown
    CHECK(stored_angle_scale_of("2025.12.1") == 0.1f);
    CHECK(stored_angle_scale_of("sitl-release") == 0.1f);  // the SITL tier's April 2024 build
    CHECK(stored_angle_scale_of("NA") == 0.1f);
  }

  TEST_CASE("compressed: a walk with no end marker runs out of the memory: invalid") {
    CompressedTrajectory t;
    CompressedPiece a;
    a.duration_ms = 1000;
    a.axes[0] = {CompressedCurve::linear, {1000}};
    t.pieces = {a};
    auto bytes = *trajectory::encode_compressed(t);
    bytes.resize(bytes.size() - 3);
    // At the memory's end, so that the walk leaves it where the marker should be.
    const auto m = memory_with(bytes, 4096 - bytes.size());
    FwCompressed c;
    c.load(m, static_cast<std::uint32_t>(4096 - bytes.size()));
    CHECK_FALSE(c.eval(m, 0.5f).valid());
  }
}
