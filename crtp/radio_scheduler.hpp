#pragma once
// One RadioScheduler per Crazyradio dongle (docs/radio.md): it owns the dongle's driver,
// serves all of the dongle's links and its broadcasts, one USB exchange at a time:
//
//   1. the emergency lane (emergency_broadcast) before anything else;
//   2. then the oldest work first, each slot one exchange: every link claims the slot for
//      what it would send (a safelink probe, a retransmission, a setpoint, a request, an
//      echo or a poll) with how long that has waited, a setpoint since the value its
//      drone flies was computed (CrazyflieLink::claim); the oldest claim wins, among equal
//      ones the link served longest ago. A broadcast due competes with its due time and
//      wins ties (two equal packets per transfer where the firmware allows). Keep-alive
//      polls and echoes only take air no other work wants (see link.hpp);
//   3. a link that stopped acking (unresponsive_after unacked exchanges in a row) is
//      probed at most every probe_interval and all such links together get at most
//      probe_share of the air time, so a dead drone cannot starve the others; it is still
//      probed, and is served normally again from its first ack;
//   4. nothing due: the worker waits (a condition variable with a timeout) until the next
//      timer or new work. No busy waiting.
//
// Settings are changed only when needed: the driver caches them, and links are kept in
// round-robin order grouped by data rate and channel so that a round retunes as little as
// possible (on a Crazyradio 2.0 with inline mode nothing is retuned at all).
//
// Dongle faults (any UsbError but a rejected argument, or 20 unanswered exchanges in a row:
// a hung dongle): the driver is dropped, every link goes LOST with the reason, and the
// dongle is opened again through the UsbBackend, matched by serial, with back-off (100 ms
// doubling to 2 s); init() re-applies all settings. Other dongles are untouched. Nothing
// throws after construction.
//
// Two ways to run it:
//   - start()/stop(): a worker thread, for real time (SteadyClock);
//   - step()/run_until(): the caller's thread, for a SimulatedClock: time moves only through
//     the mock's timing model and idle waits, so tests and benchmarks are deterministic.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "crtp/capture.hpp"
#include "crtp/crazyradio.hpp"
#include "crtp/link.hpp"
#include "crtp/link_health.hpp"
#include "crtp/usb_device.hpp"

