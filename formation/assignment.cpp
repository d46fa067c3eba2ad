#include "formation/assignment.hpp"

#include <algorithm>
#include <cassert>
#include <cstddef>
#include <limits>
#include <span>

namespace flockd::formation {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Working storage of one solve, carved out of three buffers so a call allocates only
// those and the result.
struct Workspace {
  std::span<double> u;       // [n] row potentials
  std::span<double> v;       // [m] column potentials
  std::span<double> dist;    // [m] shortest reduced path length to each column
  std::span<int> row4col;    // [m] row assigned to each column, -1 = free
  std::span<int> path;       // [m] row preceding each column on its shortest path
  std::span<int> remaining;  // [m] columns not yet settled in this search
  std::span<char> row_seen;  // [n] rows reached in this search
  std::span<char> col_seen;  // [m] columns settled in this search
};

// One Dijkstra search on the reduced costs c(i,j) - u[i] - v[j] >= 0 from row `start`
// (free) to the nearest free column. Among columns at the same distance a free one is taken
// first, which ends the search early on ties and zero costs. Returns the free column
// reached; `min_val` is its distance.
int shortest_augmenting_path(const Eigen::MatrixXd& cost, Workspace& w, int start,
                             double& min_val) {
  const auto m = static_cast<int>(cost.cols());
  for (int j = 0; j < m; ++j) w.remaining[static_cast<std::size_t>(j)] = m - 1 - j;
  int num_remaining = m;
  std::fill(w.dist.begin(), w.dist.end(), kInf);
  std::fill(w.row_seen.begin(), w.row_seen.end(), char{0});
  std::fill(w.col_seen.begin(), w.col_seen.end(), char{0});

  min_val = 0.0;
  int i = start;
  while (true) {
    w.row_seen[static_cast<std::size_t>(i)] = 1;
    const double ui = w.u[static_cast<std::size_t>(i)];
    int best_it = -1;
    double lowest = kInf;
    for (int it = 0; it < num_remaining; ++it) {
      const auto j = static_cast<std::size_t>(w.remaining[static_cast<std::size_t>(it)]);
      const double r = min_val + cost(i, static_cast<Eigen::Index>(j)) - ui - w.v[j];
      // Branch-free on purpose: this comparison is unpredictable and a mispredicted branch
      // here costs more than the rest of the loop body.
      const double old = w.dist[j];
      const int keep = -static_cast<int>(!(r < old));  // all ones to keep the old path
      const double d = std::min(r, old);
      w.dist[j] = d;
      w.path[j] = (w.path[j] & keep) | (i & ~keep);
      if (d < lowest || (d == lowest && w.row4col[j] == -1)) {
        lowest = d;
        best_it = it;
      }
    }
    // Costs are finite and a free column exists (n <= m), so one is always reachable.
    assert(best_it >= 0 && lowest < kInf);
    min_val = lowest;
    const int j = w.remaining[static_cast<std::size_t>(best_it)];
    w.col_seen[static_cast<std::size_t>(j)] = 1;
    w.remaining[static_cast<std::size_t>(best_it)] =
        w.remaining[static_cast<std::size_t>(--num_remaining)];
    if (w.row4col[static_cast<std::size_t>(j)] == -1) return j;
    i = w.row4col[static_cast<std::size_t>(j)];
  }
}

}  // namespace

// Shortest augmenting path Hungarian method with dual potentials (Kuhn-Munkres in the
// Jonker-Volgenant form, as in Crouse, "On implementing 2D rectangular assignment
// algorithms", 2016). Rows are inserted one at a time: a Dijkstra search over reduced costs
// finds the cheapest alternating path to a free column, the potentials are updated so the
// reduced costs stay >= 0 and are 0 on the matching, and the path is flipped. O(n^2 m).
std::vector<int> assign_min_cost(const Eigen::MatrixXd& cost) {
  assert(cost.rows() <= cost.cols() && "assign_min_cost: more rows (drones) than slots");
  assert(cost.allFinite() && "assign_min_cost: costs must be finite");
  const auto n = static_cast<std::size_t>(cost.rows());
  const auto m = static_cast<std::size_t>(cost.cols());
  std::vector<int> col4row(n, -1);
  if (n == 0) return col4row;

  std::vector<double> reals(n + 2 * m, 0.0);
  std::vector<int> ints(3 * m, -1);
  std::vector<char> flags(n + m, 0);
  Workspace w{
      .u = std::span(reals).subspan(0, n),
      .v = std::span(reals).subspan(n, m),
      .dist = std::span(reals).subspan(n + m, m),
      .row4col = std::span(ints).subspan(0, m),
      .path = std::span(ints).subspan(m, m),
      .remaining = std::span(ints).subspan(2 * m, m),
      .row_seen = std::span(flags).subspan(0, n),
      .col_seen = std::span(flags).subspan(n, m),
  };

  // Greedy start: u[i] = row minimum and v = 0 are dual feasible, and a row whose minimum
  // lies in a still free column can take it at once (the edge is tight). Free columns keep
  // v = 0 and every v stays <= 0, so the complementary slackness of the rectangular problem
  // holds throughout. On random costs this settles most rows for O(nm).
  for (std::size_t i = 0; i < n; ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    const double lo = cost.row(row).minCoeff();
    w.u[i] = lo;
    for (std::size_t j = 0; j < m; ++j) {
      if (w.row4col[j] == -1 && cost(row, static_cast<Eigen::Index>(j)) == lo) {
        w.row4col[j] = static_cast<int>(i);
        col4row[i] = static_cast<int>(j);
        break;
      }
    }
  }

  for (std::size_t cur = 0; cur < n; ++cur) {
    if (col4row[cur] != -1) continue;
    double min_val = 0.0;
    const int sink = shortest_augmenting_path(cost, w, static_cast<int>(cur), min_val);

    // Potentials: rows and columns reached by the search move by how much closer than the
    // sink they were, which keeps every reduced cost >= 0 and tight on the new matching.
    w.u[cur] += min_val;
    for (std::size_t i = 0; i < n; ++i) {
      if (w.row_seen[i] && i != cur) {
        w.u[i] += min_val - w.dist[static_cast<std::size_t>(col4row[i])];
      }
    }
    for (std::size_t j = 0; j < m; ++j) {
      if (w.col_seen[j]) w.v[j] -= min_val - w.dist[j];
    }

    // Flip the alternating path from the sink back to the new row.
    int j = sink;
    while (true) {
      const int i = w.path[static_cast<std::size_t>(j)];
      w.row4col[static_cast<std::size_t>(j)] = i;
      std::swap(col4row[static_cast<std::size_t>(i)], j);
      if (i == static_cast<int>(cur)) break;
    }
  }
  return col4row;
}

Eigen::MatrixXd squared_distance_costs(const std::vector<Eigen::Vector3d>& from,
                                       const std::vector<Eigen::Vector3d>& to) {
  const auto rows = static_cast<Eigen::Index>(from.size());
  const auto cols = static_cast<Eigen::Index>(to.size());
  Eigen::MatrixXd cost(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j) {
    const Eigen::Vector3d& b = to[static_cast<std::size_t>(j)];
    for (Eigen::Index i = 0; i < rows; ++i) {
      cost(i, j) = (from[static_cast<std::size_t>(i)] - b).squaredNorm();
    }
  }
  return cost;
}

}  // namespace flockd::formation
