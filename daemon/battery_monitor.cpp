#include "daemon/battery_monitor.hpp"

namespace flockd::daemon {

std::string_view to_string(BatteryLevel l) {
  switch (l) {
    case BatteryLevel::unknown:
      return "unknown";
    case BatteryLevel::unmeasured:
      return "unmeasured";
    case BatteryLevel::ok:
      return "ok";
    case BatteryLevel::warning:
      return "warning";
    case BatteryLevel::critical:
      return "critical";
  }
  return "?";
}

namespace {
// The start of a run of samples that all satisfy a condition, or nullopt when this one
// does not.
void track(std::optional<double>& since, bool holds, double t) {
  if (!holds) {
    since.reset();
  } else if (!since) {
    since = t;
  }
}
}  // namespace

std::optional<BatteryLevel> BatteryMonitor::sample(double t, double v) {
  volts_ = v;
  BatteryLevel next = level_;
  const bool plausible = v >= kImplausible_v;  // false for NaN too
  track(below_critical_since_, plausible && v < levels_.critical_v, t);
  track(below_warning_since_, plausible && v < levels_.warning_v, t);
  track(above_clear_since_, plausible && v >= levels_.warning_v + kHysteresis_v, t);
  const auto held = [&](const std::optional<double>& since) {
    return since && t - *since >= hold_s_;
  };
  if (level_ == BatteryLevel::critical) {
    next = BatteryLevel::critical;  // landed for it: it stays so
  } else if (!plausible) {
    next = BatteryLevel::unmeasured;
  } else if (held(below_critical_since_)) {
    next = BatteryLevel::critical;
  } else if (held(below_warning_since_)) {
    next = BatteryLevel::warning;
  } else if (level_ == BatteryLevel::warning) {
    if (held(above_clear_since_)) next = BatteryLevel::ok;
  } else {
    next = BatteryLevel::ok;
  }
  if (next == level_) return std::nullopt;
  level_ = next;
  return next;
}

}  // namespace flockd::daemon
