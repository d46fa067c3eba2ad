#include "crtp/radio_scheduler.hpp"

#include <algorithm>
#include <cassert>
#include <cstdio>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace flockd::crtp {

namespace {

constexpr Nanos kNever = Nanos::max();
constexpr std::size_t kMaxRadioPacket = 32;
// The idle worker re-checks at least this often (a guard, not a poll: work wakes it).
constexpr Nanos kMaxIdleWait = std::chrono::seconds(1);

// Backend enumeration and opening are rare (start-up, recovery) but may come from several
// dongle workers at once, and a backend (libusb's) may keep caches meant for one thread.
std::mutex& backend_mutex() {
  static std::mutex m;
  return m;
}

std::string firmware_text(const RadioFirmware& f, bool inline_mode) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s %d.%d%s", std::string(to_string(f.model)).c_str(), f.major,
                f.minor, inline_mode ? ", inline" : "");
  return buf;
}

// Why this dongle cannot serve the link, or empty.
std::string refusal(const RadioFirmware& f, const LinkConfig& c) {
  if (c.target.channel > f.max_channel) {
    return "channel " + std::to_string(c.target.channel) + " is above this dongle's " +
           std::to_string(f.max_channel);
  }
  if (c.target.rate == DataRate::rate_250k && !f.rate_250k)
    return "this dongle cannot send at 250K";
  return {};
}

auto group_key(const LinkConfig& c) {
  return std::make_tuple(static_cast<int>(c.target.rate), c.target.channel);
}

}  // namespace

std::string_view to_string(DongleState s) {
  switch (s) {
    case DongleState::closed:
      return "closed";
    case DongleState::running:
      return "running";
    case DongleState::recovering:
      return "recovering";
  }
  return "?";
}

std::string_view to_string(StepResult::Kind k) {
  switch (k) {
    case StepResult::Kind::exchange:
      return "exchange";
    case StepResult::Kind::broadcast:
      return "broadcast";
    case StepResult::Kind::scan:
      return "scan";
    case StepResult::Kind::open:
      return "open";
    case StepResult::Kind::idle:
      return "idle";
  }
  return "?";
}

std::string validate(const RadioSchedulerConfig& c) {
  if (c.unresponsive_after < 1) return "unresponsive_after must be at least 1";
  if (c.probe_interval <= Nanos(0)) return "probe_interval must be positive";
  if (!(c.probe_share > 0.0 && c.probe_share <= 1.0)) return "probe_share must be in (0, 1]";
  if (c.probe_burst <= Nanos(0)) return "probe_burst must be positive";
  if (c.reopen_initial <= Nanos(0) || c.reopen_max < c.reopen_initial) {
    return "reopen back-off must satisfy 0 < reopen_initial <= reopen_max";
  }
  if (c.hang_after_in_timeouts < 1) return "hang_after_in_timeouts must be at least 1";
  if (c.broadcast_max_age <= Nanos(0)) return "broadcast_max_age must be positive";
  if (c.broadcast_capacity < 1 || c.event_capacity < 1) return "capacities must be at least 1";
  if (c.arc < 0 || c.arc > 15) return "arc must be 0..15";
  if (c.power < 0 || c.power > 3) return "power must be 0..3";
  return {};
}

void RadioScheduler::WakeSignal::notify() {
  {
    std::lock_guard lock(mutex);
    pending = true;
  }
  cv.notify_one();
}

RadioScheduler::RadioScheduler(UsbBackend& backend, Clock& clock, RadioSchedulerConfig config,
                               CaptureWriter* capture)
    : backend_(backend),
      clock_(clock),
      config_(std::move(config)),
      capture_(capture),
      wake_(std::make_shared<WakeSignal>()),
      serial_(config_.serial),
      reopen_delay_(config_.reopen_initial),
      probe_budget_ns_(static_cast<double>(config_.probe_burst.count())),
      probe_refilled_(clock.now()),
      window_(clock.now()) {
  if (const std::string e = validate(config_); !e.empty()) {
    throw std::invalid_argument("radio scheduler: " + e);
  }
}

RadioScheduler::~RadioScheduler() {
  stop();
}

// ---- Links ----

