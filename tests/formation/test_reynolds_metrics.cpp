#include <doctest/doctest.h>

#include "formation/reynolds_metrics.hpp"
#include "tests/support/alloc_counter.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <limits>
#include <new>
#include <random>
#include <vector>

namespace {

using flockd::formation::DroneSample;
using flockd::formation::MetricsWindow;
using flockd::formation::ReynoldsMetrics;
using flockd::formation::RunningStat;
using flockd::formation::VcState;
using flockd::formation::Vec3;

constexpr double kTiny = 1e-9;

// A drone rigidly attached to the VC at `slot` (VC frame), exactly on its reference.
DroneSample rigid(const VcState& vc, const Vec3& slot) {
  DroneSample d;
  const Vec3 r = vc.pose().rotation * slot;
  d.position = vc.position + r;
  d.velocity = vc.velocity + vc.angular_velocity().cross(r);
  d.ref_position = d.position;
  return d;
}

// VC translating at constant velocity with a fixed heading.
VcState translating(double t) {
  VcState vc;
  vc.velocity = Vec3(0.4, -0.3, 0.1);
  vc.position = Vec3(1.0, 2.0, 1.0) + t * vc.velocity;
  vc.yaw = 0.7;
  return vc;
}

// VC translating and turning at a constant yaw rate.
VcState turning(double t, double yaw_rate) {
  VcState vc;
  vc.velocity = Vec3(0.2, 0.1, -0.05);
  vc.position = Vec3(-1.0, 0.5, 1.5) + t * vc.velocity;
  vc.yaw = 0.3 + yaw_rate * t;
  vc.yaw_rate = yaw_rate;
  return vc;
}

// Slots: an equilateral triangle of radius 1.5 plus one 1.5 m above the centre.
const std::array<Vec3, 4> kSlots{Vec3(1.5, 0.0, 0.0),
                                 Vec3(1.5 * std::cos(2.0 * flockd::formation::kPi / 3.0),
                                      1.5 * std::sin(2.0 * flockd::formation::kPi / 3.0), 0.0),
                                 Vec3(1.5 * std::cos(4.0 * flockd::formation::kPi / 3.0),
                                      1.5 * std::sin(4.0 * flockd::formation::kPi / 3.0), 0.0),
                                 Vec3(0.0, 0.0, 1.5)};

}  // namespace

TEST_SUITE("running_stat") {
  TEST_CASE("RunningStat: empty and single sample") {
    RunningStat s;
    CHECK(s.count() == 0);
    CHECK(s.mean() == 0.0);
    CHECK(s.stddev() == 0.0);
    s.add(3.25);
    CHECK(s.count() == 1);
    CHECK(s.mean() == doctest::Approx(3.25));
    CHECK(s.stddev() == 0.0);
    CHECK(s.min() == 3.25);
    CHECK(s.max() == 3.25);
  }

  TEST_CASE("RunningStat: population std of a known set") {
    // 2 4 4 4 5 5 7 9: mean 5, population std exactly 2 (sample std would be 2.138).
    RunningStat s;
    for (double x : {2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0}) s.add(x);
    CHECK(s.count() == 8);
    CHECK(s.mean() == doctest::Approx(5.0));
    CHECK(s.stddev() == doctest::Approx(2.0));
    CHECK(s.min() == 2.0);
    CHECK(s.max() == 9.0);
  }

  TEST_CASE("RunningStat: matches a two-pass computation") {
    std::mt19937 rng(12345u);
    for (double offset : {0.0, 1e6}) {  // a large offset breaks the naive sum-of-squares
      CAPTURE(offset);
      std::normal_distribution<double> normal(offset, 2.5);
      std::vector<double> xs(5000);
      for (double& x : xs) x = normal(rng);
      RunningStat s;
      for (double x : xs) s.add(x);
      double sum = 0.0;
      for (double x : xs) sum += x;
      const double mean = sum / static_cast<double>(xs.size());
      double ss = 0.0;
      double lo = xs[0], hi = xs[0];
      for (double x : xs) {
        ss += (x - mean) * (x - mean);
        lo = std::min(lo, x);
        hi = std::max(hi, x);
      }
      const double stddev = std::sqrt(ss / static_cast<double>(xs.size()));
      CHECK(s.count() == xs.size());
      CHECK(s.mean() == doctest::Approx(mean).epsilon(1e-12));
      CHECK(s.stddev() == doctest::Approx(stddev).epsilon(1e-9));
      CHECK(s.min() == lo);
      CHECK(s.max() == hi);
    }
  }
}

