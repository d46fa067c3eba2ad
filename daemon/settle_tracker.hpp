#pragma once
// When a reshape is "done" on positions: the time from which every member stays within a
// tolerance of its new slot. Fed, sample by sample, the farthest any member is from its
// slot; settled at the first sample after which every later one is within, until the window
// closes (the next reshape, the landing). Pure: no clock, no station.

#include <limits>
#include <optional>

namespace flockd::daemon {

class SettleTracker {
 public:
  explicit SettleTracker(double tolerance_m) : tolerance_m_(tolerance_m) {}

  double tolerance() const { return tolerance_m_; }
  // The farthest any member is from its slot at t (infinity: a member's position unknown).
  // Ignored once closed.
  void add(double t, double farthest_m);
  // The window ended (the next reshape or the landing began): the answer is final.
  void close() { closed_ = true; }
  bool closed() const { return closed_; }

  // The first sample of the run of samples within tolerance that reaches the latest one;
  // none while the latest is outside (or before any sample). Once closed: the settle time.
  std::optional<double> within_since() const { return within_since_; }
  // How long the members have stayed within so far (0 when they are not).
  double within_for() const { return within_since_ ? last_t_ - *within_since_ : 0.0; }
  // The latest sample's farthest distance (infinity before any).
  double farthest() const { return farthest_m_; }
  bool sampled() const { return sampled_; }

 private:
  double tolerance_m_;
  std::optional<double> within_since_;
  double last_t_ = 0.0;
  double farthest_m_ = std::numeric_limits<double>::infinity();
  bool sampled_ = false;
  bool closed_ = false;
};

}  // namespace flockd::daemon