Result<std::shared_ptr<CrazyflieLink>> RadioScheduler::add_link(LinkConfig config) {
  if (const std::string e = validate(config); !e.empty()) return unexpected(config.name + ": " + e);
  std::lock_guard lock(mutex_);
  if (firmware_) {
    if (const std::string r = refusal(*firmware_, config); !r.empty()) {
      return unexpected(config.name + ": " + r);
    }
  }
  for (const auto& l : links_) {
    if (l->config().target == config.target) {
      return unexpected(config.name + ": " + l->name() +
                        " already uses this channel, rate and address");
    }
  }
  auto wake = wake_;
  auto link = std::make_shared<CrazyflieLink>(next_link_id_++, std::move(config), clock_,
                                              [wake] { wake->notify(); });
  // Keep links of one rate and channel together: fewer retunes per round.
  const auto key = group_key(link->config());
  const auto pos = std::upper_bound(links_.begin(), links_.end(), key,
                                    [](const auto& k, const std::shared_ptr<CrazyflieLink>& l) {
                                      return k < group_key(l->config());
                                    });
  const auto index = static_cast<std::size_t>(pos - links_.begin());
  links_.insert(pos, link);
  if (index < cursor_) ++cursor_;
  wake_->notify();
  return link;
}

void RadioScheduler::remove_link(LinkId id) {
  std::shared_ptr<CrazyflieLink> removed;
  {
    std::lock_guard lock(mutex_);
    const auto it =
        std::find_if(links_.begin(), links_.end(), [id](const auto& l) { return l->id() == id; });
    if (it == links_.end()) return;
    const auto index = static_cast<std::size_t>(it - links_.begin());
    removed = *it;
    links_.erase(it);
    if (index < cursor_) --cursor_;
    if (cursor_ >= links_.size()) cursor_ = 0;
  }
  removed->fail_all(RequestError::link_removed, clock_.now());
}

std::vector<std::shared_ptr<CrazyflieLink>> RadioScheduler::links() const {
  std::lock_guard lock(mutex_);
  return links_;
}

// ---- Broadcasts ----

void RadioScheduler::enqueue_locked(std::deque<Broadcast>& queue, const CrtpPacket& packet,
                                    const BroadcastOptions& options, Nanos now) {
  std::vector<RadioTarget> targets;
  if (options.channel) {
    RadioTarget t;
    t.channel = *options.channel;
    t.rate = options.rate.value_or(DataRate::rate_2m);
    targets.push_back(t);
  } else {
    for (const auto& l : links_) {
      RadioTarget t;
      t.channel = l->config().target.channel;
      t.rate = l->config().target.rate;
      if (options.rate && t.rate != *options.rate) continue;
      if (std::find(targets.begin(), targets.end(), t) == targets.end()) targets.push_back(t);
    }
  }
  const int repeats = std::max(1, options.repeats);
  for (int k = 0; k < repeats; ++k) {
    for (auto t : targets) {
      t.address = kBroadcastAddress;
      Broadcast b{packet, t, now + options.spacing * k, now};
      if (queue.size() >= config_.broadcast_capacity) {
        ++stats_.broadcasts_dropped;
        continue;
      }
      // Sorted by due time, first come first served among equals.
      const auto pos = std::upper_bound(queue.begin(), queue.end(), b.due,
                                        [](Nanos d, const Broadcast& x) { return d < x.due; });
      queue.insert(pos, std::move(b));
    }
  }
}

void RadioScheduler::broadcast(const CrtpPacket& packet, const BroadcastOptions& options) {
  {
    std::lock_guard lock(mutex_);
    enqueue_locked(broadcasts_, packet, options, clock_.now());
  }
  wake_->notify();
}

void RadioScheduler::emergency_broadcast(const CrtpPacket& packet,
                                         const BroadcastOptions& options) {
  {
    std::lock_guard lock(mutex_);
    enqueue_locked(emergency_, packet, options, clock_.now());
  }
  wake_->notify();
}

bool RadioScheduler::emergency_due_locked(Nanos now) const {
  return !emergency_.empty() && emergency_.front().due <= now;
}

bool RadioScheduler::broadcast_due_locked(Nanos now) {
  while (!broadcasts_.empty() && now - broadcasts_.front().created > config_.broadcast_max_age) {
    broadcasts_.pop_front();
    ++stats_.broadcasts_expired;
  }
  return !broadcasts_.empty() && broadcasts_.front().due <= now;
}

// ---- Stepping ----

