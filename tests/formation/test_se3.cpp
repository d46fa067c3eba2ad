#include <doctest/doctest.h>

#include "formation/se3.hpp"

#include <cmath>
#include <random>

namespace {

using flockd::formation::deg2rad;
using flockd::formation::interpolate;
using flockd::formation::kPi;
using flockd::formation::Pose;
using flockd::formation::Quat;
using flockd::formation::rad2deg;
using flockd::formation::Vec3;
using flockd::formation::wrap_angle;

// A random pose with a general 3-D rotation (not only yaw).
Pose random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  Quat q(u(rng), u(rng), u(rng), u(rng));
  q.normalize();
  return {q, Vec3(u(rng), u(rng), u(rng))};
}

// Same rotation as a matrix (q and -q are the same rotation).
bool same_rotation(const Quat& a, const Quat& b, double tol) {
  return (a.toRotationMatrix() - b.toRotationMatrix()).norm() <= tol;
}

}  // namespace

TEST_SUITE("se3") {
  TEST_CASE("identity pose leaves points alone and composes neutrally") {
    const Pose id;
    const Vec3 p(1.5, -2.0, 0.25);
    CHECK((id * p - p).norm() == doctest::Approx(0.0));
    std::mt19937 rng(11);
    for (int k = 0; k < 20; ++k) {
      const Pose a = random_pose(rng);
      CHECK((a * id).is_approx(a));
      CHECK((id * a).is_approx(a));
    }
  }

  TEST_CASE("action on a point: rotation then translation") {
    // x_parent = R x_child + t with R = 90 deg about z.
    const Pose a = Pose::from_yaw(Vec3(10, 0, 1), kPi / 2.0);
    const Vec3 p = a * Vec3(1, 0, 0);
    CHECK(p.x() == doctest::Approx(10.0));
    CHECK(p.y() == doctest::Approx(1.0));
    CHECK(p.z() == doctest::Approx(1.0));
    const Vec3 q = a * Vec3(0, 2, 3);
    CHECK(q.x() == doctest::Approx(8.0));
    CHECK(std::abs(q.y()) < 1e-12);
    CHECK(q.z() == doctest::Approx(4.0));
  }

  TEST_CASE("composition is associative and matches acting twice") {
    std::mt19937 rng(1234);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    for (int k = 0; k < 200; ++k) {
      const Pose a = random_pose(rng), b = random_pose(rng), c = random_pose(rng);
      const Pose l = (a * b) * c, r = a * (b * c);
      CHECK(l.is_approx(r, 1e-9));
      const Vec3 x(u(rng), u(rng), u(rng));
      CHECK(((a * b) * x - a * (b * x)).norm() < 1e-9);
      // Composition keeps the quaternion unit.
      CHECK(std::abs(l.rotation.norm() - 1.0) < 1e-12);
    }
  }

  TEST_CASE("composition of yaws adds the angles") {
    const Pose a = Pose::from_yaw(Vec3(1, 2, 3), deg2rad(30.0));
    const Pose b = Pose::from_yaw(Vec3(-1, 0, 0), deg2rad(45.0));
    const Pose ab = a * b;
    CHECK(rad2deg(ab.yaw()) == doctest::Approx(75.0));
    // Translation: a.t + R(30) * b.t
    CHECK(ab.translation.x() == doctest::Approx(1.0 - std::cos(deg2rad(30.0))).scale(0));
    CHECK(ab.translation.y() == doctest::Approx(2.0 - std::sin(deg2rad(30.0))));
    CHECK(ab.translation.z() == doctest::Approx(3.0));
  }

  TEST_CASE("inverse: p * p.inverse() and p.inverse() * p are the identity") {
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    const Pose id;
    for (int k = 0; k < 200; ++k) {
      const Pose p = random_pose(rng);
      CHECK((p * p.inverse()).is_approx(id, 1e-9));
      CHECK((p.inverse() * p).is_approx(id, 1e-9));
      const Vec3 x(u(rng), u(rng), u(rng));
      CHECK((p.inverse() * (p * x) - x).norm() < 1e-9);
      CHECK(p.inverse().inverse().is_approx(p, 1e-9));
    }
    // Known answer: the inverse of (yaw 90 deg, t = (1, 0, 0)) maps (1, 0, 0) to the origin
    // and the origin to (0, 1, 0).
    const Pose a = Pose::from_yaw(Vec3(1, 0, 0), kPi / 2.0);
    const Pose ai = a.inverse();
    CHECK((ai * Vec3(1, 0, 0)).norm() < 1e-12);
    CHECK((ai * Vec3::Zero() - Vec3(0, 1, 0)).norm() < 1e-12);
    CHECK(ai.yaw() == doctest::Approx(-kPi / 2.0));
  }

  TEST_CASE("from_yaw and yaw() round trip") {
    for (double deg : {0.0, 1.0, 45.0, 90.0, 135.0, 179.0, -1.0, -90.0, -179.0}) {
      CAPTURE(deg);
      const Pose p = Pose::from_yaw(Vec3(1, 2, 3), deg2rad(deg));
      CHECK(rad2deg(p.yaw()) == doctest::Approx(deg).epsilon(1e-12));
      CHECK((p.translation - Vec3(1, 2, 3)).norm() == 0.0);
      // A pure yaw: the z axis stays vertical.
      CHECK((p.rotation * Vec3::UnitZ() - Vec3::UnitZ()).norm() < 1e-12);
    }
    // Yaws beyond (-pi, pi] come back wrapped.
    CHECK(Pose::from_yaw(Vec3::Zero(), deg2rad(270.0)).yaw() == doctest::Approx(-kPi / 2.0));
    CHECK(Pose::from_yaw(Vec3::Zero(), deg2rad(-450.0)).yaw() == doctest::Approx(-kPi / 2.0));
    CHECK(std::abs(Pose::from_yaw(Vec3::Zero(), kPi).yaw()) == doctest::Approx(kPi));
  }

  TEST_CASE("yaw() of a tilted pose is the heading of the projected x axis") {
    // Roll about x does not change the heading of the x axis.
    const Quat roll(Eigen::AngleAxisd(0.7, Vec3::UnitX()));
    const Quat yaw(Eigen::AngleAxisd(0.5, Vec3::UnitZ()));
    CHECK(Pose{yaw * roll, Vec3::Zero()}.yaw() == doctest::Approx(0.5));
    // Pitch about y tilts x but keeps its projection along the heading.
    const Quat pitch(Eigen::AngleAxisd(-0.4, Vec3::UnitY()));
    CHECK(Pose{yaw * pitch, Vec3::Zero()}.yaw() == doctest::Approx(0.5));
  }

  TEST_CASE("interpolate at 0, 0.5 and 1") {
    const Pose a = Pose::from_yaw(Vec3(0, 0, 0), 0.0);
    const Pose b = Pose::from_yaw(Vec3(2, -4, 6), kPi / 2.0);
    CHECK(interpolate(a, b, 0.0).is_approx(a, 1e-12));
    CHECK(interpolate(a, b, 1.0).is_approx(b, 1e-12));
    const Pose m = interpolate(a, b, 0.5);
    CHECK(rad2deg(m.yaw()) == doctest::Approx(45.0));
    CHECK((m.translation - Vec3(1, -2, 3)).norm() < 1e-12);
    CHECK(rad2deg(interpolate(a, b, 0.25).yaw()) == doctest::Approx(22.5));
    // The midpoint is a pure yaw (slerp between two yaws stays on the yaw circle).
    CHECK(same_rotation(m.rotation, Quat(Eigen::AngleAxisd(kPi / 4.0, Vec3::UnitZ())), 1e-12));
  }

  TEST_CASE("interpolate takes the short way round") {
    // From 170 deg to -170 deg: 20 deg apart through 180, not 340 through 0.
    const Pose a = Pose::from_yaw(Vec3::Zero(), deg2rad(170.0));
    const Pose b = Pose::from_yaw(Vec3::Zero(), deg2rad(-170.0));
    const double mid = rad2deg(interpolate(a, b, 0.5).yaw());
    CHECK(std::abs(std::abs(mid) - 180.0) < 1e-9);
  }

  TEST_CASE("wrap_angle edge cases") {
    // The range is (-pi, pi]: pi stays, -pi becomes pi.
    CHECK(wrap_angle(kPi) == doctest::Approx(kPi));
    CHECK(wrap_angle(-kPi) == doctest::Approx(kPi));
    CHECK(wrap_angle(-kPi) > 0.0);
    // 3 pi is the same direction as pi; the double nearest 3 pi is not exactly 3 pi, so
    // either end of the range is the right answer to rounding.
    CHECK(std::abs(std::abs(wrap_angle(3.0 * kPi)) - kPi) < 1e-12);
    CHECK(std::abs(std::abs(wrap_angle(-3.0 * kPi)) - kPi) < 1e-12);
    CHECK(wrap_angle(0.0) == 0.0);
    CHECK(std::abs(wrap_angle(2.0 * kPi)) < 1e-15);
    CHECK(wrap_angle(kPi / 2.0 + 2.0 * kPi) == doctest::Approx(kPi / 2.0));
    CHECK(wrap_angle(-kPi / 2.0 - 4.0 * kPi) == doctest::Approx(-kPi / 2.0));
    CHECK(wrap_angle(deg2rad(270.0)) == doctest::Approx(deg2rad(-90.0)));
    CHECK(wrap_angle(deg2rad(-270.0)) == doctest::Approx(deg2rad(90.0)));
    CHECK(wrap_angle(deg2rad(181.0)) == doctest::Approx(deg2rad(-179.0)));
    CHECK(wrap_angle(1000.0) == doctest::Approx(1000.0 - 159.0 * 2.0 * kPi));
  }

  TEST_CASE("wrap_angle property: in (-pi, pi] and the same direction") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-100.0, 100.0);
    for (int k = 0; k < 1000; ++k) {
      const double a = u(rng);
      const double w = wrap_angle(a);
      CHECK(w > -kPi);
      CHECK(w <= kPi);
      CHECK(std::cos(w) == doctest::Approx(std::cos(a)).epsilon(1e-9));
      CHECK(std::sin(w) == doctest::Approx(std::sin(a)).epsilon(1e-9));
      // Idempotent.
      CHECK(wrap_angle(w) == doctest::Approx(w).epsilon(1e-15));
    }
  }

  TEST_CASE("deg2rad and rad2deg") {
    CHECK(deg2rad(180.0) == doctest::Approx(kPi));
    CHECK(rad2deg(kPi / 2.0) == doctest::Approx(90.0));
    CHECK(rad2deg(deg2rad(-37.5)) == doctest::Approx(-37.5));
  }

  TEST_CASE("is_approx tolerates only what it is told") {
    const Pose a = Pose::from_yaw(Vec3(1, 1, 1), 0.3);
    const Pose b = Pose::from_yaw(Vec3(1, 1, 1 + 1e-6), 0.3);
    const Pose c = Pose::from_yaw(Vec3(1, 1, 1), 0.3 + 1e-6);
    CHECK_FALSE(a.is_approx(b));
    CHECK(a.is_approx(b, 1e-5));
    CHECK_FALSE(a.is_approx(c));
    CHECK(a.is_approx(c, 1e-5));
  }
}