TEST_SUITE("reynolds_metrics") {
  TEST_CASE("no samples") {
    ReynoldsMetrics metrics(3, {});
    const auto& s = metrics.summary();
    REQUIRE(s.cohesion.size() == 3);
    REQUIRE(s.alignment.size() == 3);
    REQUIRE(s.reference_error.size() == 3);
    REQUIRE(s.separation.size() == 3);
    for (const auto& row : s.separation) CHECK(row.size() == 3);
    CHECK(s.cohesion[0].count() == 0);
    CHECK(s.min_separation == std::numeric_limits<double>::infinity());
    CHECK(s.min_pair_i == -1);
    CHECK(s.min_pair_j == -1);
  }

  TEST_CASE("rigid formation translating with the VC") {
    ReynoldsMetrics metrics(4, {});
    std::vector<DroneSample> drones(4);
    int samples = 0;
    for (int k = 0; k <= 100; ++k, ++samples) {
      const double t = 0.1 * k;
      const VcState vc = translating(t);
      for (std::size_t i = 0; i < 4; ++i) drones[i] = rigid(vc, kSlots[i]);
      metrics.add(t, vc, drones);
    }
    const auto& s = metrics.summary();
    for (std::size_t i = 0; i < 4; ++i) {
      CAPTURE(i);
      CHECK(s.cohesion[i].count() == static_cast<std::size_t>(samples));
      CHECK(s.cohesion[i].mean() == doctest::Approx(1.5));
      CHECK(s.cohesion[i].stddev() < kTiny);
      CHECK(s.alignment[i].mean() < kTiny);
      CHECK(s.alignment[i].max() < kTiny);
      CHECK(s.reference_error[i].max() < kTiny);
      CHECK(s.separation[i][i].count() == 0);
    }
    const double side = 1.5 * std::sqrt(3.0);   // triangle edge
    const double slant = 1.5 * std::sqrt(2.0);  // apex to each vertex
    for (std::size_t i = 0; i < 4; ++i) {
      for (std::size_t j = 0; j < 4; ++j) {
        if (i == j) continue;
        CAPTURE(i);
        CAPTURE(j);
        const double expected = (i == 3 || j == 3) ? slant : side;
        CHECK(s.separation[i][j].count() == static_cast<std::size_t>(samples));
        CHECK(s.separation[i][j].mean() == doctest::Approx(expected));
        CHECK(s.separation[i][j].stddev() < kTiny);
        CHECK(s.separation[j][i].mean() == s.separation[i][j].mean());
      }
    }
    CHECK(s.min_separation == doctest::Approx(slant));
    CHECK(s.min_pair_j == 3);
  }

  TEST_CASE("rigid formation rotating with the VC: the w x r term") {
    const double w = 0.5;  // rad/s
    ReynoldsMetrics rigid_metrics(4, {});
    ReynoldsMetrics static_metrics(4, {});   // drones that translate but do not turn
    ReynoldsMetrics sliding_metrics(4, {});  // drones moving at u in the VC frame
    const Vec3 u(0.12, -0.05, 0.0);          // |u| = 0.13
    std::vector<DroneSample> drones(4);
    for (int k = 0; k <= 200; ++k) {
      const double t = 0.05 * k;
      const VcState vc = turning(t, w);
      for (std::size_t i = 0; i < 4; ++i) drones[i] = rigid(vc, kSlots[i]);
      rigid_metrics.add(t, vc, drones);

      for (auto& d : drones) d.velocity = vc.velocity;
      static_metrics.add(t, vc, drones);

      // p = c + R (s + u t)  =>  v = v_VC + w x R (s + u t) + R u; relative velocity u.
      for (std::size_t i = 0; i < 4; ++i) {
        const Vec3 body = kSlots[i] + t * u;
        drones[i] = rigid(vc, body);
        drones[i].velocity += vc.pose().rotation * u;
      }
      sliding_metrics.add(t, vc, drones);
    }
    for (std::size_t i = 0; i < 4; ++i) {
      CAPTURE(i);
      CHECK(rigid_metrics.summary().alignment[i].max() < kTiny);
      CHECK(rigid_metrics.summary().cohesion[i].mean() == doctest::Approx(1.5));
      // Without the w x r term the VC-frame speed of a still-in-world drone is w * r_xy.
      const double r_xy = kSlots[i].head<2>().norm();
      CHECK(static_metrics.summary().alignment[i].mean() == doctest::Approx(w * r_xy));
      CHECK(static_metrics.summary().alignment[i].stddev() < kTiny);
      CHECK(sliding_metrics.summary().alignment[i].mean() == doctest::Approx(0.13).scale(0));
      CHECK(sliding_metrics.summary().alignment[i].stddev() < kTiny);
    }
    // The apex (slot 3) sits on the rotation axis: w x r = 0 there.
    CHECK(static_metrics.summary().alignment[3].mean() < kTiny);
  }

  TEST_CASE("constant reference offset") {
    ReynoldsMetrics metrics(2, {});
    std::vector<DroneSample> drones(2);
    for (int k = 0; k < 50; ++k) {
      const double t = 0.1 * k;
      const VcState vc = translating(t);
      drones[0] = rigid(vc, kSlots[0]);
      drones[1] = rigid(vc, kSlots[1]);
      drones[1].position += Vec3(0.3, 0.0, -0.4);  // lags its reference by 0.5 m
      metrics.add(t, vc, drones);
    }
    const auto& s = metrics.summary();
    CHECK(s.reference_error[0].max() < kTiny);
    CHECK(s.reference_error[1].count() == 50);
    CHECK(s.reference_error[1].mean() == doctest::Approx(0.5));
    CHECK(s.reference_error[1].stddev() < kTiny);
    CHECK(s.reference_error[1].min() == doctest::Approx(0.5));
    CHECK(s.reference_error[1].max() == doctest::Approx(0.5));
  }

  TEST_CASE("oscillating reference error") {
    const Vec3 dir = Vec3(0.0, 0.6, 0.8);  // unit
    SUBCASE("alternating 0.1 and 0.3") {
      ReynoldsMetrics metrics(1, {});
      std::vector<DroneSample> drones(1);
      for (int k = 0; k < 10; ++k) {
        const VcState vc = translating(0.1 * k);
        drones[0] = rigid(vc, kSlots[2]);
        drones[0].position += (k % 2 == 0 ? 0.1 : 0.3) * dir;
        metrics.add(0.1 * k, vc, drones);
      }
      const RunningStat& e = metrics.summary().reference_error[0];
      CHECK(e.count() == 10);
      CHECK(e.mean() == doctest::Approx(0.2));
      CHECK(e.stddev() == doctest::Approx(0.1).scale(0));
      CHECK(e.min() == doctest::Approx(0.1).scale(0));
      CHECK(e.max() == doctest::Approx(0.3));
    }
    SUBCASE("0.1 three times, 0.5 once: population, not sample, std") {
      ReynoldsMetrics metrics(1, {});
      std::vector<DroneSample> drones(1);
      for (int k = 0; k < 8; ++k) {
        const VcState vc = translating(0.1 * k);
        drones[0] = rigid(vc, kSlots[2]);
        drones[0].position += (k % 4 == 3 ? 0.5 : 0.1) * dir;
        metrics.add(0.1 * k, vc, drones);
      }
      const RunningStat& e = metrics.summary().reference_error[0];
      CHECK(e.mean() == doctest::Approx(0.2));
      CHECK(e.stddev() == doctest::Approx(std::sqrt(0.03)));  // sample std: 0.185
    }
  }

  TEST_CASE("steady-state window filters the means, not the minimum separation") {
    // VC still at (0,0,1). Drone 0 sits on it; drone 1 is at 1 + |t - 0.5| along x, its
    // reference at x = 1. Samples every 0.5 s from 0 to 3; the window [1, 2] (inclusive)
    // keeps t = 1, 1.5, 2.
    ReynoldsMetrics metrics(2, MetricsWindow{.t_begin = 1.0, .t_end = 2.0});
    VcState vc;
    vc.position = Vec3(0, 0, 1);
    std::vector<DroneSample> drones(2);
    drones[0].position = drones[0].ref_position = vc.position;
    drones[1].ref_position = Vec3(1, 0, 1);
    for (int k = 0; k <= 6; ++k) {
      const double t = 0.5 * k;
      drones[1].position = Vec3(1.0 + std::abs(t - 0.5), 0, 1);
      metrics.add(t, vc, drones);
    }
    // Just outside the window on both sides: ignored by the means.
    drones[1].position = Vec3(9, 0, 1);
    metrics.add(std::nextafter(1.0, 0.0), vc, drones);
    metrics.add(std::nextafter(2.0, 3.0), vc, drones);

    const auto& s = metrics.summary();
    const double std3 = std::sqrt(1.0 / 6.0);  // of {a - 0.5, a, a + 0.5}
    CHECK(s.cohesion[1].count() == 3);
    CHECK(s.cohesion[1].mean() == doctest::Approx(2.0));
    CHECK(s.cohesion[1].stddev() == doctest::Approx(std3));
    CHECK(s.cohesion[0].mean() < kTiny);
    CHECK(s.reference_error[1].mean() == doctest::Approx(1.0));
    CHECK(s.reference_error[1].stddev() == doctest::Approx(std3));
    CHECK(s.separation[0][1].count() == 3);
    CHECK(s.separation[0][1].mean() == doctest::Approx(2.0));
    CHECK(s.separation[1][0].count() == 3);
    CHECK(s.separation[1][0].stddev() == doctest::Approx(std3));
    CHECK(s.alignment[1].count() == 3);
    // The closest approach (1 m at t = 0.5) is outside the window but still reported.
    CHECK(s.min_separation == doctest::Approx(1.0));
    CHECK(s.min_separation_t == doctest::Approx(0.5));
    CHECK(s.min_pair_i == 0);
    CHECK(s.min_pair_j == 1);
  }

  TEST_CASE("detached drones are ignored entirely") {
    ReynoldsMetrics metrics(3, {});
    std::vector<DroneSample> drones(3);
    int attached_samples = 0;
    for (int k = 0; k < 20; ++k) {
      const double t = 0.1 * k;
      const VcState vc = translating(t);
      for (std::size_t i = 0; i < 3; ++i) drones[i] = rigid(vc, kSlots[i]);
      if (k % 4 == 0) {
        ++attached_samples;
      } else {
        // Detached: garbage state right on top of drone 0 and far from its reference.
        drones[2].attached = false;
        drones[2].position = drones[0].position;
        drones[2].velocity = Vec3(5, 5, 5);
      }
      metrics.add(t, vc, drones);
    }
    const auto& s = metrics.summary();
    const double side = 1.5 * std::sqrt(3.0);
    CHECK(s.cohesion[2].count() == static_cast<std::size_t>(attached_samples));
    CHECK(s.cohesion[2].mean() == doctest::Approx(1.5));
    CHECK(s.alignment[2].max() < kTiny);
    CHECK(s.reference_error[2].max() < kTiny);
    CHECK(s.separation[0][2].count() == static_cast<std::size_t>(attached_samples));
    CHECK(s.separation[2][1].count() == static_cast<std::size_t>(attached_samples));
    CHECK(s.separation[0][2].min() == doctest::Approx(side));
    CHECK(s.separation[0][1].count() == 20);
    CHECK(s.cohesion[0].count() == 20);
    CHECK(s.min_separation == doctest::Approx(side));

    // A drone never attached has no samples at all.
    ReynoldsMetrics never(2, {});
    drones.resize(2);
    drones[0] = rigid(translating(0), kSlots[0]);
    drones[1] = drones[0];
    drones[1].attached = false;
    never.add(0.0, translating(0), drones);
    CHECK(never.summary().cohesion[1].count() == 0);
    CHECK(never.summary().separation[0][1].count() == 0);
    CHECK(never.summary().min_separation == std::numeric_limits<double>::infinity());
    CHECK(never.summary().min_pair_i == -1);
  }

  TEST_CASE("minimum separation over the whole flight: value, pair and time") {
    // Four drones on a line 2 m apart; drone 3 swings toward drone 1 and passes 0.4 m from
    // it at t = 2.3 (before the window opens).
    ReynoldsMetrics metrics(4, MetricsWindow{.t_begin = 3.0, .t_end = 5.0});
    VcState vc;
    std::vector<DroneSample> drones(4);
    for (std::size_t i = 0; i < 3; ++i) {
      drones[i].position = drones[i].ref_position = Vec3(2.0 * static_cast<double>(i), 0, 1);
    }
    for (int k = 0; k <= 50; ++k) {
      const double t = 0.1 * k;
      // Drone 3 at (2, 0.4 + |t - 2.3|, 1): closest to drone 1 at (2, 0, 1).
      drones[3].position = Vec3(2.0, 0.4 + std::abs(t - 2.3), 1.0);
      drones[3].ref_position = drones[3].position;
      metrics.add(t, vc, drones);
    }
    const auto& s = metrics.summary();
    CHECK(s.min_separation == doctest::Approx(0.4));
    CHECK(s.min_pair_i == 1);
    CHECK(s.min_pair_j == 3);
    CHECK(s.min_separation_t == doctest::Approx(2.3));
    // In the window the pair is at 0.4 + (0.7 .. 2.7): mean 2.1.
    CHECK(s.separation[1][3].count() == 21);
    CHECK(s.separation[1][3].mean() == doctest::Approx(2.1));
    CHECK(s.separation[3][1].min() == doctest::Approx(1.1));
  }

  TEST_CASE("add allocates nothing") {
    constexpr std::size_t kDrones = 10;
    ReynoldsMetrics metrics(kDrones, MetricsWindow{.t_begin = 1.0, .t_end = 4.0});
    std::vector<DroneSample> drones(kDrones);
    const long before = flockd::testing::heap_allocations();
    for (int k = 0; k < 100; ++k) {
      const double t = 0.05 * k;
      const VcState vc = turning(t, 0.2);
      for (std::size_t i = 0; i < kDrones; ++i) {
        drones[i] = rigid(vc, Vec3(static_cast<double>(i), 0.5, 0.0));
        drones[i].attached = (i + static_cast<std::size_t>(k)) % 7 != 0;
      }
      metrics.add(t, vc, drones);
    }
    const long after = flockd::testing::heap_allocations();
    CHECK(after - before == 0);
    CHECK(metrics.summary().cohesion[1].count() > 0);  // the loop did record samples
    // The counter itself works.
    const long probe_before = flockd::testing::heap_allocations();
    void* volatile probe = ::operator new(16);
    ::operator delete(probe);
    CHECK(flockd::testing::heap_allocations() - probe_before == 1);
  }
}
