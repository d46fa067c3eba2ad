#pragma once
// One Crazyflie's radio link (docs/radio.md): the protocol side of every exchange with one
// drone, driven by the RadioScheduler of its dongle.
//
//   - safelink: FF 05 01 until the echo matches (10 acked tries, then without safelink);
//     sequence bits on every packet (crazyflie-protocol.md 4.2): the uplink bit toggles
//     when a packet is acked, an unacked packet goes again with the same bits, downlink
//     data is taken only when its bit is the expected one. The handshake is redone after a
//     dongle fault and when acks come back after LOST (the drone may have rebooted).
//   - a setpoint mailbox: the latest setpoint wins; one older than setpoint_max_age is
//     dropped, never sent.
//   - reliable requests: a request knows the reply it expects (port, channel, leading
//     bytes); it is sent again after `timeout` without that reply and fails after
//     `attempts` tries (or attempts x timeout after it was made, whatever happened).
//     Commands that expect no reply complete when acked.
//   - downlink dispatch: replies go to their request, echo replies to the latency
//     statistics, everything else (console, log data, ...) to a bounded queue.
//   - polling with the null packet 0xFF when there is nothing to send: every poll_period
//     (not while setpoints stream: their acks do it), and at once while a reply is awaited
//     or the last ack carried data. A keep-alive poll takes only free air, until
//     keepalive_max_gap has passed since the last exchange: then it competes as work.
//   - echo latency: 15:0 with a timestamp every echo_period, in air nothing else wants
//     (an echo never displaces a setpoint or a request, and waits at most
//     echo_background_for before it competes like other work).
//   - setpoints are a latest-value stream, not commands: an unacked setpoint goes again at
//     once with the same bits, but if a fresher one is already waiting, that one goes with
//     the uplink bit toggled, on the guess that the drone heard the unacked one (with loss
//     on both directions alike, a drone that got no ack through mostly heard one of the
//     attempts: 88 % at 30 % loss and 3 retries); requests and commands keep the same
//     bits, so each is taken exactly once.
//   - a claim for the scheduler: how long the most urgent work has waited (for a
//     setpoint, since the drone's current one was computed), so the drone flying the
//     oldest setpoint is served first.
//   - health by time since the last ack, and statistics (link_health.hpp).
//
// Thread-safe: the owner posts setpoints and requests and drains results from its thread
// while the scheduler's worker runs the exchanges; each call takes the link's own lock
// briefly and never blocks on the radio.

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "crtp/crazyradio.hpp"
#include "crtp/link_health.hpp"
#include "crtp/packet.hpp"
#include "crtp/uri.hpp"

namespace flockd::crtp {

class RadioScheduler;

enum class SafelinkState {
  off,          // not asked for (URI safelink=0)
  pending,      // handshake not done yet
  active,       // the drone echoed FF 05 01: sequence bits in use
  unsupported,  // acked but never echoed: running without safelink
};
std::string_view to_string(SafelinkState s);

struct RequestOptions {
  Nanos timeout = std::chrono::milliseconds(200);  // cflib's resend time without safelink
  int attempts = 5;
  bool operator==(const RequestOptions&) const = default;
};

struct LinkConfig {
  std::string name = "cf";  // for events, logs and captures
  RadioTarget target;       // channel, data rate, address
  bool safelink = true;
  bool autoping = true;  // poll with null packets when idle; without it, only for replies
  Nanos poll_period = std::chrono::milliseconds(10);  // 0: poll in every free slot
  // A keep-alive poll waits for air nothing else wants, but no longer than this after the
  // link's last exchange: then it competes as work. A busy dongle (other links' requests
  // and downlink, broadcasts) would otherwise leave an idle link untried until its health
  // called it lost, a silence of the scheduler's making (at least poll_period; 0: always
  // background).
  Nanos keepalive_max_gap = std::chrono::milliseconds(40);
  Nanos setpoint_max_age = std::chrono::milliseconds(100);
  Nanos echo_period = std::chrono::milliseconds(100);  // 0: no latency probes
  // While setpoints stream (one posted within setpoint_max_age): echoes this far apart
  // at most, in air no other work wants, or this late at most (then they compete).
  Nanos echo_period_streaming = std::chrono::seconds(1);
  Nanos echo_background_for = std::chrono::seconds(1);
  HealthThresholds health;
  int safelink_attempts = 10;  // acked FF 05 01 without the echo before giving up
  // While requests or echoes wait, at most this many setpoints in a row, so a saturated
  // setpoint stream cannot starve them.
  int max_consecutive_setpoints = 3;
  // After an unacked setpoint, send the next one as new (uplink bit toggled) rather than
  // as a repeat the drone drops if it heard the first (see above).
  bool setpoint_guess_heard = true;
  std::size_t max_requests_in_flight = 4;
  std::size_t downlink_capacity = 256;  // oldest dropped beyond (counted)
  RequestOptions request;               // default for request() / command()
  bool operator==(const LinkConfig&) const = default;
};

// channel, rate, address, safelink and autoping from the URI; everything else default.
LinkConfig link_config_from_uri(const RadioUri& uri, std::string name);
// Empty if the config is usable; otherwise what is wrong.
std::string validate(const LinkConfig& c);

// The reply a request waits for: same port and channel, payload starting with `prefix`.
struct ExpectedReply {
  Port port = Port::console;
  std::uint8_t channel = 0;
  SmallBytes<8> prefix;

