// The compiler against references whose values are known in closed form (a circle, a
// hover, a yawing circle), checked on what the drone would fly: the compiled bytes are
// played by the simulated firmware's own evaluation (sim/onboard_trajectory, written from
// pptraj.c apart from the compiler), not by the compiler's decoder.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "sim/onboard_trajectory.hpp"
#include "trajectory/compressed_format.hpp"
#include "trajectory/trajectory_compiler.hpp"

using namespace flockd::trajectory;

namespace {

// A circle of radius r about (0, 0, 1) at speed v, starting at (r, 0, 1).
ReferenceFunction circle(double r, double v, bool yaw_along = false) {
  return [r, v, yaw_along](double t) {
    const double w = v / r;
    ReferencePoint p;
    p.position = {r * std::cos(w * t), r * std::sin(w * t), 1.0};
    p.velocity = {-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.0};
    p.acceleration = {-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t), 0.0};
    if (yaw_along) {
      p.yaw = std::remainder(w * t + std::numbers::pi / 2, 2 * std::numbers::pi);
      p.yaw_rate = w;
    }
    return p;
  };
}

struct Played {
  double position = 0.0, velocity = 0.0, yaw = 0.0;
};

// The compiled bytes in the simulated firmware's memory, played from t = 0 (firmware time
// t_begin = 0), against the reference every 5 ms.
Played play(const CompiledTrajectory& c, const ReferenceFunction& ref, double duration) {
  flockd::sim::TrajectoryMemory m{};
  REQUIRE(c.bytes.size() <= m.size());
  std::copy(c.bytes.begin(), c.bytes.end(), m.begin());
  flockd::sim::FwCompressed compressed;
  flockd::sim::FwPiecewise piecewise;
  piecewise.n_pieces = c.n_pieces;
  if (c.format == TrajectoryFormat::compressed) compressed.load(m, 0);
  Played worst;
  for (double t = 0.0; t < duration - 1e-9; t += 0.005) {  // at the end it holds, at rest
    const auto ev = c.format == TrajectoryFormat::compressed
                        ? compressed.eval(m, static_cast<float>(t))
                        : flockd::sim::piecewise_eval(m, piecewise, static_cast<float>(t));
    REQUIRE(ev.valid());
    const ReferencePoint r = ref(t);
    worst.position = std::max(worst.position, (ev.pos.cast<double>() - r.position).norm());
    worst.velocity = std::max(worst.velocity, (ev.vel.cast<double>() - r.velocity).norm());
    worst.yaw = std::max(worst.yaw, std::abs(std::remainder(ev.yaw - r.yaw, 2 * std::numbers::pi)));
  }
  return worst;
}

}  // namespace