bool RadioScheduler::rationed_locked(CrazyflieLink& link) const {
  return link.consecutive_failures() >= config_.unresponsive_after;
}

void RadioScheduler::refill_probe_budget_locked(Nanos now) {
  const double cap = static_cast<double>(config_.probe_burst.count());
  const double gained = static_cast<double>((now - probe_refilled_).count()) * config_.probe_share;
  probe_budget_ns_ = std::min(cap, probe_budget_ns_ + std::max(0.0, gained));
  probe_refilled_ = std::max(probe_refilled_, now);
}

Nanos RadioScheduler::probe_allowed_at_locked(CrazyflieLink& link, Nanos now) const {
  Nanos t = now;
  if (const auto last = link.last_attempt()) t = std::max(t, *last + config_.probe_interval);
  if (probe_budget_ns_ <= 0.0) {
    const auto wait = static_cast<std::int64_t>(-probe_budget_ns_ / config_.probe_share) + 1;
    t = std::max(t, now + Nanos(wait));
  }
  return t;
}

std::shared_ptr<CrazyflieLink> RadioScheduler::pick_link_locked(
    Nanos now, bool& rationed, std::optional<Nanos> broadcast_since) {
  // The link whose work has waited longest goes first (for a setpoint: whose drone flies
  // the oldest value), among equals the one served longest ago; background work
  // (keep-alive polls, echoes) only in air nothing else wants. A broadcast due competes
  // the same way (its due time against the links' claims, first among equals): it waits
  // behind setpoints older than itself, so a burst of them delays the stream by a slot
  // or two instead of making the last drones of a round miss their value.
  const std::size_t n = links_.size();
  std::optional<std::size_t> best;
  SlotClaim best_claim;
  bool best_rationed = false;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t index = (cursor_ + i) % n;
    CrazyflieLink& link = *links_[index];
    const SlotClaim c = link.claim(now);
    if (!c.wants) continue;
    const bool r = rationed_locked(link);
    if (r && probe_allowed_at_locked(link, now) > now) continue;
    bool better = !best || (best_claim.background && !c.background);
    if (!better && best_claim.background == c.background) {
      better = c.since < best_claim.since ||
               (c.since == best_claim.since && c.last_served < best_claim.last_served);
    }
    if (better) {
      best = index;
      best_claim = c;
      best_rationed = r;
    }
  }
  if (!best) return nullptr;
  if (broadcast_since && (best_claim.background || *broadcast_since <= best_claim.since)) {
    return nullptr;
  }
  cursor_ = (*best + 1) % n;
  rationed = best_rationed;
  return links_[*best];
}

Nanos RadioScheduler::next_due_locked(Nanos now) {
  Nanos t = kNever;
  for (const auto& l : links_) t = std::min(t, l->next_tick());
  if (state_ != DongleState::running) return std::min(t, reopen_at_);
  if (!emergency_.empty()) t = std::min(t, emergency_.front().due);
  if (!broadcasts_.empty()) t = std::min(t, broadcasts_.front().due);
  for (const auto& l : links_) {
    Nanos w = l->next_slot(now);
    if (rationed_locked(*l)) w = std::max(w, probe_allowed_at_locked(*l, now));
    t = std::min(t, w);
  }
  return t;
}

void RadioScheduler::set_state_locked(Nanos now, DongleState to, std::string reason) {
  if (dongle_events_.size() >= config_.event_capacity) {
    dongle_events_.erase(dongle_events_.begin());
    ++stats_.events_dropped;
  }
  dongle_events_.push_back(DongleEvent{now, serial_, state_, to, std::move(reason)});
  state_ = to;
  stats_.state = to;
}

void RadioScheduler::push_link_events_locked(std::vector<LinkEvent>& events) {
  for (auto& e : events) {
    if (link_events_.size() >= config_.event_capacity) {
      link_events_.erase(link_events_.begin());
      ++stats_.events_dropped;
    }
    e.radio = config_.radio_index;
    link_events_.push_back(std::move(e));
  }
  events.clear();
}

