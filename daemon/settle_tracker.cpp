#include "daemon/settle_tracker.hpp"

namespace flockd::daemon {

void SettleTracker::add(double t, double farthest_m) {
  if (closed_) return;
  sampled_ = true;
  last_t_ = t;
  farthest_m_ = farthest_m;
  if (farthest_m > tolerance_m_) {
    within_since_.reset();  // a member left: the run starts again at the next sample within
  } else if (!within_since_) {
    within_since_ = t;
  }
}

}  // namespace flockd::daemon
