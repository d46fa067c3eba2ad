#include "crtp/link.hpp"

#include <algorithm>
#include <array>
#include <cstdio>

#include "crtp/platform_codec.hpp"

namespace flockd::crtp {

namespace {

constexpr Nanos kNever = Nanos::max();
// An echo whose reply has not come by then is given up (a new one may go).
constexpr Nanos kEchoGiveUp = std::chrono::seconds(1);
// Echo payload: a tag, so that other echoes are not taken for ours, and the send time.
constexpr std::array<std::uint8_t, 2> kEchoTag{'f', 'l'};
constexpr std::size_t kEchoPayload = kEchoTag.size() + 8;
constexpr std::uint64_t kMaxAddress = 0xFFFFFFFFFF;

WireBytes wire_of(const CrtpPacket& p) {
  return p.to_wire();
}

CrtpPacket echo_packet(Nanos sent) {
  std::array<std::uint8_t, kEchoPayload> payload{};
  std::copy(kEchoTag.begin(), kEchoTag.end(), payload.begin());
  const auto ns = static_cast<std::uint64_t>(sent.count());
  for (std::size_t i = 0; i < 8; ++i) {
    payload[kEchoTag.size() + i] = static_cast<std::uint8_t>(ns >> (8 * i));
  }
  return CrtpPacket::make(Port::link, kLinkEchoChannel, payload).value();
}

// The send time of one of our echoes, or nullopt.
std::optional<Nanos> echo_time(const CrtpPacket& p) {
  if (p.port() != Port::link || p.channel() != kLinkEchoChannel) return std::nullopt;
  const auto b = p.payload();
  if (b.size() != kEchoPayload || !std::equal(kEchoTag.begin(), kEchoTag.end(), b.begin())) {
    return std::nullopt;
  }
  std::uint64_t ns = 0;
  for (std::size_t i = 0; i < 8; ++i) ns |= std::uint64_t{b[kEchoTag.size() + i]} << (8 * i);
  return Nanos(static_cast<std::int64_t>(ns));
}

}  // namespace

std::string_view to_string(SafelinkState s) {
  switch (s) {
    case SafelinkState::off:
      return "off";
    case SafelinkState::pending:
      return "pending";
    case SafelinkState::active:
      return "active";
    case SafelinkState::unsupported:
      return "unsupported";
  }
  return "?";
}

std::string_view to_string(RequestError e) {
  switch (e) {
    case RequestError::timed_out:
      return "timed_out";
    case RequestError::link_removed:
      return "link_removed";
  }
  return "?";
}

std::string why_no_reply(Nanos sent, const RequestResult& r) {
  if (r.outcome) return "no reply packet";
  if (r.outcome.error() == RequestError::link_removed) return "the link was removed";
  char seconds[32];
  std::snprintf(seconds, sizeof seconds, "%.3f s", to_seconds(r.finished - sent));
  return "no reply in " + std::string(seconds) + " (" + std::to_string(r.attempts) +
         " transmissions)";
}

std::string_view to_string(ExchangeKind k) {
  switch (k) {
    case ExchangeKind::safelink_probe:
      return "safelink_probe";
    case ExchangeKind::setpoint:
      return "setpoint";
    case ExchangeKind::pose:
      return "pose";
    case ExchangeKind::request:
      return "request";
    case ExchangeKind::echo:
      return "echo";
    case ExchangeKind::poll:
      return "poll";
  }
  return "?";
}

LinkConfig link_config_from_uri(const RadioUri& uri, std::string name) {
  LinkConfig c;
  c.name = std::move(name);
  c.target.channel = uri.channel;
  c.target.rate = uri.rate;
  c.target.address = uri.address;
  c.safelink = uri.safelink;
  c.autoping = uri.autoping;
  return c;
}

std::string validate(const LinkConfig& c) {
  if (c.name.empty()) return "link name is empty";
  if (c.target.channel < 0 || c.target.channel > kMaxRadioChannel) {
    return "channel " + std::to_string(c.target.channel) + " is outside 0.." +
           std::to_string(kMaxRadioChannel);
  }
  if (c.target.address > kMaxAddress) return "address is longer than 40 bits";
  if (c.target.address == kBroadcastAddress) return "the broadcast address is not a link";
  if (c.poll_period < Nanos(0)) return "poll_period is negative";
  if (c.keepalive_max_gap < Nanos(0) ||
      (c.keepalive_max_gap > Nanos(0) && c.keepalive_max_gap < c.poll_period)) {
    return "keepalive_max_gap must be 0 or at least poll_period";
  }
  if (c.setpoint_max_age <= Nanos(0)) return "setpoint_max_age must be positive";
  if (c.echo_period < Nanos(0) || c.echo_period_streaming < Nanos(0) ||
      c.echo_background_for < Nanos(0)) {
    return "echo periods must not be negative";
  }
  if (c.health.degraded <= Nanos(0) || c.health.lost <= c.health.degraded) {
    return "health thresholds must satisfy 0 < degraded < lost";
  }
  if (c.safelink_attempts < 1) return "safelink_attempts must be at least 1";
  if (c.max_consecutive_setpoints < 1) return "max_consecutive_setpoints must be at least 1";
  if (c.max_requests_in_flight < 1) return "max_requests_in_flight must be at least 1";
  if (c.downlink_capacity < 1) return "downlink_capacity must be at least 1";
  if (c.request.timeout <= Nanos(0) || c.request.attempts < 1) {
    return "request timeout must be positive and attempts at least 1";
  }
  return {};
}

ExpectedReply ExpectedReply::on(Port port, std::uint8_t channel,
                                std::span<const std::uint8_t> prefix) {
  ExpectedReply e;
  e.port = port;
  e.channel = channel;
  e.prefix = *SmallBytes<8>::from(prefix.first(std::min<std::size_t>(prefix.size(), 8)));
  return e;
}

ExpectedReply ExpectedReply::echoing(const CrtpPacket& request, std::size_t n) {
  const auto payload = request.payload();
  return on(request.port(), request.channel(), payload.first(std::min(n, payload.size())));
}

bool ExpectedReply::matches(const CrtpPacket& p) const {
  if (p.port() != port || p.channel() != channel) return false;
  const auto b = p.payload();
  const auto want = prefix.span();
  return b.size() >= want.size() && std::equal(want.begin(), want.end(), b.begin());
}

CrazyflieLink::CrazyflieLink(LinkId id, LinkConfig config, Clock& clock, std::function<void()> wake)
    : id_(id),
      config_(std::move(config)),
      clock_(clock),
      wake_(std::move(wake)),
      safelink_(config_.safelink ? SafelinkState::pending : SafelinkState::off),
      next_echo_(clock.now()),
      health_(config_.health, clock.now()),
      window_(clock.now()) {}

void CrazyflieLink::notify() {
  if (wake_) wake_();
}

// ---- Owner side ----

void CrazyflieLink::post_setpoint(const CrtpPacket& setpoint) {
  post_setpoint(setpoint, clock_.now());
}

void CrazyflieLink::post_setpoint(const CrtpPacket& setpoint, Nanos created) {
  {
    std::lock_guard lock(mutex_);
    if (setpoint_) ++counters_.setpoints_superseded;
    setpoint_ = Setpoint{setpoint, created};
    last_setpoint_posted_ = clock_.now();
  }
  notify();
}

void CrazyflieLink::clear_setpoint() {
  std::lock_guard lock(mutex_);
  setpoint_.reset();
}

void CrazyflieLink::post_pose(const CrtpPacket& pose, Nanos created, Nanos max_age) {
  {
    std::lock_guard lock(mutex_);
    if (pose_) ++counters_.poses_superseded;
    pose_ = Setpoint{pose, created};
    pose_max_age_ = max_age;
  }
  notify();
}

bool CrazyflieLink::pose_first_locked() const {
  return pose_ && (!setpoint_ || pose_->created <= setpoint_->created);
}

RequestId CrazyflieLink::request(const CrtpPacket& packet, const ExpectedReply& reply) {
  return request(packet, reply, config_.request);
}

RequestId CrazyflieLink::request(const CrtpPacket& packet, const ExpectedReply& reply,
                                 const RequestOptions& options) {
  RequestId id;
  {
    std::lock_guard lock(mutex_);
    id = enqueue_locked(packet, reply, options);
  }
  notify();
  return id;
}

RequestId CrazyflieLink::command(const CrtpPacket& packet) {
  return command(packet, config_.request);
}

RequestId CrazyflieLink::command(const CrtpPacket& packet, const RequestOptions& options) {
  RequestId id;
  {
    std::lock_guard lock(mutex_);
    id = enqueue_locked(packet, std::nullopt, options);
  }
  notify();
  return id;
}

RequestId CrazyflieLink::enqueue_locked(const CrtpPacket& packet,
                                        std::optional<ExpectedReply> expect,
                                        const RequestOptions& options) {
  Request r;
  r.id = next_request_++;
  r.packet = packet;
  r.expect = std::move(expect);
  r.options = options;
  r.options.attempts = std::max(1, r.options.attempts);
  r.created = clock_.now();
  requests_.push_back(std::move(r));
  return requests_.back().id;
}

std::vector<RequestResult> CrazyflieLink::take_results() {
  std::lock_guard lock(mutex_);
  std::vector<RequestResult> out;
  out.swap(results_);
  return out;
}

std::size_t CrazyflieLink::requests_pending() const {
  std::lock_guard lock(mutex_);
  return requests_.size();
}

std::vector<DownlinkPacket> CrazyflieLink::take_downlink() {
  std::lock_guard lock(mutex_);
  std::vector<DownlinkPacket> out(downlink_.begin(), downlink_.end());
  downlink_.clear();
  return out;
}

LinkStats CrazyflieLink::stats() const {
  const Nanos now = clock_.now();
  std::lock_guard lock(mutex_);
  LinkStats s;
  s.counters = counters_;
  Nanos covered{0};
  const ExchangeCounts c = window_.sum(now, &covered);
  s.window = window_rates(c, covered);
  s.latency = latency_.summary();
  s.health = health_.health();
  s.since_last_ack = now - health_.last_ack();
  s.safelink = safelink_;
  s.consecutive_failures = consecutive_failures_;
  return s;
}

LinkHealth CrazyflieLink::health() const {
  std::lock_guard lock(mutex_);
  return health_.health();
}

SafelinkState CrazyflieLink::safelink() const {
  std::lock_guard lock(mutex_);
  return safelink_;
}

// ---- Scheduler side ----

int CrazyflieLink::consecutive_failures() const {
  std::lock_guard lock(mutex_);
  return consecutive_failures_;
}

std::optional<Nanos> CrazyflieLink::last_attempt() const {
  std::lock_guard lock(mutex_);
  return last_attempt_;
}

void CrazyflieLink::drop_stale_locked(Nanos now) {
  if (setpoint_ && now - setpoint_->created > config_.setpoint_max_age) {
    ++counters_.setpoints_stale;
    setpoint_.reset();
  }
  if (pose_ && now - pose_->created > pose_max_age_) {
    ++counters_.poses_stale;
    pose_.reset();
  }
}

bool CrazyflieLink::request_ready_locked() const {
  std::size_t in_flight = 0;
  for (const Request& r : requests_) {
    if (r.sent) ++in_flight;
  }
  for (const Request& r : requests_) {
    if (!r.needs_send) continue;
    if (r.sent || in_flight < config_.max_requests_in_flight) return true;
  }
  return false;
}

bool CrazyflieLink::echo_due_locked(Nanos now) const {
  return config_.echo_period > Nanos(0) && !echo_in_flight_ && now >= next_echo_;
}

bool CrazyflieLink::echo_overdue_locked(Nanos now) const {
  return echo_due_locked(now) && now - next_echo_ >= config_.echo_background_for;
}

bool CrazyflieLink::other_waiting_locked(Nanos now) const {
  // An echo is background work until overdue; then it takes a slot from a setpoint stream
  // like a request does.
  return request_ready_locked() || echo_overdue_locked(now);
}

bool CrazyflieLink::awaiting_reply_locked() const {
  if (echo_in_flight_) return true;
  return std::any_of(requests_.begin(), requests_.end(),
                     [](const Request& r) { return r.sent && r.expect; });
}

bool CrazyflieLink::poll_due_locked(Nanos now) const {
  if (awaiting_reply_locked()) return true;
  // More downlink may be queued: drain it at once, unless setpoints are streaming, whose
  // next exchange (within a poll period) brings it anyway; the null packet would most
  // often come back empty (telemetry acks every 20 ms would double the exchanges).
  if (more_downlink_ &&
      !(last_setpoint_posted_ && now - *last_setpoint_posted_ < config_.poll_period)) {
    return true;
  }
  const auto keepalive = keepalive_due_locked(now);
  return keepalive && now >= *keepalive;
}

std::optional<Nanos> CrazyflieLink::keepalive_due_locked(Nanos now) const {
  if (!config_.autoping) return std::nullopt;
  Nanos due = last_attempt_ && config_.poll_period > Nanos(0) ? *last_attempt_ + config_.poll_period
                                                              : Nanos::min();
  // While setpoints stream, their acks are the keep-alive and bring the downlink: the next
  // poll is due when they stop.
  if (streaming_locked(now)) due = std::max(due, *last_setpoint_posted_ + config_.setpoint_max_age);
  return due;
}

bool CrazyflieLink::keepalive_overdue_locked(Nanos now) const {
  return config_.keepalive_max_gap > Nanos(0) && last_attempt_ &&
         now >= *last_attempt_ + config_.keepalive_max_gap;
}

bool CrazyflieLink::wants_slot_locked(Nanos now) {
  drop_stale_locked(now);
  if (safelink_ == SafelinkState::pending || pending_ || setpoint_ || pose_) return true;
  if (request_ready_locked() || echo_due_locked(now)) return true;
  return poll_due_locked(now);
}

bool CrazyflieLink::wants_slot(Nanos now) {
  std::lock_guard lock(mutex_);
  return wants_slot_locked(now);
}

bool CrazyflieLink::streaming_locked(Nanos now) const {
  return last_setpoint_posted_ && now - *last_setpoint_posted_ < config_.setpoint_max_age;
}

SlotClaim CrazyflieLink::claim(Nanos now) {
  std::lock_guard lock(mutex_);
  return claim_locked(now);
}

SlotClaim CrazyflieLink::claim_locked(Nanos now) {
  drop_stale_locked(now);
  // What next_packet() would send, and how long it has waited: the claim must be for the
  // work the slot will carry, or a link would win slots with work it does not do.
  SlotClaim c;
  c.wants = true;
  const Nanos last = last_attempt_.value_or(Nanos::min());  // never sent: waited forever
  c.last_served = last;
  // A drone that has flown none of ours yet is the most urgent.
  const Nanos setpoint_since = flying_created_.value_or(Nanos::min());
  if (safelink_ == SafelinkState::pending) {
    c.since = last;
  } else if (pending_) {
    // Unacked: goes again (a setpoint, or its fresher replacement) at once.
    c.since = pending_->kind == ExchangeKind::setpoint ? setpoint_since
              : pending_->kind == ExchangeKind::pose   ? pending_->setpoint_created
                                                       : last;
  } else if ((setpoint_ || pose_) && (consecutive_setpoints_ < config_.max_consecutive_setpoints ||
                                      !other_waiting_locked(now))) {
    c.since = pose_first_locked() ? pose_->created : setpoint_since;
  } else if (request_ready_locked()) {
    c.since = Nanos::max();
    for (const Request& r : requests_) {
      if (r.needs_send)
        c.since = std::min(c.since, r.sent ? r.attempt_started + r.options.timeout : r.created);
    }
  } else if (echo_due_locked(now)) {
    // An echo is acked like a poll: it keeps the link alive as well.
    c.since = next_echo_;
    c.background = !echo_overdue_locked(now) && !keepalive_overdue_locked(now);
    if (!c.background && !echo_overdue_locked(now)) c.since = last + config_.poll_period;
  } else if (setpoint_ || pose_) {
    c.since = pose_first_locked() ? pose_->created : setpoint_since;
  } else if (poll_due_locked(now)) {
    // Fetching a reply or more downlink is work; a keep-alive poll is not.
    if (awaiting_reply_locked() || more_downlink_ || !last_attempt_) {
      c.since = last;
    } else {
      c.since = last + config_.poll_period;
      c.background = !keepalive_overdue_locked(now);
    }
  } else {
    c.wants = false;
  }
  // Whatever goes first holds the setpoint back: the link is as urgent as its setpoint.
  if (setpoint_ && c.wants && !c.background) c.since = std::min(c.since, setpoint_since);
  if (pose_ && c.wants && !c.background) c.since = std::min(c.since, pose_->created);
  return c;
}

Nanos CrazyflieLink::next_slot(Nanos now) {
  std::lock_guard lock(mutex_);
  if (wants_slot_locked(now)) return now;
  Nanos t = kNever;
  if (const auto keepalive = keepalive_due_locked(now)) t = std::min(t, *keepalive);
  if (config_.echo_period > Nanos(0) && !echo_in_flight_) t = std::min(t, next_echo_);
  return std::max(t, now);
}

Nanos CrazyflieLink::next_tick() const {
  std::lock_guard lock(mutex_);
  Nanos t = kNever;
  if (const auto h = health_.next_change()) t = std::min(t, *h);
  if (echo_in_flight_) t = std::min(t, *echo_in_flight_ + kEchoGiveUp);
  for (const Request& r : requests_) {
    t = std::min(t, r.created + r.options.timeout * r.options.attempts);
    if (r.sent && !r.needs_send) t = std::min(t, r.attempt_started + r.options.timeout);
  }
  return t;
}

CrazyflieLink::Outgoing CrazyflieLink::next_packet(Nanos now) {
  std::lock_guard lock(mutex_);
  drop_stale_locked(now);
  Outgoing out;

  if (safelink_ == SafelinkState::pending) {
    out.kind = ExchangeKind::safelink_probe;
    out.bytes = safelink_probe_wire(true);
    ++counters_.safelink_probes;
    pending_.reset();  // the handshake resets both sides' sequence bits
    return out;
  }

  auto find_request = [&](RequestId id) {
    return std::find_if(requests_.begin(), requests_.end(),
                        [id](const Request& r) { return r.id == id; });
  };
  auto start_attempt = [&](Request& r) {
    ++r.attempts;
    if (r.attempts > 1) ++counters_.request_retries;
    r.sent = true;
    r.needs_send = false;
    r.attempt_started = now;
  };
  auto take_setpoint = [&](Outgoing& o) {
    o.kind = ExchangeKind::setpoint;
    o.bytes = wire_of(setpoint_->packet);
    o.setpoint_created = setpoint_->created;
    setpoint_.reset();
  };
  auto take_pose = [&](Outgoing& o) {
    o.kind = ExchangeKind::pose;
    o.bytes = wire_of(pose_->packet);
    o.setpoint_created = pose_->created;
    pose_.reset();
  };
  auto poll = [&](Outgoing& o) {
    o = Outgoing{};
    o.kind = ExchangeKind::poll;
    o.bytes = null_packet_wire();
  };
  auto take_streamed = [&](Outgoing& o) {
    if (pose_first_locked()) {
      take_pose(o);
    } else {
      take_setpoint(o);
    }
  };

  if (pending_) {
    // Unacked: the same sequence bits must go again. The same bytes, except that a
    // setpoint gives way to a fresher one (or to a null packet once stale); if the drone
    // did get the old one, the new one is dropped as a repeat, which costs one setpoint.
    out = *pending_;
    switch (out.kind) {
      case ExchangeKind::setpoint:
        if (setpoint_ && config_.setpoint_guess_heard && safelink_ == SafelinkState::active) {
          // A fresher value as a new packet: right if the drone heard the unacked one (then
          // a repeat would be dropped), one setpoint lost if it did not; either way the
          // next ack puts both sides' bits in step again.
          up_ ^= 1;
          ++counters_.setpoint_guesses;
          take_setpoint(out);
        } else if (setpoint_) {
          take_setpoint(out);
        } else if (now - out.setpoint_created > config_.setpoint_max_age) {
          ++counters_.setpoints_stale;
          poll(out);
        }
        break;
      case ExchangeKind::pose:
        // A fresher pose in the same bits (dropped as a repeat if the drone heard the
        // first: one pose lost), or a null packet once this one is stale.
        if (pose_) {
          take_pose(out);
        } else if (now - out.setpoint_created > pose_max_age_) {
          ++counters_.poses_stale;
          poll(out);
        }
        break;
      case ExchangeKind::request: {
        auto it = find_request(out.request);
        if (it == requests_.end()) {
          poll(out);  // finished meanwhile (failed): a null packet is harmless as a repeat
        } else if (it->needs_send) {
          start_attempt(*it);  // its timeout passed while it was going unacked
        }
        break;
      }
      case ExchangeKind::echo:
      case ExchangeKind::poll:
      case ExchangeKind::safelink_probe:
        break;
    }
  } else {
    const bool other_waiting = other_waiting_locked(now);
    if ((setpoint_ || pose_) &&
        (consecutive_setpoints_ < config_.max_consecutive_setpoints || !other_waiting)) {
      take_streamed(out);
    } else if (request_ready_locked()) {
      std::size_t in_flight = 0;
      for (const Request& r : requests_) in_flight += r.sent ? 1 : 0;
      for (Request& r : requests_) {
        if (!r.needs_send || (!r.sent && in_flight >= config_.max_requests_in_flight)) continue;
        start_attempt(r);
        out.kind = ExchangeKind::request;
        out.bytes = wire_of(r.packet);
        out.request = r.id;
        break;
      }
    } else if (echo_due_locked(now)) {
      out.kind = ExchangeKind::echo;
      out.bytes = wire_of(echo_packet(now));
      echo_in_flight_ = now;
      next_echo_ = now + (streaming_locked(now)
                              ? std::max(config_.echo_period, config_.echo_period_streaming)
                              : config_.echo_period);
      ++counters_.echoes_sent;
    } else if (setpoint_ || pose_) {
      take_streamed(out);
    } else {
      poll(out);
    }
  }

  if (out.kind == ExchangeKind::setpoint) {
    ++consecutive_setpoints_;
    ++counters_.setpoints_sent;
  } else if (out.kind == ExchangeKind::pose) {
    ++consecutive_setpoints_;
    ++counters_.poses_sent;
  } else {
    consecutive_setpoints_ = 0;
  }
  if (out.kind == ExchangeKind::request) ++counters_.requests_sent;
  if (out.kind == ExchangeKind::poll) ++counters_.nulls_sent;
  pending_ = out;
  return out;
}

WireBytes CrazyflieLink::stamped(const Outgoing& out) const {
  std::lock_guard lock(mutex_);
  if (safelink_ != SafelinkState::active || out.kind == ExchangeKind::safelink_probe) {
    return out.bytes;
  }
  return with_link_bits(out.bytes, up_, down_);
}

void CrazyflieLink::emit_locked(std::optional<HealthChange> change, Nanos t,
                                std::vector<LinkEvent>& events) {
  if (!change) return;
  events.push_back(
      LinkEvent{t, id_, config_.name, change->from, change->to, std::move(change->reason)});
}

void CrazyflieLink::restart_safelink_locked() {
  flying_created_.reset();  // the drone may have rebooted: it flies none of ours
  if (!config_.safelink) return;
  safelink_ = SafelinkState::pending;
  probe_acks_ = 0;
  up_ = down_ = 0;
}

void CrazyflieLink::finish_locked(std::deque<Request>::iterator it, Nanos t,
                                  Result<std::optional<CrtpPacket>, RequestError> outcome) {
  RequestResult r;
  r.id = it->id;
  r.attempts = it->attempts;
  r.finished = t;
  const bool ok = outcome.has_value();
  r.outcome = std::move(outcome);
  ++(ok ? counters_.requests_completed : counters_.requests_failed);
  results_.push_back(std::move(r));
  requests_.erase(it);
}

void CrazyflieLink::dispatch_locked(const CrtpPacket& p, Nanos t) {
  for (auto it = requests_.begin(); it != requests_.end(); ++it) {
    if (it->sent && it->expect && it->expect->matches(p)) {
      finish_locked(it, t, std::optional<CrtpPacket>(p));
      return;
    }
  }
  if (const auto sent = echo_time(p)) {
    latency_.add(t - *sent);
    ++counters_.echoes_received;
    if (echo_in_flight_ && *echo_in_flight_ == *sent) echo_in_flight_.reset();
    return;
  }
  downlink_.push_back(DownlinkPacket{t, p});
  if (downlink_.size() > config_.downlink_capacity) {
    downlink_.pop_front();
    ++counters_.downlink_dropped;
  }
}

void CrazyflieLink::on_exchange(const Outgoing& out, const RadioAck& ack, Nanos start, Nanos end,
                                std::vector<LinkEvent>& events) {
  std::lock_guard lock(mutex_);
  ExchangeCounts c;
  c.sent = 1;
  c.nulls = out.kind == ExchangeKind::poll ? 1 : 0;
  ++counters_.sent;
  counters_.retries += static_cast<std::uint64_t>(std::max(0, ack.retries));
  last_attempt_ = start;

  if (!ack.acked) {
    ++consecutive_failures_;
    window_.add(start, c);
    return;  // pending_ stays: the same bits go again
  }

  c.acked = 1;
  c.retries = static_cast<std::uint64_t>(std::max(0, ack.retries));
  c.power_detected = ack.power_detector ? 1 : 0;
  if (ack.rssi_dbm) {
    c.rssi_samples = 1;
    c.rssi_sum_dbm = *ack.rssi_dbm;
  }
  ++counters_.acked;
  consecutive_failures_ = 0;
  const bool was_lost = health_.health() == LinkHealth::lost;
  emit_locked(health_.on_ack(end), end, events);
  pending_.reset();

  if (out.kind == ExchangeKind::safelink_probe) {
    window_.add(start, c);
    const auto confirmed = decode_safelink_ack(ack.payload.span());
    if (confirmed && *confirmed) {
      safelink_ = SafelinkState::active;
      up_ = down_ = 0;  // the drone reset its own to 1, 1
    } else if (++probe_acks_ >= config_.safelink_attempts) {
      safelink_ = SafelinkState::unsupported;
    }
    return;
  }

  const bool sequenced = safelink_ == SafelinkState::active;
  if (sequenced) up_ ^= 1;
  if (out.kind == ExchangeKind::setpoint) {
    ++counters_.setpoints_acked;
    c.setpoints = 1;
    flying_created_ = std::max(flying_created_.value_or(Nanos::min()), out.setpoint_created);
  }
  if (out.kind == ExchangeKind::pose) ++counters_.poses_acked;
  if (out.kind == ExchangeKind::request) {
    auto it = std::find_if(requests_.begin(), requests_.end(),
                           [&](const Request& r) { return r.id == out.request; });
    if (it != requests_.end() && !it->expect) finish_locked(it, end, std::optional<CrtpPacket>{});
  }

  const auto payload = ack.payload.span();
  if (!payload.empty()) {
    if (sequenced && (payload[0] & 0x04) != (down_ << 2)) {
      ++counters_.duplicates;  // the drone repeated what we already took
    } else {
      if (sequenced) down_ ^= 1;
      if (is_null_header(payload[0])) {
        ++counters_.null_acks;
        more_downlink_ = false;
      } else if (auto p = decode_packet(payload); p) {
        ++counters_.downlink;
        c.downlink = 1;
        more_downlink_ = true;
        dispatch_locked(*p, end);
      } else {
        ++counters_.malformed;
      }
    }
  } else {
    more_downlink_ = false;
  }
  window_.add(start, c);

  // Back from LOST: the drone may have rebooted and forgotten safelink.
  if (was_lost) restart_safelink_locked();
}

void CrazyflieLink::tick(Nanos now, std::vector<LinkEvent>& events) {
  std::lock_guard lock(mutex_);
  emit_locked(health_.update(now), now, events);
  for (auto it = requests_.begin(); it != requests_.end();) {
    const bool overall = now >= it->created + it->options.timeout * it->options.attempts;
    const bool waited =
        it->sent && !it->needs_send && now >= it->attempt_started + it->options.timeout;
    if (overall || (waited && it->attempts >= it->options.attempts)) {
      const RequestId id = it->id;
      finish_locked(it, now, unexpected(RequestError::timed_out));
      // Ids grow along the queue; erase invalidated the iterators.
      it = std::find_if(requests_.begin(), requests_.end(),
                        [&](const Request& r) { return r.id > id; });
      continue;
    }
    if (waited) it->needs_send = true;
    ++it;
  }
  if (echo_in_flight_ && now - *echo_in_flight_ >= kEchoGiveUp) echo_in_flight_.reset();
}

void CrazyflieLink::on_dongle_fault(std::string reason, Nanos now, std::vector<LinkEvent>& events) {
  std::lock_guard lock(mutex_);
  ++counters_.dongle_faults;
  emit_locked(health_.force_lost(std::move(reason)), now, events);
  // Whatever was in flight may or may not have arrived; the new handshake resets the
  // sequence bits on both sides, and requests go again.
  if (pending_ && pending_->kind == ExchangeKind::request) {
    for (Request& r : requests_) {
      if (r.id == pending_->request) r.needs_send = true;
    }
  }
  pending_.reset();
  echo_in_flight_.reset();
  more_downlink_ = false;
  consecutive_failures_ = 0;
  restart_safelink_locked();
}

void CrazyflieLink::force_lost(std::string reason, Nanos now, std::vector<LinkEvent>& events) {
  std::lock_guard lock(mutex_);
  emit_locked(health_.force_lost(std::move(reason)), now, events);
}

void CrazyflieLink::fail_all(RequestError error, Nanos now) {
  std::lock_guard lock(mutex_);
  while (!requests_.empty()) finish_locked(requests_.begin(), now, unexpected(error));
}

}  // namespace flockd::crtp
