#pragma once
// Optimal assignment of drones to slots (Hungarian method, O(n^2 m)).

#include <Eigen/Core>
#include <vector>

namespace flockd::formation {

// cost is rows = drones (n) by cols = slots (m), n <= m. Returns, for each row, the column
// assigned to it, minimising the sum of costs; every column used at most once.
// Precondition (asserted): n <= m, all costs finite.
std::vector<int> assign_min_cost(const Eigen::MatrixXd& cost);

// Cost matrix of squared distances from each point in `from` to each point in `to`.
Eigen::MatrixXd squared_distance_costs(const std::vector<Eigen::Vector3d>& from,
                                       const std::vector<Eigen::Vector3d>& to);

}  // namespace flockd::formation
