// Single-marker tracking: identities kept from unlabelled, shuffled markers. The drones'
// true paths are written here (straight lines at known speeds); every named position is
// checked against the truth of the drone it is named for, not against the tracker's own
// prediction.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "daemon/marker_tracker.hpp"

namespace {

using namespace flockd;
using namespace std::chrono_literals;
using daemon::MarkerTracker;
using daemon::MarkerTrackerConfig;
using Eigen::Vector3d;

constexpr double kRate = 100.0;

// A frame of the given truths' markers (those not hidden), shuffled, with noise.
mocap::PoseFrame markers_of(const std::vector<Vector3d>& truth, std::mt19937_64& rng, double noise,
                            const std::vector<bool>& hidden = {}) {
  std::normal_distribution<double> n(0.0, noise);
  mocap::PoseFrame f;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!hidden.empty() && hidden[i]) continue;
    f.markers.push_back(truth[i] + Vector3d(n(rng), n(rng), n(rng)));
  }
  std::shuffle(f.markers.begin(), f.markers.end(), rng);
  return f;
}

Nanos at(int k) {
  return Nanos(std::chrono::milliseconds(10 * k));
}

}  // namespace

TEST_SUITE("marker tracker") {
  TEST_CASE("three drones in a column, shuffled markers: each keeps its name") {
    // cf1..cf3 at x = 0, 1, 2, flying +x at 1 m/s, 1 mm noise, for 5 s.
    const std::vector<Vector3d> pads{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
    MarkerTracker t({"cf1", "cf2", "cf3"}, pads, {});
    std::mt19937_64 rng(7);
    for (int k = 0; k < 500; ++k) {
      const double s = k / kRate;
      std::vector<Vector3d> truth;
      for (const auto& p : pads) truth.push_back(p + Vector3d(s, 0, std::min(s, 1.0)));
      auto f = markers_of(truth, rng, 0.001);
      t.name(f, at(k));
      REQUIRE(f.bodies.size() == 3);
      for (std::size_t i = 0; i < 3; ++i) {
        CHECK(f.bodies[i].tracked);
        CHECK((f.bodies[i].position - truth[i]).norm() < 0.01);
      }
    }
    CHECK(t.stats().assigned == 1500);
    CHECK(t.stats().missed == 0);
    CHECK(t.stats().stray == 0);
  }

  TEST_CASE("two drones passing each other 0.3 m apart: no swap") {
    // a from x = -2 to +2, b from +2 to -2, on y = +-0.15, at 2 m/s: they pass at t = 1 s.
    MarkerTracker t({"a", "b"}, {{-2, 0.15, 1}, {2, -0.15, 1}}, {});
    std::mt19937_64 rng(11);
    for (int k = 0; k <= 200; ++k) {
      const double s = k / kRate;
      const std::vector<Vector3d> truth{{-2 + 2 * s, 0.15, 1}, {2 - 2 * s, -0.15, 1}};
      auto f = markers_of(truth, rng, 0.002);
      t.name(f, at(k));
      REQUIRE(f.bodies[0].tracked);
      REQUIRE(f.bodies[1].tracked);
      CHECK(std::abs(f.bodies[0].position.y() - 0.15) < 0.02);
      CHECK(std::abs(f.bodies[1].position.y() + 0.15) < 0.02);
    }
  }

  TEST_CASE("an occluded drone: untracked while hidden, found again where it went") {
    // cf2 hidden 0.3 s while all three fly +y at 1 m/s: it is found 0.3 m on, by its
    // velocity, and the others never take its place.
    const std::vector<Vector3d> pads{{0, 0, 1}, {0.6, 0, 1}, {1.2, 0, 1}};
    MarkerTracker t({"cf1", "cf2", "cf3"}, pads, {});
    std::mt19937_64 rng(3);
    int untracked = 0;
    for (int k = 0; k < 200; ++k) {
      const double s = k / kRate;
      std::vector<Vector3d> truth;
      for (const auto& p : pads) truth.push_back(p + Vector3d(0, s, 0));
      std::vector<bool> hidden{false, k >= 50 && k < 80, false};
      auto f = markers_of(truth, rng, 0.001, hidden);
      t.name(f, at(k));
      for (std::size_t i = 0; i < 3; ++i) {
        if (hidden[i]) {
          CHECK_FALSE(f.bodies[i].tracked);
          ++untracked;
        } else {
          REQUIRE(f.bodies[i].tracked);
          CHECK((f.bodies[i].position - truth[i]).norm() < 0.01);
        }
      }
    }
    CHECK(untracked == 30);
    CHECK(t.stats().missed == 30);
  }

  TEST_CASE("hidden for a second: found whether it stopped at once or went on 0.6 m") {
    // Both fly +x at 1.2 m/s, 2 m apart; hidden from 0.5 s to 1.5 s. `a` stops dead as it
    // is hidden; `b` brakes evenly to rest over that second (0.6 m on, beyond the 0.5 m
    // gate around where it was last seen).
    MarkerTracker t({"a", "b"}, {{0, 0, 1}, {0, 2, 1}}, {});
    std::mt19937_64 rng(5);
    for (int k = 0; k < 200; ++k) {
      const double s = k / kRate;
      const double hidden_for = std::clamp(s - 0.5, 0.0, 1.0);
      const double a = 1.2 * std::min(s, 0.5);
      const double b = 1.2 * std::min(s, 0.5) + 1.2 * hidden_for - 0.6 * hidden_for * hidden_for;
      const std::vector<Vector3d> truth{{a, 0, 1}, {b, 2, 1}};
      const bool hidden = k >= 50 && k < 150;
      auto f = markers_of(truth, rng, 0.001, {hidden, hidden});
      t.name(f, at(k));
      for (std::size_t i = 0; i < 2; ++i) {
        CAPTURE(k);
        CAPTURE(i);
        REQUIRE(f.bodies[i].tracked == !hidden);
        if (!hidden) CHECK((f.bodies[i].position - truth[i]).norm() < 0.01);
      }
    }
    CHECK(t.stats().missed == 200);
    CHECK(t.stats().stray == 0);
  }

  TEST_CASE("a reflection beside a drone is not taken; nor alone outside the gate") {
    MarkerTracker t({"cf1"}, {{0, 0, 1}}, {});
    mocap::PoseFrame f;
    f.markers = {{0.3, 0, 1}, {0.001, 0, 1}};  // a reflection 0.3 m off, and the drone
    t.name(f, at(0));
    REQUIRE(f.bodies[0].tracked);
    CHECK(f.bodies[0].position.isApprox(Vector3d(0.001, 0, 1)));
    CHECK(t.stats().stray == 1);
    // Next frame the drone's marker is missing: the reflection is 0.3 m from where it was,
    // beyond its gate (5 cm + 10 m/s x 10 ms = 15 cm): untracked, not fooled.
    mocap::PoseFrame g;
    g.markers = {{0.3, 0, 1}};
    t.name(g, at(1));
    CHECK_FALSE(g.bodies[0].tracked);
    CHECK(t.stats().stray == 2);
    // The gate grows while it is unseen, up to max_gate (0.5 m): after 0.1 s the 0.3 m
    // reflection would be within 5 cm + 1 m; the cap keeps it at 0.5 m, which it is inside:
    // a lone reflection near a long-lost drone is the limit of single-marker tracking.
    mocap::PoseFrame h;
    h.markers = {{0.3, 0, 1}};
    t.name(h, at(11));
    CHECK(h.bodies[0].tracked);
  }

  TEST_CASE("49 drones in a 7 x 7 grid, 0.5 m apart, turning: all named right") {
    std::vector<Vector3d> pads;
    std::vector<std::string> names;
    for (int i = 0; i < 49; ++i) {
      pads.emplace_back(0.5 * (i % 7), 0.5 * (i / 7), 0.0);
      names.push_back("cf" + std::to_string(i + 1));
    }
    MarkerTracker t(names, pads, {});
    std::mt19937_64 rng(5);
    for (int k = 0; k < 300; ++k) {
      // The whole grid rises, then turns about its centre at 0.5 rad/s.
      const double s = k / kRate;
      const double a = 0.5 * s;
      const Eigen::Matrix3d r = Eigen::AngleAxisd(a, Vector3d::UnitZ()).toRotationMatrix();
      const Vector3d c(1.5, 1.5, 0);
      std::vector<Vector3d> truth;
      for (const auto& p : pads)
        truth.push_back(c + r * (p - c) + Vector3d(0, 0, std::min(s, 1.0)));
      auto f = markers_of(truth, rng, 0.001);
      t.name(f, at(k));
      for (std::size_t i = 0; i < 49; ++i) {
        REQUIRE(f.bodies[i].tracked);
        CHECK((f.bodies[i].position - truth[i]).norm() < 0.01);
      }
    }
    CHECK(t.stats().missed == 0);
  }
}
