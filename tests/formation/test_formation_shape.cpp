#include <doctest/doctest.h>

#include "formation/formation_shape.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

namespace {

using flockd::formation::check_feasible;
using flockd::formation::FormationLimits;
using flockd::formation::FormationShape;
using flockd::formation::kPi;
using flockd::formation::line_axis_from_string;
using flockd::formation::LineAxis;
using flockd::formation::shape_kind_from_string;
using flockd::formation::ShapeKind;
using flockd::formation::ShapeSpec;
using flockd::formation::Slot;
using flockd::formation::Vec3;

Vec3 centroid(const std::vector<Slot>& s) {
  Vec3 c = Vec3::Zero();
  for (const auto& x : s) c += x.offset;
  return c / static_cast<double>(s.size());
}

double min_pair_distance(const std::vector<Slot>& s) {
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < s.size(); ++i) {
    for (std::size_t j = i + 1; j < s.size(); ++j) {
      d = std::min(d, (s[i].offset - s[j].offset).norm());
    }
  }
  return d;
}

double dist(const std::vector<Slot>& s, std::size_t i, std::size_t j) {
  return (s[i].offset - s[j].offset).norm();
}

FormationLimits loose() {
  FormationLimits l;
  l.d_min = 0.1;
  return l;
}

ShapeSpec polygon_radius(double r) {
  ShapeSpec s;
  s.kind = ShapeKind::polygon;
  s.radius = r;
  return s;
}

ShapeSpec polygon_side(double side) {
  ShapeSpec s;
  s.kind = ShapeKind::polygon;
  s.side = side;
  return s;
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

}  // namespace

