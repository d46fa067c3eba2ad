#pragma once
// The seeded generator of the simulation's radio faults (packet loss, the Crazyradio 2.0
// loss simulation). splitmix64 with our own uniform mapping, so a seed gives the same
// sequence with any standard library (std::uniform_real_distribution does not promise it).

#include <cstdint>

namespace flockd::sim {

class SimRng {
 public:
  explicit SimRng(std::uint64_t seed) : state_(seed) {}

  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1), 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  // True with probability p. p <= 0 and p >= 1 draw nothing, so a fault that is off does not
  // shift the sequence of the others.
  bool chance(double p) {
    if (p <= 0.0) return false;
    if (p >= 1.0) return true;
    return uniform() < p;
  }

 private:
  std::uint64_t state_;
};

}  // namespace flockd::sim