void RadioScheduler::fault_locked(Nanos now, const std::string& reason,
                                  std::vector<LinkEvent>& events) {
  if (radio_) {
    control_transfers_closed_ += radio_->stats().control_transfers;
    radio_.reset();  // closes the handle: a stale one must not be reused
  }
  ++stats_.faults;
  stats_.driver = {};
  set_state_locked(now, DongleState::recovering, reason);
  reopen_at_ = now + config_.reopen_initial;
  reopen_delay_ = std::min(config_.reopen_initial * 2, config_.reopen_max);
  const std::string why =
      "dongle " + (serial_.empty() ? std::string("?") : serial_) + ": " + reason;
  for (const auto& l : links_) l->on_dongle_fault(why, now, events);
  push_link_events_locked(events);
}

StepResult RadioScheduler::open_dongle() {
  std::string serial;
  {
    std::lock_guard lock(mutex_);
    ++stats_.open_attempts;
    serial = serial_;
  }
  std::string failure;
  std::unique_ptr<Crazyradio> radio;
  {
    std::lock_guard backend_lock(backend_mutex());
    const auto found = backend_.list(kCrazyradioVendorId, kCrazyradioProductId);
    const auto it = std::find_if(found.begin(), found.end(), [&](const UsbDeviceInfo& d) {
      return serial.empty() || d.serial == serial;
    });
    if (it == found.end()) {
      failure = "not present";
    } else {
      if (serial.empty()) serial = it->serial;
      auto device = backend_.open(*it);
      if (!device) {
        failure = "open failed: " + std::string(to_string(device.error()));
      } else {
        radio = std::make_unique<Crazyradio>(std::move(*device));
      }
    }
  }
  if (radio) {
    // init() re-applies every setting: after a replug the dongle is at power-on defaults.
    auto r = radio->init();
    if (r) r = radio->set_arc(config_.arc);
    if (r) r = radio->set_power(config_.power);
    if (!r) {
      failure = "init failed: " + std::string(to_string(r.error()));
      radio.reset();
    }
  }

  const Nanos end = clock_.now();
  std::lock_guard lock(mutex_);
  serial_ = serial;
  if (radio) {
    radio_ = std::move(radio);
    firmware_ = radio_->firmware();
    stats_.firmware = firmware_;
    stats_.inline_mode = radio_->inline_active();
    stats_.driver = radio_->stats();
    ++stats_.opens;
    reopen_delay_ = config_.reopen_initial;
    set_state_locked(end, DongleState::running,
                     "opened: " + firmware_text(*firmware_, radio_->inline_active()));
    // Links added before the firmware was known: the driver would refuse every packet.
    std::vector<LinkEvent> events;
    for (const auto& l : links_) {
      if (const std::string r = refusal(*firmware_, l->config()); !r.empty()) {
        l->force_lost("refused by dongle " + serial_ + ": " + r, end, events);
      }
    }
    push_link_events_locked(events);
  } else {
    std::vector<LinkEvent> events;
    if (state_ != DongleState::recovering) {
      set_state_locked(end, DongleState::recovering, failure);
      const std::string why =
          "dongle " + (serial_.empty() ? std::string("?") : serial_) + ": " + failure;
      for (const auto& l : links_) l->on_dongle_fault(why, end, events);
      push_link_events_locked(events);
    }
    reopen_at_ = end + reopen_delay_;
    reopen_delay_ = std::min(reopen_delay_ * 2, config_.reopen_max);
  }
  return StepResult{StepResult::Kind::open, end};
}

void RadioScheduler::capture(const CaptureRecord& r) {
  if (capture_) capture_->write(r);
}