  // A reply on port:channel whose payload starts with `prefix` (at most 8 bytes used).
  static ExpectedReply on(Port port, std::uint8_t channel,
                          std::span<const std::uint8_t> prefix = {});
  // A reply on the request's own port and channel that repeats its first n payload bytes
  // (param read: 2, TOC item: 3, log control: 2, high-level command: 2 or 3).
  static ExpectedReply echoing(const CrtpPacket& request, std::size_t n);
  bool matches(const CrtpPacket& p) const;
  bool operator==(const ExpectedReply&) const = default;
};

enum class RequestError {
  timed_out,     // no reply (or, for a command, no ack) after every attempt
  link_removed,  // the link was removed from its scheduler first
};
std::string_view to_string(RequestError e);

using RequestId = std::uint64_t;

struct RequestResult {
  RequestId id = 0;
  int attempts = 0;  // transmissions that started a wait for the reply
  Nanos finished{0};
  // The reply; nullopt for a command (no reply expected): acked means delivered.
  Result<std::optional<CrtpPacket>, RequestError> outcome = std::optional<CrtpPacket>{};
};

// Why a request came back without its reply, for error messages: "no reply in 1.200 s (6
// transmissions)", "the link was removed". `sent`: when the owner made the request.
std::string why_no_reply(Nanos sent, const RequestResult& r);

struct DownlinkPacket {
  Nanos t{0};  // end of the exchange that brought it
  CrtpPacket packet;
};

// What one slot carried.
enum class ExchangeKind { safelink_probe, setpoint, pose, request, echo, poll };
std::string_view to_string(ExchangeKind k);

// What a link asks of its scheduler for the next slot.
struct SlotClaim {
  bool wants = false;
  // How old the most urgent work is: for a setpoint, when the one the drone flies now (its
  // last acked) was computed; for other work, since when it is due. Earlier goes first.
  Nanos since{0};
  // Only polls or echoes that can wait for air nothing else wants.
  bool background = false;
  // Among equal `since`: when the link last had an exchange (earlier goes first).
  Nanos last_served = Nanos::min();
};

struct LinkCounters {
  std::uint64_t sent = 0;  // exchanges (unicast packets put on air)
  std::uint64_t acked = 0;
  std::uint64_t retries = 0;  // radio retransmissions, from the status byte
  std::uint64_t nulls_sent = 0;
  std::uint64_t safelink_probes = 0;
  std::uint64_t downlink = 0;          // accepted downlink packets with data
  std::uint64_t null_acks = 0;         // accepted empty acks
  std::uint64_t duplicates = 0;        // downlink repeats discarded (safelink bit)
  std::uint64_t malformed = 0;         // ack payloads that were not CRTP
  std::uint64_t downlink_dropped = 0;  // downlink queue full: oldest dropped
  std::uint64_t setpoints_sent = 0;    // transmissions, retransmissions included
  std::uint64_t setpoints_acked = 0;
  std::uint64_t setpoints_superseded = 0;  // replaced in the mailbox before going out
  std::uint64_t setpoints_stale = 0;       // too old: dropped, never sent
  std::uint64_t setpoint_guesses = 0;      // sent as new after an unacked setpoint
  std::uint64_t poses_sent = 0;            // unicast poses, retransmissions included
  std::uint64_t poses_acked = 0;
  std::uint64_t poses_superseded = 0;  // replaced in the mailbox before going out
  std::uint64_t poses_stale = 0;       // older than their max age: dropped, never sent
  std::uint64_t requests_sent = 0;     // transmissions, retransmissions included
  std::uint64_t request_retries = 0;   // attempts after the first
  std::uint64_t requests_completed = 0;
  std::uint64_t requests_failed = 0;
  std::uint64_t echoes_sent = 0;
  std::uint64_t echoes_received = 0;
  std::uint64_t dongle_faults = 0;  // times the dongle failed under this link
  bool operator==(const LinkCounters&) const = default;
};

struct LinkStats {
  LinkCounters counters;
  WindowRates window;  // over the last second
  LatencySummary latency;
  LinkHealth health = LinkHealth::ok;
  Nanos since_last_ack{0};
  SafelinkState safelink = SafelinkState::off;
  int consecutive_failures = 0;  // unacked exchanges in a row
};

class CrazyflieLink {
 public:
  // Normally made by RadioScheduler::add_link. `wake` is called (outside the lock) when
  // new work arrives, so an idle worker can start at once.
  CrazyflieLink(LinkId id, LinkConfig config, Clock& clock, std::function<void()> wake = {});
  CrazyflieLink(const CrazyflieLink&) = delete;
  CrazyflieLink& operator=(const CrazyflieLink&) = delete;

