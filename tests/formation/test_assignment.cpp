#include <doctest/doctest.h>

#include "formation/assignment.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

namespace {

using flockd::formation::assign_min_cost;
using flockd::formation::squared_distance_costs;

Eigen::MatrixXd matrix(Eigen::Index rows, Eigen::Index cols, std::initializer_list<double> v) {
  Eigen::MatrixXd m(rows, cols);
  auto it = v.begin();
  for (Eigen::Index i = 0; i < rows; ++i) {
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = *it++;
  }
  return m;
}

// True if `a` maps every row to a distinct column in range.
bool is_injective(const std::vector<int>& a, Eigen::Index cols) {
  std::vector<char> seen(static_cast<std::size_t>(cols), 0);
  for (int j : a) {
    if (j < 0 || j >= cols) return false;
    if (seen[static_cast<std::size_t>(j)]) return false;
    seen[static_cast<std::size_t>(j)] = 1;
  }
  return true;
}

double total_cost(const Eigen::MatrixXd& c, const std::vector<int>& a) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += c(static_cast<Eigen::Index>(i), a[i]);
  return s;
}

// Minimum over every injective map rows -> cols, by exhaustive depth-first search.
void brute_force(const Eigen::MatrixXd& c, Eigen::Index row, double sum, std::vector<char>& used,
                 double& best) {
  if (row == c.rows()) {
    best = std::min(best, sum);
    return;
  }
  for (Eigen::Index j = 0; j < c.cols(); ++j) {
    auto& u = used[static_cast<std::size_t>(j)];
    if (u) continue;
    u = 1;
    brute_force(c, row + 1, sum + c(row, j), used, best);
    u = 0;
  }
}

double brute_force_min(const Eigen::MatrixXd& c) {
  std::vector<char> used(static_cast<std::size_t>(c.cols()), 0);
  double best = std::numeric_limits<double>::infinity();
  brute_force(c, 0, 0.0, used, best);
  return best;
}

}  // namespace

