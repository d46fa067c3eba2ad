#pragma once
// Link health and link statistics (docs/radio.md).
//
// Health is judged by one thing only: the time since the last ack. OK below the degraded
// threshold, DEGRADED below the lost threshold, LOST above it (defaults 0.1 s / 0.5 s, under
// the firmware's 0.5 s level-out and 2 s motors-off watchdogs). A count of lost packets
// would depend on how often a link is served; time does not. Every change is an event.
//
// Statistics are counters since the link was added plus rates over a sliding window
// (1 s, in 100 ms buckets): ack rate, uplink and downlink packet rates, null-packet
// fraction (congestion), and echo latency percentiles over the last 100 round trips.

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "base/clock.hpp"

namespace flockd::crtp {

enum class LinkHealth { ok, degraded, lost };
std::string_view to_string(LinkHealth h);

struct HealthThresholds {
  Nanos degraded = std::chrono::milliseconds(100);  // no ack for this long: DEGRADED
  Nanos lost = std::chrono::milliseconds(500);      // no ack for this long: LOST
  bool operator==(const HealthThresholds&) const = default;
};

using LinkId = std::uint32_t;

// One health change of one link, queued for the owner (RadioScheduler::take_link_events).
// A link is known by (radio, link): link ids are numbered per dongle, so two dongles each
// have a link 0.
struct LinkEvent {
  Nanos t{0};  // when the scheduler noticed it
  LinkId link = 0;
  std::string link_name;
  LinkHealth from = LinkHealth::ok;
  LinkHealth to = LinkHealth::ok;
  std::string reason;  // "no ack for 0.500 s", "acks resumed", "dongle MOCK01: no_device"
  int radio = 0;       // set by the scheduler: its RadioSchedulerConfig::radio_index
};

struct HealthChange {
  LinkHealth from = LinkHealth::ok;
  LinkHealth to = LinkHealth::ok;
  std::string reason;
};

// The health state machine of one link. Starts as if an ack had come at `start`, so a link
// that never answers goes LOST `lost` after it was added.
class HealthTracker {
 public:
  HealthTracker(HealthThresholds thresholds, Nanos start);

  LinkHealth health() const { return health_; }
  Nanos last_ack() const { return last_ack_; }
  const HealthThresholds& thresholds() const { return thresholds_; }

  // An ack at t: OK again if it was not.
  std::optional<HealthChange> on_ack(Nanos t);
  // Re-judges the age of the last ack at t.
  std::optional<HealthChange> update(Nanos t);
  // LOST now, whatever the age (a dongle fault); only an ack makes it OK again.
  std::optional<HealthChange> force_lost(std::string reason);
  // When update() would next change the state (nullopt: only an ack can).
  std::optional<Nanos> next_change() const;

 private:
  HealthThresholds thresholds_;
  Nanos last_ack_;
  LinkHealth health_ = LinkHealth::ok;
  bool forced_ = false;
};

struct LatencySummary {
  std::size_t samples = 0;  // round trips in the window (at most LatencyWindow::kCapacity)
  Nanos p50{0};
  Nanos p95{0};
  Nanos max{0};
  bool operator==(const LatencySummary&) const = default;
};

// The last kCapacity round-trip times; percentiles by nearest rank. No allocation.
class LatencyWindow {
 public:
  static constexpr std::size_t kCapacity = 100;
  void add(Nanos sample);
  LatencySummary summary() const;
  void clear() { size_ = next_ = 0; }

 private:
  std::array<Nanos, kCapacity> samples_{};
  std::size_t size_ = 0;
  std::size_t next_ = 0;
};

// Counts per exchange, summed over the last kBuckets x kBucket of time.
struct ExchangeCounts {
  std::uint64_t sent = 0;  // unicast packets put on air (each USB exchange)
  std::uint64_t acked = 0;
  std::uint64_t nulls = 0;           // of the sent, null packets (polls)
  std::uint64_t downlink = 0;        // accepted downlink packets that carried data
  std::uint64_t setpoints = 0;       // acked setpoints
  std::uint64_t retries = 0;         // radio retransmissions (status byte)
  std::uint64_t power_detected = 0;  // of the acked, with the power-detector bit (> -64 dBm)
  std::uint64_t rssi_samples = 0;    // of the acked, with an RSSI (CR2 inline mode 2)
  std::int64_t rssi_sum_dbm = 0;     // their sum
  ExchangeCounts& operator+=(const ExchangeCounts& o);
};

class ExchangeWindow {
 public:
  static constexpr std::size_t kBuckets = 10;
  static constexpr Nanos kBucket = std::chrono::milliseconds(100);
  static constexpr Nanos kSpan = kBucket * static_cast<int>(kBuckets);

  explicit ExchangeWindow(Nanos start = Nanos(0)) : start_(start) {}
  void add(Nanos t, const ExchangeCounts& c);
  // The counts of the window ending at `now` and the time it covers (less than kSpan
  // shortly after start).
  ExchangeCounts sum(Nanos now, Nanos* covered = nullptr) const;

 private:
  struct Bucket {
    std::int64_t index = -1;  // which kBucket-long slice of time it holds
    ExchangeCounts counts;
  };
  std::int64_t index_of(Nanos t) const { return (t - start_) / kBucket; }
  Nanos start_;
  std::array<Bucket, kBuckets> buckets_{};
};

// Rates of a window, derived once for links and dongles alike.
struct WindowRates {
  double uplink_rate = 0.0;    // exchanges per second
  double ack_rate = 0.0;       // acked / sent (1 when nothing was sent)
  double downlink_rate = 0.0;  // data-carrying downlink packets per second
  double setpoint_rate = 0.0;  // acked setpoints per second
  double null_fraction = 0.0;  // null packets / sent
  double congestion = 0.0;     // 1 - null_fraction (cflib's uplink congestion)
  double mean_retries = 0.0;   // per acked packet
  // The signal: every dongle sets the power-detector bit on an ack stronger than -64 dBm
  // (the PA's nRF24 RPD; the 2.0 compares its RSSI); a 2.0 from firmware 5.3 also measures
  // each ack (inline mode 2).
  std::optional<double> power_detector_rate;  // per acked packet; nullopt: none acked
  std::optional<double> rssi_dbm;             // mean over the acks that had one; nullopt: none did
};
WindowRates window_rates(const ExchangeCounts& c, Nanos covered);

}  // namespace flockd::crtp