namespace flockd::crtp {

enum class DongleState {
  closed,      // not opened yet
  running,     // open and initialised
  recovering,  // failed or absent: opening again with back-off
};
std::string_view to_string(DongleState s);

struct DongleEvent {
  Nanos t{0};
  std::string serial;
  DongleState from = DongleState::closed;
  DongleState to = DongleState::closed;
  std::string reason;  // "opened: crazyradio2 5.4, inline", "usb error: no_device", ...
};

struct RadioSchedulerConfig {
  std::string serial;          // the dongle's USB serial; empty: the first Crazyradio listed
  int radio_index = 0;         // "radio" in captures
  int unresponsive_after = 3;  // unacked exchanges in a row before a link is rationed
  Nanos probe_interval = std::chrono::milliseconds(20);  // per rationed link
  double probe_share = 0.05;                             // of air time, all rationed links
  Nanos probe_burst = std::chrono::milliseconds(10);     // air time a quiet budget saves up
  Nanos reopen_initial = std::chrono::milliseconds(100);
  Nanos reopen_max = std::chrono::seconds(2);
  std::uint64_t hang_after_in_timeouts = 20;  // unanswered exchanges in a row: a hung dongle
  Nanos broadcast_max_age = std::chrono::milliseconds(100);  // older ones are dropped
  std::size_t broadcast_capacity = 512;
  std::size_t event_capacity = 4096;  // per kind; the oldest dropped beyond
  int arc = 3;                        // radio retransmissions per packet
  int power = 3;                      // 0..3 (0 dBm on the PA's nRF24 scale)
};
// Empty if usable; otherwise what is wrong.
std::string validate(const RadioSchedulerConfig& c);

struct BroadcastOptions {
  int repeats = 1;  // copies on air (commands: Crazyswarm2 sends 15)
  Nanos spacing = std::chrono::milliseconds(1);
  // Where: by default on every (channel, rate) the dongle's links use.
  std::optional<int> channel;
  std::optional<DataRate> rate;
};

// One channel scan asked of a dongle (request_scan) and what came of it.
struct ChannelScanResult {
  std::uint64_t id = 0;
  ChannelScanRequest request;
  std::vector<int> channels;  // where something acked, increasing
  std::string error;          // empty: done; else why not ("usb error: pipe", ...)
  Nanos took{0};
};

struct DongleStats {
  DongleState state = DongleState::closed;
  std::string serial;  // as configured, or learned at the first open
  std::optional<RadioFirmware> firmware;
  bool inline_mode = false;
  std::uint64_t exchanges = 0;  // unicast exchanges
  std::uint64_t acked = 0;
  std::uint64_t probes = 0;  // exchanges given to rationed links
  Nanos probe_airtime{0};    // time those took
  Nanos busy{0};             // time spent in exchanges and broadcasts
  std::uint64_t broadcast_packets = 0;
  std::uint64_t broadcast_transfers = 0;
  std::uint64_t broadcasts_expired = 0;  // older than broadcast_max_age when their turn came
  std::uint64_t broadcasts_dropped = 0;  // queue full
  std::uint64_t broadcasts_failed = 0;   // lost to a dongle fault (emergency ones are kept)
  std::uint64_t rejected = 0;            // packets the driver refused (bad target)
  std::uint64_t usb_errors = 0;
  std::uint64_t faults = 0;
  std::uint64_t open_attempts = 0;
  std::uint64_t opens = 0;
  std::uint64_t control_transfers = 0;  // every driver so far
  std::uint64_t events_dropped = 0;
  std::uint64_t scans = 0;  // channel scans run
  CrazyradioStats driver;   // the current driver, since it was opened
  WindowRates window;       // unicast exchanges over the last second
};

struct StepResult {
  enum class Kind { exchange, broadcast, scan, open, idle };
  Kind kind = Kind::idle;
  Nanos next_due{0};  // idle: when something is due next (Nanos::max(): nothing)
};
std::string_view to_string(StepResult::Kind k);

class RadioScheduler {
 public:
  // Opens nothing yet: the first step (or the worker) opens the dongle. `capture` may be
  // null; it must outlive the scheduler. Throws std::invalid_argument on a bad config.
  RadioScheduler(UsbBackend& backend, Clock& clock, RadioSchedulerConfig config,
                 CaptureWriter* capture = nullptr);
  ~RadioScheduler();  // stops the worker, closes the dongle
  RadioScheduler(const RadioScheduler&) = delete;
  RadioScheduler& operator=(const RadioScheduler&) = delete;

  Clock& clock() const { return clock_; }
  const RadioSchedulerConfig& config() const { return config_; }

  // ---- Links ----
  // Fails on a bad config, a target the dongle cannot reach (once its firmware is known)
  // or a second link to the same channel, rate and address.
  Result<std::shared_ptr<CrazyflieLink>> add_link(LinkConfig config);
  // Its requests fail with RequestError::link_removed.
  void remove_link(LinkId id);
  std::vector<std::shared_ptr<CrazyflieLink>> links() const;

  // ---- Broadcasts (address FFE7E7E7E7, no ack, no safelink bits) ----
  void broadcast(const CrtpPacket& packet, const BroadcastOptions& options = {});
  // Served before anything else, never expired, and sent again after a dongle fault.
  void emergency_broadcast(const CrtpPacket& packet, const BroadcastOptions& options = {});

  // ---- Channel scans (docs/radio.md "Scan") ----
  // Queued; served one at a time after the emergency lane. A scan holds the dongle for its
  // whole sweep (about 1 ms per channel and try), so links wait that long; after it, the
  // links' work has the dongle for as long again, and every link one exchange, before the
  // next one (at most half of the air goes to scans while links want it; all of it when
  // they do not). A dongle that
  // is not running fails the scans it holds (they are not kept for a reopen: a scan
  // answers "now").
  std::uint64_t request_scan(const ChannelScanRequest& request);
  std::vector<ChannelScanResult> take_scan_results();

  // ---- Running ----
  // One action: open the dongle, one broadcast transfer or one link exchange; or nothing.
  // Not while the worker runs.
  StepResult step();
  // Steps until the clock reaches t, sleeping on the clock while idle. Does nothing while
  // the worker runs.
  void run_until(Nanos t);
  void run_for(Nanos d) { run_until(clock_.now() + d); }
  void start();
  void stop();
  bool started() const { return worker_.joinable(); }
  // Tries to open the dongle at the next step instead of waiting out the back-off (e.g.
  // the owner saw a hotplug arrival).
  void reconnect_now();