TEST_SUITE("assignment") {
  TEST_CASE("hand-worked 3x3 where greedy fails") {
    // Greedy on the global minimum takes (1,1)=0 and ends at 6; the optimum is
    // 0->1 (1) + 1->0 (2) + 2->2 (2) = 5, and it is unique.
    const Eigen::MatrixXd c = matrix(3, 3,
                                     {4, 1, 3,  //
                                      2, 0, 5,  //
                                      3, 2, 2});
    const auto a = assign_min_cost(c);
    CHECK(a == std::vector<int>{1, 0, 2});
    CHECK(total_cost(c, a) == doctest::Approx(5.0));
  }

  TEST_CASE("hand-worked 3x3 needing a long augmenting path") {
    // Every row prefers column 0; optimum 0->2 (2) + 1->1 (3) + 2->0 (1) = 6.
    const Eigen::MatrixXd c = matrix(3, 3,
                                     {1, 4, 2,  //
                                      1, 3, 9,  //
                                      1, 9, 9});
    const auto a = assign_min_cost(c);
    CHECK(a == std::vector<int>{2, 1, 0});
    CHECK(total_cost(c, a) == doctest::Approx(6.0));
  }

  TEST_CASE("hand-worked 2x4 rectangular") {
    // Both rows prefer column 0; 0->1 (2) + 1->0 (1) = 3 beats 0->0 (1) + 1->3 (5) = 6.
    const Eigen::MatrixXd c = matrix(2, 4,
                                     {1, 2, 9, 9,  //
                                      1, 9, 9, 5});
    const auto a = assign_min_cost(c);
    CHECK(a == std::vector<int>{1, 0});
    CHECK(total_cost(c, a) == doctest::Approx(3.0));

    // Best columns are the last two; the first two go unused.
    const Eigen::MatrixXd d = matrix(2, 4,
                                     {9, 8, 7, 0.5,  //
                                      9, 8, 0.25, 7});
    CHECK(assign_min_cost(d) == std::vector<int>{3, 2});
  }

  TEST_CASE("identity is optimal") {
    for (Eigen::Index n : {1, 2, 5, 12}) {
      CAPTURE(n);
      Eigen::MatrixXd c = Eigen::MatrixXd::Ones(n, n) - Eigen::MatrixXd::Identity(n, n);
      std::vector<int> expected(static_cast<std::size_t>(n));
      std::iota(expected.begin(), expected.end(), 0);
      CHECK(assign_min_cost(c) == expected);
      // Also with extra, more expensive, columns.
      Eigen::MatrixXd wide = Eigen::MatrixXd::Constant(n, n + 3, 2.0);
      wide.leftCols(n) = c;
      CHECK(assign_min_cost(wide) == expected);
    }
  }

  TEST_CASE("empty and single row") {
    CHECK(assign_min_cost(Eigen::MatrixXd(0, 0)).empty());
    CHECK(assign_min_cost(Eigen::MatrixXd(0, 3)).empty());
    CHECK(assign_min_cost(matrix(1, 4, {3, 1, 2, 1.5})) == std::vector<int>{1});
    CHECK(assign_min_cost(matrix(1, 1, {7})) == std::vector<int>{0});
  }

  TEST_CASE("ties and zero costs") {
    SUBCASE("all zero") {
      const Eigen::MatrixXd c = Eigen::MatrixXd::Zero(4, 6);
      const auto a = assign_min_cost(c);
      REQUIRE(a.size() == 4);
      CHECK(is_injective(a, 6));
      CHECK(total_cost(c, a) == 0.0);
    }
    SUBCASE("all equal") {
      const Eigen::MatrixXd c = Eigen::MatrixXd::Constant(5, 5, 2.5);
      const auto a = assign_min_cost(c);
      CHECK(is_injective(a, 5));
      CHECK(total_cost(c, a) == doctest::Approx(12.5));
    }
    SUBCASE("two optima of equal cost") {
      // 0->0 + 1->1 = 0 + 0 and 0->1 + 1->0 = 0 + 0 tie; column 2 is worse.
      const Eigen::MatrixXd c = matrix(2, 3,
                                       {0, 0, 1,  //
                                        0, 0, 1});
      const auto a = assign_min_cost(c);
      CHECK(is_injective(a, 3));
      CHECK(a[0] != 2);
      CHECK(a[1] != 2);
    }
    SUBCASE("zero cost everywhere but one forced column") {
      // Row 2 must take column 1 (only zero); the others share zeros elsewhere.
      const Eigen::MatrixXd c = matrix(3, 3,
                                       {0, 0, 0,  //
                                        0, 0, 0,  //
                                        5, 0, 5});
      const auto a = assign_min_cost(c);
      CHECK(is_injective(a, 3));
      CHECK(a[2] == 1);
      CHECK(total_cost(c, a) == 0.0);
    }
  }

  TEST_CASE("negative costs") {
    const Eigen::MatrixXd c = matrix(2, 3,
                                     {-1, -5, 0,  //
                                      -4, -6, -1});
    // 0->1 (-5) + 1->0 (-4) = -9 beats 0->0 (-1) + 1->1 (-6) = -7.
    CHECK(assign_min_cost(c) == std::vector<int>{1, 0});
  }

  TEST_CASE("property: equals brute force over all injective maps") {
    std::mt19937 rng(20240611u);
    std::uniform_real_distribution<double> real(0.0, 10.0);
    std::uniform_int_distribution<int> small(0, 3);  // many ties and zeros
    int cases = 0;
    for (int trial = 0; trial < 400; ++trial) {
      const int n = std::uniform_int_distribution<int>(1, 7)(rng);
      const int m = std::uniform_int_distribution<int>(n, 8)(rng);
      Eigen::MatrixXd c(n, m);
      const bool integer = trial % 2 == 1;
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < m; ++j) c(i, j) = integer ? small(rng) : real(rng);
      }
      CAPTURE(trial);
      CAPTURE(n);
      CAPTURE(m);
      const auto a = assign_min_cost(c);
      REQUIRE(a.size() == static_cast<std::size_t>(n));
      REQUIRE(is_injective(a, m));
      const double best = brute_force_min(c);
      if (integer) {
        CHECK(total_cost(c, a) == best);  // small integers: exact in double
      } else {
        CHECK(total_cost(c, a) == doctest::Approx(best).epsilon(1e-12));
      }
      ++cases;
    }
    CHECK(cases == 400);
  }

  TEST_CASE("squared_distance_costs") {
    const std::vector<Eigen::Vector3d> from{{0, 0, 0}, {1, 2, 3}};
    const std::vector<Eigen::Vector3d> to{{1, 0, 0}, {0, 0, 2}, {1, 2, 3}};
    const Eigen::MatrixXd c = squared_distance_costs(from, to);
    REQUIRE(c.rows() == 2);
    REQUIRE(c.cols() == 3);
    CHECK(c(0, 0) == doctest::Approx(1.0));
    CHECK(c(0, 1) == doctest::Approx(4.0));
    CHECK(c(0, 2) == doctest::Approx(14.0));
    CHECK(c(1, 0) == doctest::Approx(13.0));
    CHECK(c(1, 1) == doctest::Approx(6.0));
    CHECK(c(1, 2) == doctest::Approx(0.0));
    CHECK(squared_distance_costs({}, to).size() == 0);
  }

  TEST_CASE("geometric: perturbed drones go to their nearest slots on a circle") {
    std::mt19937 rng(7u);
    std::uniform_real_distribution<double> jitter(-0.1, 0.1);
    for (int n : {3, 10, 30}) {
      CAPTURE(n);
      const double radius = 2.0 * n / 10.0 + 1.0;  // slot spacing >= ~1.2 m
      std::vector<Eigen::Vector3d> slots;
      for (int k = 0; k < n; ++k) {
        const double a = 2.0 * 3.14159265358979323846 * k / n;
        slots.emplace_back(radius * std::cos(a), radius * std::sin(a), 1.0);
      }
      std::vector<int> perm(static_cast<std::size_t>(n));
      std::iota(perm.begin(), perm.end(), 0);
      std::shuffle(perm.begin(), perm.end(), rng);
      std::vector<Eigen::Vector3d> drones;
      for (int k = 0; k < n; ++k) {
        drones.push_back(slots[static_cast<std::size_t>(perm[static_cast<std::size_t>(k)])] +
                         Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng)));
      }
      CHECK(assign_min_cost(squared_distance_costs(drones, slots)) == perm);

      // Fewer drones than slots: the first half of the drones still get theirs.
      std::vector<Eigen::Vector3d> half(drones.begin(), drones.begin() + (n + 1) / 2);
      const std::vector<int> half_perm(perm.begin(), perm.begin() + (n + 1) / 2);
      CHECK(assign_min_cost(squared_distance_costs(half, slots)) == half_perm);
    }
  }

  TEST_CASE("100x100 random: valid and no improving swap") {
    std::mt19937 rng(99u);
    std::uniform_real_distribution<double> real(0.0, 1.0);
    const Eigen::MatrixXd c = Eigen::MatrixXd::NullaryExpr(100, 100, [&] { return real(rng); });
    const auto a = assign_min_cost(c);
    REQUIRE(is_injective(a, 100));
    // Necessary condition for optimality: no pair of rows gains by swapping columns.
    int improving = 0;
    for (int i = 0; i < 100; ++i) {
      for (int k = i + 1; k < 100; ++k) {
        const auto si = static_cast<std::size_t>(i), sk = static_cast<std::size_t>(k);
        const double now = c(i, a[si]) + c(k, a[sk]);
        const double swapped = c(i, a[sk]) + c(k, a[si]);
        if (swapped < now - 1e-12) ++improving;
      }
    }
    CHECK(improving == 0);
    // Random uniform costs: the optimum is known to stay small (about pi^2/6 for large n).
    CHECK(total_cost(c, a) < 3.0);
  }
}