  LinkId id() const { return id_; }
  const LinkConfig& config() const { return config_; }
  const std::string& name() const { return config_.name; }

  // ---- Setpoint mailbox ----
  // Replaces any setpoint not yet sent; `created` is when its value was computed.
  void post_setpoint(const CrtpPacket& setpoint);
  void post_setpoint(const CrtpPacket& setpoint, Nanos created);
  void clear_setpoint();

  // ---- Pose mailbox (unicast external positioning) ----
  // The drone's latest measured pose (a localization packet), latest wins like the
  // setpoint; `created` is its exposure, and it is dropped unsent once older than
  // `max_age` (a stale pose is worse than none). Pose and setpoint share the stream's
  // slots, the older first; together they count against max_consecutive_setpoints.
  void post_pose(const CrtpPacket& pose, Nanos created, Nanos max_age);

  // ---- Reliable requests ----
  RequestId request(const CrtpPacket& packet, const ExpectedReply& reply);
  RequestId request(const CrtpPacket& packet, const ExpectedReply& reply,
                    const RequestOptions& options);
  // No reply expected: complete when acked (exactly once with safelink).
  RequestId command(const CrtpPacket& packet);
  RequestId command(const CrtpPacket& packet, const RequestOptions& options);
  std::vector<RequestResult> take_results();
  std::size_t requests_pending() const;

  // ---- Downlink ----
  std::vector<DownlinkPacket> take_downlink();

  // ---- State ----
  LinkStats stats() const;
  LinkHealth health() const;
  SafelinkState safelink() const;

 private:
  friend class RadioScheduler;

  struct Setpoint {
    CrtpPacket packet;
    Nanos created{0};
  };
  struct Request {
    RequestId id = 0;
    CrtpPacket packet;
    std::optional<ExpectedReply> expect;
    RequestOptions options;
    Nanos created{0};
    int attempts = 0;
    bool sent = false;       // in flight: at least one transmission
    bool needs_send = true;  // a (new) attempt is due
    Nanos attempt_started{0};
  };
  // One slot's packet, before its sequence bits are set.
  struct Outgoing {
    ExchangeKind kind = ExchangeKind::poll;
    WireBytes bytes;
    RequestId request = 0;
    Nanos setpoint_created{0};  // a setpoint's or a pose's
  };