StepResult RadioScheduler::send_broadcast(Nanos now) {
  Broadcast first, second;
  bool paired = false;
  bool is_emergency = false;
  {
    std::lock_guard lock(mutex_);
    is_emergency = !emergency_.empty() && emergency_.front().due <= now;
    auto& queue = is_emergency ? emergency_ : broadcasts_;
    first = std::move(queue.front());
    queue.pop_front();
    // Two equal packets in one transfer, where the firmware splits it (legacy mode only).
    const bool can_pair =
        firmware_ && firmware_->broadcast_two_per_transfer && radio_ && !radio_->inline_active();
    if (can_pair && !queue.empty() && queue.front().due <= now &&
        queue.front().target == first.target &&
        queue.front().packet.size() == first.packet.size() &&
        2 * (first.packet.size() + 1) > kMaxRadioPacket) {
      second = std::move(queue.front());
      queue.pop_front();
      paired = true;
    }
  }
  const WireBytes a = first.packet.to_wire();
  const WireBytes b = second.packet.to_wire();
  const Nanos start = clock_.now();
  auto r = paired ? radio_->broadcast(first.target, a.span(), b.span())
                  : radio_->broadcast(first.target, a.span());
  const Nanos end = clock_.now();

  CaptureRecord rec;
  rec.radio = config_.radio_index;
  rec.link = "broadcast";
  rec.channel = first.target.channel;
  rec.rate = first.target.rate;
  rec.address = first.target.address;
  rec.ack = false;
  rec.tx.assign(a.span().begin(), a.span().end());
  if (paired) rec.tx2.assign(b.span().begin(), b.span().end());
  if (capture_) {
    rec.t = capture_->seconds(start);
    rec.dt = to_seconds(end - start);
  }

  std::vector<LinkEvent> events;
  std::lock_guard lock(mutex_);
  stats_.busy += end - start;
  if (!r) {
    rec.error = std::string(to_string(r.error()));
    if (r.error() == UsbError::other) {
      ++stats_.rejected;
    } else {
      ++stats_.usb_errors;
      fault_locked(end, "usb error: " + rec.error, events);
    }
    if (is_emergency) {
      // An emergency stop must still get out: first again once the dongle is back.
      emergency_.push_front(std::move(first));
      if (paired) emergency_.insert(emergency_.begin() + 1, std::move(second));
    } else {
      stats_.broadcasts_failed += paired ? 2 : 1;
    }
  } else {
    ++stats_.broadcast_transfers;
    stats_.broadcast_packets += paired ? 2 : 1;
  }
  if (radio_) stats_.driver = radio_->stats();
  capture(rec);
  return StepResult{StepResult::Kind::broadcast, end};
}

StepResult RadioScheduler::exchange(const std::shared_ptr<CrazyflieLink>& link, bool rationed,
                                    Nanos now) {
  const CrazyflieLink::Outgoing out = link->next_packet(now);
  const WireBytes bytes = link->stamped(out);
  const RadioTarget& target = link->config().target;
  const Nanos start = clock_.now();
  auto r = radio_->send(target, bytes.span());
  const Nanos end = clock_.now();

  CaptureRecord rec;
  rec.radio = config_.radio_index;
  rec.link = link->name();
  rec.channel = target.channel;
  rec.rate = target.rate;
  rec.address = target.address;
  rec.ack = true;
  rec.tx.assign(bytes.span().begin(), bytes.span().end());
  if (capture_) {
    rec.t = capture_->seconds(start);
    rec.dt = to_seconds(end - start);
  }

  std::vector<LinkEvent> events;
  RadioAck ack;
  bool fault = false;
  if (r) {
    ack = *r;
    rec.acked = ack.acked;
    rec.retries = ack.retries;
    rec.rx.assign(ack.payload.span().begin(), ack.payload.span().end());
  } else {
    rec.error = std::string(to_string(r.error()));
    rec.retries = 0;
    fault = r.error() != UsbError::other;
  }
  if (!fault) link->on_exchange(out, ack, start, end, events);

  std::lock_guard lock(mutex_);
  stats_.busy += end - start;
  if (rationed) {
    ++stats_.probes;
    stats_.probe_airtime += end - start;
    refill_probe_budget_locked(end);
    probe_budget_ns_ -= static_cast<double>((end - start).count());
  }
  if (r) {
    ++stats_.exchanges;
    ++exchanges_since_scan_;
    ExchangeCounts c;
    c.sent = 1;
    c.acked = ack.acked ? 1 : 0;
    c.nulls = out.kind == ExchangeKind::poll ? 1 : 0;
    c.setpoints = ack.acked && out.kind == ExchangeKind::setpoint ? 1 : 0;
    c.retries = ack.acked ? static_cast<std::uint64_t>(ack.retries) : 0;
    window_.add(start, c);
    if (ack.acked) ++stats_.acked;
  } else if (!fault) {
    ++stats_.rejected;
  }
  push_link_events_locked(events);
  if (fault) {
    ++stats_.usb_errors;
    fault_locked(end, "usb error: " + rec.error, events);
  } else if (radio_ && radio_->stats().consecutive_in_timeouts >= config_.hang_after_in_timeouts) {
    // Every link silent with IN timeouts (not the 0x00 of a missing ack): the dongle hangs.
    fault_locked(end,
                 "usb error: timeout (no answer to " +
                     std::to_string(radio_->stats().consecutive_in_timeouts) +
                     " exchanges in a row)",
                 events);
  }
  if (radio_) stats_.driver = radio_->stats();
  capture(rec);
  return StepResult{StepResult::Kind::exchange, end};
}

