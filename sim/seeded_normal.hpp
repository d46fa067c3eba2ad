#pragma once
// Random draws for the simulation that are the same on every standard library (the
// <random> distributions are not fixed by the standard; the engines are): a seed flies the
// same flight with libstdc++ and libc++.

#include <Eigen/Core>
#include <cmath>
#include <random>
#include <utility>

namespace flockd::sim {

// Uniform in [0, 1) with 53 random bits.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1p-53;
}

// Box-Muller: two independent standard normals.
inline std::pair<double, double> normal_pair(std::mt19937_64& rng) {
  constexpr double pi = 3.14159265358979323846;
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]: log is finite
  const double u2 = uniform01(rng);
  const double r = std::sqrt(-2.0 * std::log(u1));
  return {r * std::cos(2.0 * pi * u2), r * std::sin(2.0 * pi * u2)};
}

// Three independent standard normals (two Box-Muller pairs, the fourth draw unused).
inline Eigen::Vector3d normal3(std::mt19937_64& rng) {
  const auto [a, b] = normal_pair(rng);
  const double c = normal_pair(rng).first;
  return {a, b, c};
}

}  // namespace flockd::sim
