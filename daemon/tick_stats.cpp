#include "daemon/tick_stats.hpp"

#include <algorithm>
#include <cmath>

namespace flockd::daemon {

void LatenessHistogram::add(Nanos lateness) {
  const Nanos l = std::max(lateness, Nanos(0));
  const auto index = static_cast<std::size_t>(l / kBucket);
  ++buckets_[std::min(index, kBuckets)];
  ++count_;
  max_ = std::max(max_, l);
}

Nanos LatenessHistogram::percentile(double q) const {
  if (count_ == 0) return Nanos(0);
  const auto rank = static_cast<std::uint64_t>(
      std::max(1.0, std::ceil(std::clamp(q, 0.0, 1.0) * static_cast<double>(count_))));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i <= kBuckets; ++i) {
    seen += buckets_[i];
    if (seen >= rank)
      return i == kBuckets ? max_ : std::min(max_, kBucket * static_cast<int>(i + 1));
  }
  return max_;
}

void LatenessHistogram::clear() {
  *this = LatenessHistogram();
}

}  // namespace flockd::daemon