StepResult RadioScheduler::step() {
  // One stepper at a time: the driver is not thread-safe.
  [[maybe_unused]] const bool busy = stepping_.exchange(true);
  assert(!busy && "RadioScheduler::step from two threads");
  struct Release {
    std::atomic<bool>& flag;
    ~Release() { flag.store(false); }
  } release{stepping_};

  const Nanos now = clock_.now();
  std::shared_ptr<CrazyflieLink> link;
  bool rationed = false;
  {
    std::unique_lock lock(mutex_);
    std::vector<LinkEvent> events;
    for (const auto& l : links_) l->tick(now, events);
    push_link_events_locked(events);
    if (state_ == DongleState::recovering) {
      for (auto& job : scans_pending_) {
        job.error = "dongle " + std::string(to_string(state_));
        scans_done_.push_back(std::move(job));
      }
      scans_pending_.clear();
    }
    if (state_ != DongleState::running) {
      if (now < reopen_at_) return StepResult{StepResult::Kind::idle, next_due_locked(now)};
      lock.unlock();
      return open_dongle();
    }
    const bool emergency = emergency_due_locked(now);
    // Between two sweeps: every link served once, and the links' work as long as a sweep.
    if (!emergency && !scans_pending_.empty() && now >= scan_not_before_ &&
        exchanges_since_scan_ >= links_.size()) {
      ChannelScanResult job = std::move(scans_pending_.front());
      scans_pending_.pop_front();
      lock.unlock();
      return run_scan(std::move(job));
    }
    if (!emergency) {
      refill_probe_budget_locked(now);
      const bool broadcast = broadcast_due_locked(now);
      link = pick_link_locked(
          now, rationed, broadcast ? std::optional<Nanos>(broadcasts_.front().due) : std::nullopt);
      if (!link && !broadcast) {
        if (scans_pending_.empty()) return StepResult{StepResult::Kind::idle, next_due_locked(now)};
        ChannelScanResult job = std::move(scans_pending_.front());  // nothing else wants air
        scans_pending_.pop_front();
        lock.unlock();
        return run_scan(std::move(job));
      }
    }
  }
  if (!link) return send_broadcast(now);
  return exchange(link, rationed, now);
}

std::uint64_t RadioScheduler::request_scan(const ChannelScanRequest& request) {
  std::uint64_t id = 0;
  {
    std::lock_guard lock(mutex_);
    id = next_scan_id_++;
    ChannelScanResult job;
    job.id = id;
    job.request = request;
    scans_pending_.push_back(std::move(job));
  }
  wake_->notify();
  return id;
}

std::vector<ChannelScanResult> RadioScheduler::take_scan_results() {
  std::lock_guard lock(mutex_);
  return std::exchange(scans_done_, {});
}

StepResult RadioScheduler::run_scan(ChannelScanResult job) {
  const Nanos start = clock_.now();
  auto r = radio_->scan_channels(job.request);
  const Nanos end = clock_.now();
  job.took = end - start;
  std::vector<LinkEvent> events;
  std::lock_guard lock(mutex_);
  scan_not_before_ = end + job.took;  // the links' work gets as much air again
  exchanges_since_scan_ = 0;
  stats_.busy += job.took;
  ++stats_.scans;
  if (r) {
    job.channels = std::move(*r);
  } else if (r.error() == UsbError::other) {
    ++stats_.rejected;
    job.error = "rejected by the driver (rate, channels or address out of the dongle's range)";
  } else {
    ++stats_.usb_errors;
    job.error = "usb error: " + std::string(to_string(r.error()));
    fault_locked(end, job.error, events);
  }
  if (radio_) stats_.driver = radio_->stats();
  scans_done_.push_back(std::move(job));
  return StepResult{StepResult::Kind::scan, end};
}

void RadioScheduler::run_until(Nanos t) {
  if (started()) return;  // the worker steps; two steppers would share the driver
  while (clock_.now() < t) {
    const StepResult r = step();
    if (r.kind != StepResult::Kind::idle) continue;
    // Never a zero-length sleep: idle always means "nothing before next_due".
    const Nanos now = clock_.now();
    clock_.sleep_until(std::min(t, std::max(r.next_due, now + Nanos(1))));
  }
}

