#include "crtp/link_health.hpp"

#include <algorithm>
#include <cstdio>

namespace flockd::crtp {

std::string_view to_string(LinkHealth h) {
  switch (h) {
    case LinkHealth::ok:
      return "OK";
    case LinkHealth::degraded:
      return "DEGRADED";
    case LinkHealth::lost:
      return "LOST";
  }
  return "?";
}

namespace {

std::string no_ack_for(Nanos age) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "no ack for %.3f s", to_seconds(age));
  return buf;
}

}  // namespace

HealthTracker::HealthTracker(HealthThresholds thresholds, Nanos start)
    : thresholds_(thresholds), last_ack_(start) {}

std::optional<HealthChange> HealthTracker::on_ack(Nanos t) {
  last_ack_ = std::max(last_ack_, t);
  forced_ = false;
  if (health_ == LinkHealth::ok) return std::nullopt;
  HealthChange c{health_, LinkHealth::ok, "acks resumed"};
  health_ = LinkHealth::ok;
  return c;
}

std::optional<HealthChange> HealthTracker::update(Nanos t) {
  if (forced_) return std::nullopt;
  const Nanos age = t - last_ack_;
  LinkHealth h = LinkHealth::ok;
  if (age >= thresholds_.lost) {
    h = LinkHealth::lost;
  } else if (age >= thresholds_.degraded) {
    h = LinkHealth::degraded;
  }
  // Only worse: getting better takes an ack (on_ack).
  if (static_cast<int>(h) <= static_cast<int>(health_)) return std::nullopt;
  HealthChange c{health_, h, no_ack_for(age)};
  health_ = h;
  return c;
}

std::optional<HealthChange> HealthTracker::force_lost(std::string reason) {
  forced_ = true;
  if (health_ == LinkHealth::lost) return std::nullopt;
  HealthChange c{health_, LinkHealth::lost, std::move(reason)};
  health_ = LinkHealth::lost;
  return c;
}

std::optional<Nanos> HealthTracker::next_change() const {
  if (forced_) return std::nullopt;
  switch (health_) {
    case LinkHealth::ok:
      return last_ack_ + thresholds_.degraded;
    case LinkHealth::degraded:
      return last_ack_ + thresholds_.lost;
    case LinkHealth::lost:
      return std::nullopt;
  }
  return std::nullopt;
}

void LatencyWindow::add(Nanos sample) {
  samples_[next_] = sample;
  next_ = (next_ + 1) % kCapacity;
  size_ = std::min(size_ + 1, kCapacity);
}

LatencySummary LatencyWindow::summary() const {
  LatencySummary s;
  s.samples = size_;
  if (size_ == 0) return s;
  std::array<Nanos, kCapacity> sorted = samples_;
  std::sort(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(size_));
  // Nearest rank: the smallest sample with at least p of the samples at or below it.
  auto rank = [&](double p) {
    const auto r = static_cast<std::size_t>(p * static_cast<double>(size_) + 0.999999);
    return sorted[std::clamp<std::size_t>(r, 1, size_) - 1];
  };
  s.p50 = rank(0.50);
  s.p95 = rank(0.95);
  s.max = sorted[size_ - 1];
  return s;
}

ExchangeCounts& ExchangeCounts::operator+=(const ExchangeCounts& o) {
  sent += o.sent;
  acked += o.acked;
  nulls += o.nulls;
  downlink += o.downlink;
  setpoints += o.setpoints;
  retries += o.retries;
  power_detected += o.power_detected;
  rssi_samples += o.rssi_samples;
  rssi_sum_dbm += o.rssi_sum_dbm;
  return *this;
}

void ExchangeWindow::add(Nanos t, const ExchangeCounts& c) {
  if (t < start_) t = start_;
  const std::int64_t i = index_of(t);
  Bucket& b = buckets_[static_cast<std::size_t>(i) % kBuckets];
  if (b.index != i) {
    b.index = i;
    b.counts = {};
  }
  b.counts += c;
}

ExchangeCounts ExchangeWindow::sum(Nanos now, Nanos* covered) const {
  ExchangeCounts total;
  const std::int64_t last = index_of(std::max(now, start_));
  const std::int64_t first = last - static_cast<std::int64_t>(kBuckets) + 1;
  for (const Bucket& b : buckets_) {
    if (b.index >= first && b.index <= last) total += b.counts;
  }
  if (covered) {
    // The current bucket counts for the part of it that has passed.
    const Nanos window_start = start_ + kBucket * std::max<std::int64_t>(first, 0);
    *covered = std::max(Nanos(0), now - window_start);
  }
  return total;
}

WindowRates window_rates(const ExchangeCounts& c, Nanos covered) {
  WindowRates r;
  const double s = to_seconds(covered);
  if (s > 0) {
    r.uplink_rate = static_cast<double>(c.sent) / s;
    r.downlink_rate = static_cast<double>(c.downlink) / s;
    r.setpoint_rate = static_cast<double>(c.setpoints) / s;
  }
  r.ack_rate = c.sent ? static_cast<double>(c.acked) / static_cast<double>(c.sent) : 1.0;
  r.null_fraction = c.sent ? static_cast<double>(c.nulls) / static_cast<double>(c.sent) : 0.0;
  r.congestion = c.sent ? 1.0 - r.null_fraction : 0.0;
  r.mean_retries = c.acked ? static_cast<double>(c.retries) / static_cast<double>(c.acked) : 0.0;
  if (c.acked) {
    r.power_detector_rate = static_cast<double>(c.power_detected) / static_cast<double>(c.acked);
  }
  if (c.rssi_samples) {
    r.rssi_dbm = static_cast<double>(c.rssi_sum_dbm) / static_cast<double>(c.rssi_samples);
  }
  return r;
}

}  // namespace flockd::crtp