  // ---- Observation ----
  DongleState state() const;
  std::optional<RadioFirmware> firmware() const;
  DongleStats stats() const;
  std::vector<LinkEvent> take_link_events();
  std::vector<DongleEvent> take_dongle_events();

 private:
  struct Broadcast {
    CrtpPacket packet;
    RadioTarget target;
    Nanos due{0};
    Nanos created{0};
  };
  // What the wake-up of an idle worker needs; shared with the links so that a link that
  // outlives its scheduler never calls into a dead one.
  struct WakeSignal {
    std::mutex mutex;
    std::condition_variable cv;
    bool pending = false;
    void notify();
  };

  StepResult open_dongle();
  StepResult send_broadcast(Nanos now);
  StepResult exchange(const std::shared_ptr<CrazyflieLink>& link, bool rationed, Nanos now);
  StepResult run_scan(ChannelScanResult job);
  // Under the lock.
  bool emergency_due_locked(Nanos now) const;
  bool broadcast_due_locked(Nanos now);
  // The link to serve, or null: none wants a slot, or the broadcast due since
  // `broadcast_since` goes first.
  std::shared_ptr<CrazyflieLink> pick_link_locked(Nanos now, bool& rationed,
                                                  std::optional<Nanos> broadcast_since);
  bool rationed_locked(CrazyflieLink& link) const;
  Nanos probe_allowed_at_locked(CrazyflieLink& link, Nanos now) const;
  void refill_probe_budget_locked(Nanos now);
  Nanos next_due_locked(Nanos now);
  void fault_locked(Nanos now, const std::string& reason, std::vector<LinkEvent>& events);
  void set_state_locked(Nanos now, DongleState to, std::string reason);
  void push_link_events_locked(std::vector<LinkEvent>& events);
  void enqueue_locked(std::deque<Broadcast>& queue, const CrtpPacket& packet,
                      const BroadcastOptions& options, Nanos now);
  void capture(const CaptureRecord& r);
  void worker_loop();

  UsbBackend& backend_;
  Clock& clock_;
  const RadioSchedulerConfig config_;
  CaptureWriter* const capture_;
  std::shared_ptr<WakeSignal> wake_;

  // The driver belongs to whoever steps (one thread at a time).
  std::unique_ptr<Crazyradio> radio_;
  std::atomic<bool> stepping_{false};

  mutable std::mutex mutex_;                           // everything below
  std::vector<std::shared_ptr<CrazyflieLink>> links_;  // round-robin order
  std::size_t cursor_ = 0;
  LinkId next_link_id_ = 1;
  std::deque<Broadcast> emergency_;
  std::deque<Broadcast> broadcasts_;
  DongleState state_ = DongleState::closed;
  std::string serial_;  // as configured, or learned at the first open
  Nanos reopen_at_{0};
  Nanos reopen_delay_;
  std::optional<RadioFirmware> firmware_;
  double probe_budget_ns_;  // air time rationed links may still use
  Nanos probe_refilled_{0};
  std::vector<LinkEvent> link_events_;
  std::vector<DongleEvent> dongle_events_;
  std::deque<ChannelScanResult> scans_pending_;
  std::vector<ChannelScanResult> scans_done_;
  std::uint64_t next_scan_id_ = 1;
  Nanos scan_not_before_{0};              // after a sweep, as long again for the links' work
  std::size_t exchanges_since_scan_ = 0;  // and a round of the links
  DongleStats stats_;
  std::uint64_t control_transfers_closed_ = 0;  // of drivers already dropped
  ExchangeWindow window_;

  std::atomic<bool> stop_{false};
  std::thread worker_;
};

// Several schedulers on simulated time, until it reaches t:
//   - each on its own LaneClock of one SimulatedClock (the station's simulated runs): the
//     dongles work side by side, as on separate USB ports in real time; the lane furthest
//     behind steps next, with the shared clock moved to it, so the air's events stay in
//     time order;
//   - all on the one SimulatedClock: they take turns, each getting a share of the time
//     rather than all of it (the model before lanes; kept for tests of one dongle's time).
void run_until(std::span<RadioScheduler* const> schedulers, Nanos t);

}  // namespace flockd::crtp
