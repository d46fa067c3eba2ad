#pragma once
// Lateness of the streaming ticks: how long after its absolute deadline each tick ran.
// A fixed histogram (10 us buckets up to 100 ms, one overflow bucket), so a 10-minute flight
// uses the same memory as a 10-second one; percentiles by nearest rank.

#include <array>
#include <cstdint>

#include "base/clock.hpp"

namespace flockd::daemon {

class LatenessHistogram {
 public:
  static constexpr Nanos kBucket = std::chrono::microseconds(10);
  static constexpr std::size_t kBuckets = 10000;  // 100 ms

  void add(Nanos lateness);
  std::uint64_t count() const { return count_; }
  Nanos max() const { return max_; }
  // q in [0, 1]; the upper edge of the bucket holding the nearest-rank sample.
  Nanos percentile(double q) const;
  void clear();

 private:
  std::array<std::uint32_t, kBuckets + 1> buckets_{};
  std::uint64_t count_ = 0;
  Nanos max_{0};
};

}  // namespace flockd::daemon