  // ---- Scheduler side (the worker; each takes the lock) ----
  bool wants_slot(Nanos now);
  SlotClaim claim(Nanos now);
  // When wants_slot() will next say yes (`now` if it does now), by the link's own timers.
  Nanos next_slot(Nanos now);
  // When tick() next has something to do: a health threshold, a request timeout.
  Nanos next_tick() const;
  // The bytes for this slot, sequence bits set; remembered until acked.
  Outgoing next_packet(Nanos now);
  WireBytes stamped(const Outgoing& out) const;
  void on_exchange(const Outgoing& out, const RadioAck& ack, Nanos start, Nanos end,
                   std::vector<LinkEvent>& events);
  void tick(Nanos now, std::vector<LinkEvent>& events);
  void on_dongle_fault(std::string reason, Nanos now, std::vector<LinkEvent>& events);
  // LOST until an ack, with this reason (a target the dongle refuses).
  void force_lost(std::string reason, Nanos now, std::vector<LinkEvent>& events);
  void fail_all(RequestError error, Nanos now);
  int consecutive_failures() const;
  std::optional<Nanos> last_attempt() const;

  // ---- Under the lock ----
  bool wants_slot_locked(Nanos now);
  SlotClaim claim_locked(Nanos now);
  bool streaming_locked(Nanos now) const;
  // The streamed work the next slot carries: the pose when it is older than the setpoint.
  bool pose_first_locked() const;
  void drop_stale_locked(Nanos now);
  bool request_ready_locked() const;
  bool echo_due_locked(Nanos now) const;
  bool echo_overdue_locked(Nanos now) const;
  bool other_waiting_locked(Nanos now) const;
  bool poll_due_locked(Nanos now) const;
  // When the next keep-alive poll is due (nullopt: never, autoping off).
  std::optional<Nanos> keepalive_due_locked(Nanos now) const;
  // keepalive_max_gap has passed since the last exchange: background work competes.
  bool keepalive_overdue_locked(Nanos now) const;
  bool awaiting_reply_locked() const;
  RequestId enqueue_locked(const CrtpPacket& packet, std::optional<ExpectedReply> expect,
                           const RequestOptions& options);
  void dispatch_locked(const CrtpPacket& p, Nanos t);
  void finish_locked(std::deque<Request>::iterator it, Nanos t,
                     Result<std::optional<CrtpPacket>, RequestError> outcome);
  void emit_locked(std::optional<HealthChange> change, Nanos t, std::vector<LinkEvent>& events);
  void restart_safelink_locked();
  void notify();

  const LinkId id_;
  const LinkConfig config_;
  Clock& clock_;
  std::function<void()> wake_;

  mutable std::mutex mutex_;
  SafelinkState safelink_;
  int probe_acks_ = 0;  // acked probes whose echo did not match
  int up_ = 0;
  int down_ = 0;
  std::optional<Setpoint> setpoint_;
  std::optional<Setpoint> pose_;
  Nanos pose_max_age_{0};
  int consecutive_setpoints_ = 0;  // setpoints and poses in a row
  std::deque<Request> requests_;
  RequestId next_request_ = 1;
  std::vector<RequestResult> results_;
  Nanos next_echo_;
  std::optional<Nanos> echo_in_flight_;  // sent at
  std::optional<Outgoing> pending_;      // sent, not acked: goes again first
  std::deque<DownlinkPacket> downlink_;
  bool more_downlink_ = false;                 // the last ack carried data: poll again at once
  std::optional<Nanos> last_setpoint_posted_;  // streaming: setpoints drain the downlink
  std::optional<Nanos> flying_created_;  // the last acked setpoint's value: what the drone flies
  std::optional<Nanos> last_attempt_;
  int consecutive_failures_ = 0;
  HealthTracker health_;
  LinkCounters counters_;
  ExchangeWindow window_;
  LatencyWindow latency_;
};

}  // namespace flockd::crtp