TEST_SUITE("trajectory compiler") {
  TEST_CASE("a 1 m circle at 1 m/s, 10 s, compressed: within 5 mm and 0.05 m/s as flown") {
    const auto ref = circle(1.0, 1.0);
    const auto c = compile_trajectory(ref, 0.0, 10.0, {});
    REQUIRE_MESSAGE(c, c.error());
    MESSAGE("compressed: pieces ", c->report.pieces, ", bytes ", c->report.bytes, ", position ",
            c->report.max_position_error_m, ", velocity ", c->report.max_velocity_error_m_s);
    CHECK(c->report.duration_s == doctest::Approx(10.0));
    CHECK(c->report.max_position_error_m <= 0.005);
    CHECK(c->report.max_velocity_error_m_s <= 0.05);
    const Played p = play(*c, ref, 10.0);
    MESSAGE("compressed as flown: ", p.position, " m, ", p.velocity, " m/s");
    CHECK(p.position <= 0.005);
    CHECK(p.velocity <= 0.05);
    // z is constant: 2 axes of 7 points a piece, 31 bytes; the start and end 11.
    CHECK(c->report.bytes == 11 + 31 * c->report.pieces);
    // C2 at the joints, up to the millimetre control points.
    CHECK(c->report.max_joint_position_jump_m <= 1e-6);
    CHECK(c->report.max_joint_velocity_jump_m_s <= 0.02);
  }

  TEST_CASE("the same circle as poly4d, yawing along it: within 5 mm, 2 degrees") {
    const auto ref = circle(1.0, 1.0, true);
    CompileOptions o;
    o.format = TrajectoryFormat::poly4d;
    const auto c = compile_trajectory(ref, 0.0, 10.0, o);
    REQUIRE_MESSAGE(c, c.error());
    CHECK(c->bytes.size() == 132 * c->n_pieces);
    const Played p = play(*c, ref, 10.0);
    MESSAGE("poly4d: pieces ", c->report.pieces, ", bytes ", c->report.bytes, ", as flown ",
            p.position, " m, ", p.velocity, " m/s, ", p.yaw, " rad");
    CHECK(p.position <= 0.005);
    CHECK(p.velocity <= 0.05);
    CHECK(p.yaw <= 2.0 * std::numbers::pi / 180.0);
    CHECK(c->report.max_joint_velocity_jump_m_s <= 1e-4);
    CHECK(c->report.max_joint_acceleration_jump_m_s2 <= 1e-3);
  }

  TEST_CASE("the compressed format refuses a yaw that is not zero") {
    const auto c = compile_trajectory(circle(1.0, 1.0, true), 0.0, 10.0, {});
    REQUIRE_FALSE(c);
    CHECK_MESSAGE(c.error().find("compile: the yaw is 90.00 deg at t = 0.000 s") == 0, c.error());
  }

  TEST_CASE("compressed with a yaw, for firmware 2026.08: within 5 mm, 2 degrees as flown") {
    const auto ref = circle(1.0, 1.0, true);
    CompileOptions o;
    o.compressed_yaw = true;
    const auto c = compile_trajectory(ref, 0.0, 10.0, o);
    REQUIRE_MESSAGE(c, c.error());
    const Played p = play(*c, ref, 10.0);
    MESSAGE("compressed with yaw: pieces ", c->report.pieces, ", bytes ", c->report.bytes,
            ", as flown ", p.position, " m, ", p.velocity, " m/s, ", p.yaw, " rad");
    CHECK(p.position <= 0.005);
    CHECK(p.velocity <= 0.05);
    CHECK(p.yaw <= 2.0 * std::numbers::pi / 180.0);
    // x, y and yaw of 7 points a piece, z constant: 3 + 2 * 21 = 45 bytes; start and end 11.
    CHECK(c->report.bytes == 11 + 45 * c->report.pieces);
    // The start yaw in tenths of a degree: 90.0 degrees.
    CHECK((c->bytes[6] | (c->bytes[7] << 8)) == 900);
    // The same bytes on a build before 2026.08 fly another yaw altogether.
    flockd::sim::TrajectoryMemory m{};
    std::copy(c->bytes.begin(), c->bytes.end(), m.begin());
    flockd::sim::FwCompressed old;
    old.stored_angle_scale = flockd::sim::stored_angle_scale_of("2026.04");
    old.load(m, 0);
    CHECK(old.eval(m, 0.0f).yaw == doctest::Approx(9000.0));
  }

  TEST_CASE("no compressed sliver at the end: 12.03 s of circle is not 4 + 4 + 4 + 0.03 s") {
    // A 30 ms compressed piece cannot hold 1 m/s within 0.05 m/s (half a millimetre of a
    // control point is 3.5 mm / 0.03 s = 0.12 m/s), so the last long piece ends earlier.
    const auto ref = circle(1.0, 1.0);
    const auto c = compile_trajectory(ref, 0.0, 12.03, {});
    REQUIRE_MESSAGE(c, c.error());
    CHECK(c->report.duration_s == doctest::Approx(12.03));
    const Played p = play(*c, ref, 12.03);
    CHECK(p.position <= 0.005);
    CHECK(p.velocity <= 0.05);
  }

  TEST_CASE("a hover is constant pieces: 3 bytes each") {
    const ReferenceFunction hover = [](double) {
      ReferencePoint p;
      p.position = {0.3, -0.2, 1.0};
      return p;
    };
    const auto c = compile_trajectory(hover, 0.0, 10.0, {});
    REQUIRE_MESSAGE(c, c.error());
    CHECK(c->report.pieces == 3);  // 4 + 4 + 2 s
    CHECK(c->bytes.size() == 8 + 3 * 3 + 3);
    CHECK(play(*c, hover, 10.0).position <= 0.001);
  }

  TEST_CASE("more than the memory allows is an error that says so") {
    CompileOptions o;
    o.format = TrajectoryFormat::poly4d;
    o.max_bytes = 1024;  // 7 pieces of 4 s: 28 s
    const auto c = compile_trajectory(circle(1.0, 1.0), 0.0, 60.0, o);
    REQUIRE_FALSE(c);
    CHECK(c.error() ==
          "compile: 1056 bytes after 32.00 s of 60.00, more than the 1024 this upload may use");
  }
}