void RadioScheduler::worker_loop() {
  while (!stop_.load()) {
    const StepResult r = step();
    if (r.kind != StepResult::Kind::idle) continue;
    const Nanos wait = std::min(kMaxIdleWait, r.next_due - std::min(r.next_due, clock_.now()));
    std::unique_lock lock(wake_->mutex);
    wake_->cv.wait_for(lock, wait, [&] { return wake_->pending || stop_.load(); });
    wake_->pending = false;
  }
}

void RadioScheduler::start() {
  if (worker_.joinable()) return;
  stop_.store(false);
  worker_ = std::thread([this] { worker_loop(); });
}

void RadioScheduler::stop() {
  if (!worker_.joinable()) return;
  stop_.store(true);
  wake_->notify();
  worker_.join();
}

void RadioScheduler::reconnect_now() {
  {
    std::lock_guard lock(mutex_);
    if (state_ != DongleState::running) reopen_at_ = clock_.now();
  }
  wake_->notify();
}

// ---- Observation ----

DongleState RadioScheduler::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::optional<RadioFirmware> RadioScheduler::firmware() const {
  std::lock_guard lock(mutex_);
  return firmware_;
}

DongleStats RadioScheduler::stats() const {
  const Nanos now = clock_.now();
  std::lock_guard lock(mutex_);
  DongleStats s = stats_;
  s.serial = serial_;
  s.control_transfers = control_transfers_closed_ + stats_.driver.control_transfers;
  Nanos covered{0};
  s.window = window_rates(window_.sum(now, &covered), covered);
  return s;
}

std::vector<LinkEvent> RadioScheduler::take_link_events() {
  std::lock_guard lock(mutex_);
  std::vector<LinkEvent> out;
  out.swap(link_events_);
  return out;
}

std::vector<DongleEvent> RadioScheduler::take_dongle_events() {
  std::lock_guard lock(mutex_);
  std::vector<DongleEvent> out;
  out.swap(dongle_events_);
  return out;
}

namespace {

// Every scheduler on its own LaneClock of one SimulatedClock: the dongles run side by side.
SimulatedClock* shared_lane_clock(std::span<RadioScheduler* const> schedulers) {
  SimulatedClock* shared = nullptr;
  for (RadioScheduler* s : schedulers) {
    auto* lane = dynamic_cast<LaneClock*>(&s->clock());
    if (lane == nullptr || (shared != nullptr && &lane->shared() != shared)) return nullptr;
    shared = &lane->shared();
  }
  return shared;
}

}  // namespace

void run_until(std::span<RadioScheduler* const> schedulers, Nanos t) {
  if (schedulers.empty()) return;
  if (SimulatedClock* shared = shared_lane_clock(schedulers)) {
    // The lane furthest behind goes next, with the shared clock (the drones' time) moved to
    // it: the air's events happen in time order across dongles, and each dongle's sleeps
    // cost only its own lane. An idle lane sleeps to its next due time (nothing posts work
    // to a dongle while this runs: the caller does, between calls).
    while (true) {
      RadioScheduler* next = nullptr;
      Nanos at = Nanos::max();
      for (RadioScheduler* s : schedulers) {
        const Nanos n = s->clock().now();
        if (n < at) {
          at = n;
          next = s;
        }
      }
      if (at >= t) break;
      shared->advance_to(at);
      const StepResult r = next->step();
      if (r.kind == StepResult::Kind::idle) {
        next->clock().sleep_until(std::min(t, std::max(r.next_due, at + Nanos(1))));
      }
    }
    shared->advance_to(t);
    return;
  }
  Clock& clock = schedulers.front()->clock();
  while (clock.now() < t) {
    bool worked = false;
    Nanos due = kNever;
    for (RadioScheduler* s : schedulers) {
      assert(&s->clock() == &clock);
      const StepResult r = s->step();
      if (r.kind == StepResult::Kind::idle) {
        due = std::min(due, r.next_due);
      } else {
        worked = true;
      }
    }
    if (!worked) {
      const Nanos now = clock.now();
      clock.sleep_until(std::min(t, std::max(due, now + Nanos(1))));
    }
  }
}

}  // namespace flockd::crtp