TEST_SUITE("formation_shape") {
  TEST_CASE("names round trip") {
    for (auto k : {ShapeKind::polygon, ShapeKind::line, ShapeKind::grid, ShapeKind::wedge,
                   ShapeKind::layers, ShapeKind::offsets}) {
      CHECK(shape_kind_from_string(to_string(k)) == k);
    }
    CHECK_FALSE(shape_kind_from_string("hexagon").has_value());
    for (auto a : {LineAxis::lateral, LineAxis::longitudinal, LineAxis::vertical}) {
      CHECK(line_axis_from_string(to_string(a)) == a);
    }
    CHECK_FALSE(line_axis_from_string("diagonal").has_value());
  }

  TEST_CASE("polygon by radius: radius, side 2 r sin(pi/N), centroid, drone 0 in front") {
    for (std::size_t n : {3u, 4u, 5u, 6u}) {
      for (double r : {0.75, 1.0, 2.5}) {
        CAPTURE(n);
        CAPTURE(r);
        const FormationShape shape(polygon_radius(r), loose());
        auto slots = shape.slots(n);
        REQUIRE(slots.has_value());
        REQUIRE(slots->size() == n);
        const double side = 2.0 * r * std::sin(kPi / static_cast<double>(n));
        for (std::size_t i = 0; i < n; ++i) {
          CHECK((*slots)[i].offset.norm() == doctest::Approx(r));
          CHECK((*slots)[i].offset.z() == 0.0);
          CHECK((*slots)[i].yaw == 0.0);
          CHECK(dist(*slots, i, (i + 1) % n) == doctest::Approx(side));
        }
        CHECK(min_pair_distance(*slots) == doctest::Approx(side));
        CHECK(centroid(*slots).norm() < 1e-12);
        // Drone 0 at the front (+x); the next counter-clockwise (to the left, +y).
        CHECK(((*slots)[0].offset - Vec3(r, 0, 0)).norm() < 1e-12);
        CHECK((*slots)[1].offset.y() > 0.0);
        const double th = 2.0 * kPi / static_cast<double>(n);
        CHECK(((*slots)[1].offset - Vec3(r * std::cos(th), r * std::sin(th), 0)).norm() < 1e-12);
      }
    }
  }

  TEST_CASE("polygon by side keeps the side for any N") {
    for (std::size_t n = 2; n <= 9; ++n) {
      CAPTURE(n);
      const FormationShape shape(polygon_side(2.0), loose());
      auto slots = shape.slots(n);
      REQUIRE(slots.has_value());
      for (std::size_t i = 0; i < n; ++i) {
        CHECK(dist(*slots, i, (i + 1) % n) == doctest::Approx(2.0));
      }
      CHECK(min_pair_distance(*slots) == doctest::Approx(2.0));
      CHECK(centroid(*slots).norm() < 1e-12);
    }
    const FormationShape shape(polygon_side(2.0), loose());
    // Square of side 2: radius sqrt(2).
    CHECK(shape.geometry(4)[0].offset.norm() == doctest::Approx(std::sqrt(2.0)));
    // Triangle of side 2: radius 2 / sqrt(3).
    CHECK(shape.geometry(3)[0].offset.norm() == doctest::Approx(2.0 / std::sqrt(3.0)));
    // Side wins over radius when both are given.
    ShapeSpec both = polygon_side(2.0);
    both.radius = 5.0;
    CHECK(FormationShape(both, loose()).geometry(4)[0].offset.norm() ==
          doctest::Approx(std::sqrt(2.0)));
  }

  TEST_CASE("polygon default radius is d_max (the paper's eq.)") {
    FormationLimits lim;
    lim.d_min = 0.5;
    lim.d_max = 1.3;
    ShapeSpec spec;
    spec.kind = ShapeKind::polygon;
    const FormationShape shape(spec, lim);
    for (std::size_t n : {3u, 4u, 5u}) {
      auto slots = shape.slots(n);
      REQUIRE(slots.has_value());
      for (const auto& s : *slots) CHECK(s.offset.norm() == doctest::Approx(1.3));
    }
  }

  TEST_CASE("polygon of one drone sits on the VC") {
    const FormationShape shape(polygon_radius(1.0), loose());
    auto slots = shape.slots(1);
    REQUIRE(slots.has_value());
    REQUIRE(slots->size() == 1);
    CHECK((*slots)[0].offset.norm() == 0.0);
    CHECK(shape.slots(0).has_value());
    CHECK(shape.slots(0)->empty());
  }

  TEST_CASE("the corrected constraint 2 d_max sin(pi/N) >= d_min is the feasibility boundary") {
    for (std::size_t n = 3; n <= 10; ++n) {
      for (double d_min : {0.3, 0.5, 0.8}) {
        CAPTURE(n);
        CAPTURE(d_min);
        const double boundary = d_min / (2.0 * std::sin(kPi / static_cast<double>(n)));
        ShapeSpec spec;  // polygon, radius from d_max
        FormationLimits above{d_min, boundary * (1.0 + 1e-6)};
        FormationLimits below{d_min, boundary * (1.0 - 1e-6)};
        auto ok = FormationShape(spec, above).slots(n);
        CHECK(ok.has_value());
        auto bad = FormationShape(spec, below).slots(n);
        REQUIRE_FALSE(bad.has_value());
        CHECK(contains(bad.error().message, "below d_min"));
      }
    }
    // Concretely: the paper's sin(N/pi) would accept a square with d_max 0.3, d_min 0.5
    // (2 * 0.3 * sin(4/pi) = 0.57), but its side is 0.42.
    FormationLimits lim{0.5, 0.3};
    CHECK_FALSE(FormationShape(ShapeSpec{}, lim).slots(4).has_value());
  }

  TEST_CASE("feasibility errors name the pair and distances") {
    FormationLimits lim;
    lim.d_min = 0.5;
    auto r = FormationShape(polygon_radius(0.4), lim).slots(6);
    REQUIRE_FALSE(r.has_value());
    const std::string& m = r.error().message;
    CAPTURE(m);
    CHECK(contains(m, "slots"));
    CHECK(contains(m, "below d_min"));
    CHECK(contains(m, "0.400"));    // the side: 2 * 0.4 * sin(30 deg)
    CHECK(contains(m, "0.500"));    // d_min
    CHECK(contains(m, "6 pairs"));  // every side of the hexagon
    CHECK_FALSE(contains(m, "d_max"));

    // One pair only: the closest is named.
    std::vector<Slot> s = {{Vec3(0, 0, 0), 0}, {Vec3(0.3, 0, 0), 0}, {Vec3(5, 0, 0), 0}};
    auto one = check_feasible(s, lim);
    REQUIRE_FALSE(one.has_value());
    CHECK(contains(one.error().message, "slots 0 and 1"));
    CHECK(contains(one.error().message, "0.300"));
    CHECK_FALSE(contains(one.error().message, "pairs in all"));
  }

  TEST_CASE("d_max violations name the slot") {
    FormationLimits lim;
    lim.d_min = 0.5;
    lim.d_max = 1.0;
    std::vector<Slot> s = {{Vec3(0.9, 0, 0), 0}, {Vec3(-1.5, 0, 0), 0}, {Vec3(0, 0.5, 0), 0}};
    auto r = check_feasible(s, lim);
    REQUIRE_FALSE(r.has_value());
    const std::string& m = r.error().message;
    CAPTURE(m);
    CHECK(contains(m, "slot 1"));
    CHECK(contains(m, "1.500"));
    CHECK(contains(m, "beyond d_max"));
    CHECK(contains(m, "1.000"));
    CHECK_FALSE(contains(m, "below d_min"));

    // Both kinds at once are joined.
    std::vector<Slot> both = {
        {Vec3(0, 0, 0), 0}, {Vec3(0.1, 0, 0), 0}, {Vec3(0, 3, 0), 0}, {Vec3(0, -2, 0), 0}};
    auto b = check_feasible(both, lim);
    REQUIRE_FALSE(b.has_value());
    CAPTURE(b.error().message);
    CHECK(contains(b.error().message, "below d_min"));
    CHECK(contains(b.error().message, "slot 2"));  // the farthest, 3 m
    CHECK(contains(b.error().message, "2 slots in all"));

    // A polygon whose side-driven radius exceeds d_max.
    ShapeSpec spec = polygon_side(2.0);
    auto p = FormationShape(spec, lim).slots(6);  // radius 2
    REQUIRE_FALSE(p.has_value());
    CHECK(contains(p.error().message, "beyond d_max"));
  }

  TEST_CASE("check_feasible accepts boundary values") {
    FormationLimits lim;
    lim.d_min = 0.5;
    lim.d_max = 1.0;
    std::vector<Slot> s = {{Vec3(0.25, 0, 0), 0}, {Vec3(-0.25, 0, 0), 0}, {Vec3(0, 1.0, 0), 0}};
    CHECK(check_feasible(s, lim).has_value());
    CHECK(check_feasible({}, lim).has_value());
  }

  TEST_CASE("line: centred, spacing, axis and order") {
    ShapeSpec spec;
    spec.kind = ShapeKind::line;
    spec.spacing = 0.7;
    for (auto axis : {LineAxis::lateral, LineAxis::longitudinal, LineAxis::vertical}) {
      spec.axis = axis;
      for (std::size_t n : {2u, 3u, 4u, 7u}) {
        CAPTURE(n);
        auto slots = FormationShape(spec, loose()).slots(n);
        REQUIRE(slots.has_value());
        CHECK(centroid(*slots).norm() < 1e-12);
        for (std::size_t i = 0; i + 1 < n; ++i) {
          CHECK(dist(*slots, i, i + 1) == doctest::Approx(0.7));
        }
        CHECK(dist(*slots, 0, n - 1) == doctest::Approx(0.7 * static_cast<double>(n - 1)));
        const Vec3 first = (*slots)[0].offset;
        switch (axis) {
          case LineAxis::lateral:  // left (+y) to right
            CHECK(first.y() == doctest::Approx(0.35 * static_cast<double>(n - 1)));
            CHECK(first.x() == 0.0);
            break;
          case LineAxis::longitudinal:  // front first
            CHECK(first.x() == doctest::Approx(0.35 * static_cast<double>(n - 1)));
            CHECK(first.y() == 0.0);
            break;
          case LineAxis::vertical:  // top first
            CHECK(first.z() == doctest::Approx(0.35 * static_cast<double>(n - 1)));
            CHECK(first.x() == 0.0);
            break;
        }
      }
    }
  }

  TEST_CASE("grid: rows from the front, centred, neighbours at spacing") {
    ShapeSpec spec;
    spec.kind = ShapeKind::grid;
    spec.spacing = 0.6;
    // 4 drones: 2 x 2 by default.
    auto four = FormationShape(spec, loose()).slots(4);
    REQUIRE(four.has_value());
    CHECK(centroid(*four).norm() < 1e-12);
    CHECK(((*four)[0].offset - Vec3(0.3, 0.3, 0)).norm() < 1e-12);   // front left
    CHECK(((*four)[1].offset - Vec3(0.3, -0.3, 0)).norm() < 1e-12);  // front right
    CHECK(((*four)[2].offset - Vec3(-0.3, 0.3, 0)).norm() < 1e-12);
    CHECK(((*four)[3].offset - Vec3(-0.3, -0.3, 0)).norm() < 1e-12);
    CHECK(min_pair_distance(*four) == doctest::Approx(0.6));

    for (std::size_t n = 2; n <= 12; ++n) {
      CAPTURE(n);
      auto s = FormationShape(spec, loose()).slots(n);
      REQUIRE(s.has_value());
      CHECK(centroid(*s).norm() < 1e-12);
      CHECK(min_pair_distance(*s) == doctest::Approx(0.6));
      // In a full grid every slot has a neighbour exactly one spacing away.
      const auto cols = static_cast<std::size_t>(std::ceil(std::sqrt(static_cast<double>(n))));
      if (n % cols != 0) continue;
      for (std::size_t i = 0; i < n; ++i) {
        double nearest = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j < n; ++j) {
          if (j != i) nearest = std::min(nearest, dist(*s, i, j));
        }
        CHECK(nearest == doctest::Approx(0.6));
      }
    }

    // Explicit columns: 5 drones in 3 columns: a row of 3 then a centred row of 2.
    spec.columns = 3;
    auto five = FormationShape(spec, loose()).geometry(5);
    CHECK(centroid(five).norm() < 1e-12);
    CHECK(five[0].offset.x() == doctest::Approx(five[2].offset.x()));
    CHECK(five[0].offset.x() - five[3].offset.x() == doctest::Approx(0.6));
    CHECK(five[3].offset.y() == doctest::Approx(-five[4].offset.y()));
    CHECK(five[3].offset.y() - five[4].offset.y() == doctest::Approx(0.6));
    CHECK(five[0].offset.y() - five[2].offset.y() == doctest::Approx(1.2));
  }

  TEST_CASE("wedge: apex in front, arms at the opening angle, spacing along the arms") {
    ShapeSpec spec;
    spec.kind = ShapeKind::wedge;
    spec.spacing = 0.8;
    spec.wedge_angle = kPi / 2.0;
    auto s = FormationShape(spec, loose()).slots(5);
    REQUIRE(s.has_value());
    CHECK(centroid(*s).norm() < 1e-12);
    // Apex foremost.
    for (std::size_t i = 1; i < 5; ++i) CHECK((*s)[0].offset.x() > (*s)[i].offset.x());
    // 1, 3 on the left arm; 2, 4 on the right.
    CHECK((*s)[1].offset.y() > 0.0);
    CHECK((*s)[2].offset.y() < 0.0);
    CHECK(dist(*s, 0, 1) == doctest::Approx(0.8));
    CHECK(dist(*s, 0, 2) == doctest::Approx(0.8));
    CHECK(dist(*s, 1, 3) == doctest::Approx(0.8));
    CHECK(dist(*s, 2, 4) == doctest::Approx(0.8));
    CHECK(dist(*s, 0, 3) == doctest::Approx(1.6));
    // Each arm 45 deg off the backward axis: the full opening is 90 deg.
    const Vec3 left = (*s)[3].offset - (*s)[0].offset, right = (*s)[4].offset - (*s)[0].offset;
    CHECK(std::acos(left.normalized().dot(right.normalized())) == doctest::Approx(kPi / 2.0));
    CHECK(std::atan2(left.y(), -left.x()) == doctest::Approx(kPi / 4.0));
  }

  TEST_CASE("layers: stacked at layer_spacing, centred, each layer a shape") {
    ShapeSpec spec;
    spec.kind = ShapeKind::layers;
    spec.layer_count = 2;
    spec.layer_spacing = 0.9;
    spec.layer_shape = ShapeKind::polygon;
    spec.radius = 1.0;
    // 6 drones: two triangles.
    auto s = FormationShape(spec, loose()).slots(6);
    REQUIRE(s.has_value());
    CHECK(centroid(*s).norm() < 1e-12);
    std::set<long> levels;
    for (const auto& x : *s) levels.insert(std::lround(x.offset.z() * 1e6));
    REQUIRE(levels.size() == 2);
    CHECK(static_cast<double>(*levels.rbegin() - *levels.begin()) * 1e-6 == doctest::Approx(0.9));
    // The first layer on top.
    CHECK((*s)[0].offset.z() == doctest::Approx(0.45));
    CHECK((*s)[3].offset.z() == doctest::Approx(-0.45));
    // Within a layer a triangle of radius 1.
    CHECK(dist(*s, 0, 1) == doctest::Approx(std::sqrt(3.0)));
    CHECK(Vec3((*s)[4].offset.x(), (*s)[4].offset.y(), 0).norm() == doctest::Approx(1.0));

    // 5 drones over 3 layers: 2, 2, 1; the levels stay layer_spacing apart after the
    // re-centring.
    spec.layer_count = 3;
    auto f = FormationShape(spec, loose()).slots(5);
    REQUIRE(f.has_value());
    CHECK(centroid(*f).norm() < 1e-12);
    CHECK((*f)[0].offset.z() - (*f)[2].offset.z() == doctest::Approx(0.9));
    CHECK((*f)[2].offset.z() - (*f)[4].offset.z() == doctest::Approx(0.9));
    CHECK((*f)[0].offset.z() == doctest::Approx((*f)[1].offset.z()));
  }

  TEST_CASE("offsets: taken as given, in priority order, and capacity") {
    ShapeSpec spec;
    spec.kind = ShapeKind::offsets;
    spec.offsets = {{Vec3(2, 0, 0), 0.5}, {Vec3(2, 1, 0), -0.5}, {Vec3(2, 0, 1), 0.0}};
    const FormationShape shape(spec, loose());
    REQUIRE(shape.capacity().has_value());
    CHECK(*shape.capacity() == 3);
    auto s = shape.slots(3);
    REQUIRE(s.has_value());
    // Not re-centred.
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK(((*s)[i].offset - spec.offsets[i].offset).norm() == 0.0);
      CHECK((*s)[i].yaw == spec.offsets[i].yaw);
    }
    auto two = shape.slots(2);
    REQUIRE(two.has_value());
    REQUIRE(two->size() == 2);
    CHECK(((*two)[1].offset - Vec3(2, 1, 0)).norm() == 0.0);
    auto four = shape.slots(4);
    REQUIRE_FALSE(four.has_value());
    CHECK(contains(four.error().message, "only 3 slots"));
    // Other shapes are unbounded.
    CHECK_FALSE(FormationShape(polygon_radius(1.0), loose()).capacity().has_value());
  }

  TEST_CASE("phase rotates the whole shape about z") {
    ShapeSpec spec = polygon_radius(1.0);
    spec.phase = kPi / 4.0;
    auto s = FormationShape(spec, loose()).slots(4);
    REQUIRE(s.has_value());
    CHECK(((*s)[0].offset - Vec3(std::sqrt(0.5), std::sqrt(0.5), 0)).norm() < 1e-12);
    CHECK(min_pair_distance(*s) == doctest::Approx(std::sqrt(2.0)));

    ShapeSpec line;
    line.kind = ShapeKind::line;
    line.spacing = 1.0;
    line.phase = kPi / 2.0;  // lateral (left first) becomes longitudinal, back first
    auto l = FormationShape(line, loose()).slots(3);
    REQUIRE(l.has_value());
    CHECK(((*l)[0].offset - Vec3(-1, 0, 0)).norm() < 1e-12);
    CHECK(((*l)[2].offset - Vec3(1, 0, 0)).norm() < 1e-12);
  }
}
