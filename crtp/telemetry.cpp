#include "crtp/telemetry.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <span>
#include <stdexcept>
#include <unordered_set>
#include <utility>

namespace flockd::crtp {
namespace {

using namespace std::chrono_literals;

// errno values the firmware answers log control commands with (newlib numbering).
constexpr std::uint8_t kEnoent = 2;
constexpr std::uint8_t kE2big = 7;
constexpr std::uint8_t kEnoexec = 8;
constexpr std::uint8_t kEnomem = 12;
constexpr std::uint8_t kEexist = 17;

// A request whose result the owner has not handed over this long after the link should
// have given up on it is taken as lost (the session never waits on the owner forever).
constexpr Nanos kResultGrace = 1s;
constexpr Nanos kFirmwarePeriodUnit = 10ms;

constexpr std::array<std::string_view, 6> kKnownVariables = {
    "stateEstimate.x",  "stateEstimate.y",  "stateEstimate.z",
    "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"};

std::string errno_name(std::uint8_t e) {
  switch (e) {
    case kEnoent:
      return "ENOENT";
    case kE2big:
      return "E2BIG";
    case kEnoexec:
      return "ENOEXEC";
    case kEnomem:
      return "ENOMEM";
    case kEexist:
      return "EEXIST";
    default:
      return "errno " + std::to_string(e);
  }
}

std::string seconds_text(Nanos t) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f s", to_seconds(t));
  return buf;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", static_cast<unsigned>(v));
  return buf;
}

}  // namespace

std::string_view to_string(TelemetryState s) {
  switch (s) {
    case TelemetryState::idle:
      return "idle";
    case TelemetryState::reading_toc:
      return "reading_toc";
    case TelemetryState::creating_block:
      return "creating_block";
    case TelemetryState::starting:
      return "starting";
    case TelemetryState::running:
      return "running";
    case TelemetryState::failed:
      return "failed";
  }
  return "?";
}

std::string validate(const TelemetryConfig& c) {
  if (c.variables.empty()) return "no log variables";
  if (c.variables.size() > kMaxLogValueBytes) {
    return std::to_string(c.variables.size()) + " log variables, a block holds at most 26 bytes";
  }
  std::unordered_set<std::string_view> seen;
  for (const std::string& v : c.variables) {
    const auto dot = v.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == v.size()) {
      return "log variable \"" + v + "\" is not group.name";
    }
    if (v.find('\0') != std::string::npos) return "log variable \"" + v + "\" contains a NUL";
    if (!seen.insert(v).second) return "log variable " + v + " is listed twice";
  }
  if (c.period <= Nanos(0)) return "log period must be positive";
  if (c.request.timeout <= Nanos(0) || c.request.attempts < 1) {
    return "request timeout must be positive and attempts at least 1";
  }
  if (c.retry_after <= Nanos(0) || c.failed_retry_after <= Nanos(0)) {
    return "retry_after and failed_retry_after must be positive";
  }
  if (c.fast_retries < 0) return "fast_retries must not be negative";
  if (c.sample_timeout <= Nanos(0)) return "sample_timeout must be positive";
  if (c.toc_window < 1) return "toc_window must be at least 1";
  return {};
}

std::uint8_t log_period_10ms(Nanos period) {
  if (period >= 255 * kFirmwarePeriodUnit) return 255;
  if (period <= kFirmwarePeriodUnit) return 1;
  const auto units = (period + kFirmwarePeriodUnit / 2) / kFirmwarePeriodUnit;
  return static_cast<std::uint8_t>(std::clamp<std::int64_t>(units, 1, 255));
}

// ---- TocCache ----

std::size_t TocCache::known_items(std::uint32_t crc) const {
  const auto it = tocs_.find(crc);
  return it == tocs_.end() ? 0 : it->second.known;
}

bool TocCache::complete(std::uint32_t crc) const {
  const auto it = tocs_.find(crc);
  return it != tocs_.end() && it->second.known == it->second.count;
}

std::optional<TocItem> TocCache::find(std::uint32_t crc, std::string_view full_name) const {
  const auto it = tocs_.find(crc);
  if (it == tocs_.end()) return std::nullopt;
  const auto n = it->second.by_name.find(std::string(full_name));
  if (n == it->second.by_name.end()) return std::nullopt;
  return it->second.items[n->second];
}

void TocCache::prepare(std::uint32_t crc, std::uint16_t count) {
  const auto it = tocs_.find(crc);
  if (it != tocs_.end() && it->second.count == count) return;
  Toc t;
  t.count = count;
  t.items.resize(count);
  t.claims.resize(count);
  tocs_[crc] = std::move(t);
}

void TocCache::put(std::uint32_t crc, const TocItem& item) {
  const auto it = tocs_.find(crc);
  if (it == tocs_.end()) return;
  Toc& t = it->second;
  if (item.id >= t.count || t.items[item.id]) return;
  t.items[item.id] = item;
  t.claims[item.id] = Claim{};
  ++t.known;
  if (!item.name.empty()) t.by_name.emplace(item.group + "." + item.name, item.id);
  while (t.first_unknown < t.count && t.items[t.first_unknown]) ++t.first_unknown;
}

std::optional<std::uint16_t> TocCache::claim_next(std::uint32_t crc, std::uint64_t owner, Nanos now,
                                                  Nanos until) {
  const auto it = tocs_.find(crc);
  if (it == tocs_.end()) return std::nullopt;
  Toc& t = it->second;
  for (std::size_t id = t.first_unknown; id < t.count; ++id) {
    if (t.items[id]) continue;
    Claim& c = t.claims[id];
    if (c.owner != 0 && c.until > now) continue;
    c = Claim{owner, until};
    return static_cast<std::uint16_t>(id);
  }
  return std::nullopt;
}

void TocCache::release(std::uint32_t crc, std::uint16_t id, std::uint64_t owner) {
  const auto it = tocs_.find(crc);
  if (it == tocs_.end() || id >= it->second.count) return;
  Claim& c = it->second.claims[id];
  if (c.owner == owner) c = Claim{};
}

void TocCache::release_all(std::uint64_t owner) {
  for (auto& [crc, t] : tocs_) {
    for (std::size_t id = t.first_unknown; id < t.count; ++id) {
      if (t.claims[id].owner == owner) t.claims[id] = Claim{};
    }
  }
}

// ---- TelemetrySession ----

TelemetrySession::TelemetrySession(std::shared_ptr<CrazyflieLink> link, TelemetryConfig config,
                                   TocCache& cache)
    : link_(std::move(link)),
      config_(std::move(config)),
      cache_(cache),
      owner_(cache.new_owner()),
      period_10ms_(log_period_10ms(config_.period)) {
  if (!link_) throw std::invalid_argument("telemetry: no link");
  if (std::string e = validate(config_); !e.empty()) {
    throw std::invalid_argument("telemetry " + link_->name() + ": " + e);
  }
  for (std::size_t k = 0; k < kKnownVariables.size(); ++k) {
    const auto it =
        std::find(config_.variables.begin(), config_.variables.end(), kKnownVariables[k]);
    known_index_[k] =
        it == config_.variables.end() ? -1 : static_cast<int>(it - config_.variables.begin());
  }
}

TelemetrySession::~TelemetrySession() {
  cache_.release_all(owner_);
}

std::optional<std::uint32_t> TelemetrySession::toc_crc() const {
  if (!info_) return std::nullopt;
  return info_->crc;
}

Nanos TelemetrySession::request_budget() const {
  return config_.request.timeout * (config_.request.attempts + 1);
}

Nanos TelemetrySession::watchdog() const {
  return std::max(config_.sample_timeout, 3 * period_10ms_ * kFirmwarePeriodUnit);
}

std::size_t TelemetrySession::own_items_in_flight() const {
  return static_cast<std::size_t>(std::count_if(
      pending_.begin(), pending_.end(),
      [&](const Pending& p) { return p.step == Step::toc_item && p.generation == generation_; }));
}

void TelemetrySession::start(Nanos now) {
  last_now_ = now;
  cache_.release_all(owner_);
  ++generation_;
  active_ = true;
  restart_at_.reset();
  consecutive_failures_ = 0;
  ++stats_.starts;
  begin(now);
}

void TelemetrySession::begin(Nanos now) {
  state_ = TelemetryState::reading_toc;
  info_.reset();
  entries_.clear();
  entries_sent_ = 0;
  removed_after_exists_ = false;
  sampled_in_run_ = false;
  send(Step::toc_info, encode_toc_info_request(TocKind::log), 1, now);
}

void TelemetrySession::stop() {
  if (!active_) return;
  if (state_ == TelemetryState::creating_block || state_ == TelemetryState::starting ||
      state_ == TelemetryState::running || !layout_.empty()) {
    send(Step::stop, encode_log_delete_block(config_.block_id), 2, last_now_);
  }
  active_ = false;
  state_ = TelemetryState::idle;
  ++generation_;  // whatever is in flight (the delete too) is now stale
  restart_at_.reset();
  layout_.clear();
  cache_.release_all(owner_);
}

void TelemetrySession::send(Step step, const CrtpPacket& packet, std::size_t echo, Nanos now,
                            std::uint16_t toc_id) {
  pending_.push_back(send_session_request(*link_, config_.request, step, packet, echo, now, toc_id,
                                          info_ ? info_->crc : 0, generation_));
}

std::string TelemetrySession::describe(const Pending& p) const {
  const std::string block = std::to_string(config_.block_id);
  switch (p.step) {
    case Step::toc_info:
      return "log TOC info";
    case Step::toc_item:
      return "log TOC item " + std::to_string(p.toc_id);
    case Step::prepare:
      return config_.reset_all_blocks ? "log reset" : "log delete block " + block;
    case Step::create:
      return "log create block " + block;
    case Step::append:
      return "log append block " + block;
    case Step::remove:
      return "log delete block " + block;
    case Step::start:
      return "log start block " + block;
    case Step::stop:
      return "log delete block " + block + " (stop)";
  }
  return "log request";
}

void TelemetrySession::fail(Nanos now, std::string error, bool permanent) {
  ++stats_.failures;
  last_error_ = std::move(error);
  cache_.release_all(owner_);
  ++generation_;
  ++consecutive_failures_;
  const bool give_up = permanent || consecutive_failures_ > config_.fast_retries;
  state_ = give_up ? TelemetryState::failed : TelemetryState::idle;
  restart_at_ = now + (give_up ? config_.failed_retry_after : config_.retry_after);
}

bool TelemetrySession::on_result(const RequestResult& r, Nanos now) {
  const auto it = std::find_if(pending_.begin(), pending_.end(),
                               [&](const Pending& p) { return p.id == r.id; });
  if (it == pending_.end()) return false;
  last_now_ = now;
  const Pending p = *it;
  pending_.erase(it);
  if (p.step == Step::toc_item) {
    handle_toc_item(p, r, now);
  } else if (active_ && p.generation == generation_) {
    handle(p, r, now);
  }
  return true;
}

void TelemetrySession::handle(const Pending& p, const RequestResult& r, Nanos now) {
  if (!r.outcome || !r.outcome->has_value()) {
    return fail(now, describe(p) + ": " + why_no_reply(p.sent, r), false);
  }
  const CrtpPacket& reply = **r.outcome;
  if (p.step == Step::toc_info) {
    auto info = decode_toc_info_reply(TocKind::log, reply);
    if (!info) return fail(now, describe(p) + ": " + info.error(), false);
    info_ = *info;
    cache_.prepare(info_->crc, info_->count);
    return continue_toc(now);
  }
  handle_control(p, reply, now);
}

void TelemetrySession::handle_toc_item(const Pending& p, const RequestResult& r, Nanos now) {
  const bool current = active_ && p.generation == generation_ &&
                       state_ == TelemetryState::reading_toc && info_ && info_->crc == p.crc;
  if (!r.outcome || !r.outcome->has_value()) {
    cache_.release(p.crc, p.toc_id, owner_);
    if (!current) return;
    return fail(now, describe(p) + ": " + why_no_reply(p.sent, r), false);
  }
  ++stats_.toc_items_fetched;
  auto item = decode_toc_item_reply(TocKind::log, **r.outcome);
  if (item && item->has_value() && (*item)->id == p.toc_id) {
    cache_.put(p.crc, **item);
  } else {
    // Unusable (malformed, or "past the end" inside the count): never asked for again.
    cache_.put(p.crc, TocItem{p.toc_id, 0, {}, {}});
    if (current) {
      last_error_ = describe(p) + ": " +
                    (item ? std::string("not the item asked for") : item.error()) + " (skipped)";
    }
  }
  cache_.release(p.crc, p.toc_id, owner_);
  if (current) continue_toc(now);
}

void TelemetrySession::continue_toc(Nanos now) {
  if (!info_) return;
  const std::uint32_t crc = info_->crc;
  std::vector<std::string_view> missing;
  for (const std::string& v : config_.variables) {
    if (!cache_.find(crc, v)) missing.push_back(v);
  }
  if (missing.empty()) return create_block(now);
  if (cache_.complete(crc)) {
    std::string names;
    for (std::string_view m : missing) {
      if (!names.empty()) names += ", ";
      names += m;
    }
    return fail(now,
                "the drone has no log variable " + names + " (log TOC " + hex32(crc) + ", " +
                    std::to_string(info_->count) + " variables)",
                true);
  }
  // Fetch the lowest ids nobody has or is fetching; when others fetch the rest, wait (tick
  // comes back here).
  while (own_items_in_flight() < config_.toc_window) {
    const auto id = cache_.claim_next(crc, owner_, now, now + request_budget());
    if (!id) break;
    send(Step::toc_item, encode_toc_item_request(TocKind::log, *id), 3, now, *id);
  }
}

void TelemetrySession::create_block(Nanos now) {
  const std::uint32_t crc = info_->crc;
  entries_.clear();
  std::size_t bytes = 0;
  for (const std::string& v : config_.variables) {
    const auto item = cache_.find(crc, v);
    auto type = log_type_from_toc(item->type);
    if (!type) return fail(now, "log variable " + v + ": " + type.error(), true);
    LogBlockEntry e;
    e.var_id = item->id;
    e.fetch_as = *type;
    e.stored_as = *type;
    entries_.push_back(e);
    bytes += log_type_size(*type);
  }
  if (bytes > kMaxLogValueBytes) {
    return fail(
        now,
        "the log variables take " + std::to_string(bytes) + " bytes, a log block holds at most 26",
        true);
  }
  state_ = TelemetryState::creating_block;
  entries_sent_ = 0;
  removed_after_exists_ = false;
  if (config_.reset_all_blocks) {
    send(Step::prepare, encode_log_reset(), 1, now);
  } else {
    send(Step::prepare, encode_log_delete_block(config_.block_id), 2, now);
  }
}

void TelemetrySession::send_entries(Nanos now) {
  const std::size_t n = std::min(kMaxLogEntriesPerPacket, entries_.size() - entries_sent_);
  const std::span<const LogBlockEntry> chunk(entries_.data() + entries_sent_, n);
  const bool first = entries_sent_ == 0;
  auto packet = first ? encode_log_create_block(config_.block_id, chunk)
                      : encode_log_append_block(config_.block_id, chunk);
  if (!packet) return fail(now, packet.error(), true);
  entries_sent_ += n;
  send(first ? Step::create : Step::append, *packet, 2, now);
}

void TelemetrySession::handle_control(const Pending& p, const CrtpPacket& reply, Nanos now) {
  auto rep = decode_log_control_reply(reply);
  if (!rep) return fail(now, describe(p) + ": " + rep.error(), false);
  const std::uint8_t result = rep->result;
  const auto refused = [&] {
    return fail(now, describe(p) + ": refused with " + errno_name(result), false);
  };
  switch (p.step) {
    case Step::prepare:
      // RESET always answers 0; a DELETE of a block that is not there is fine.
      if (result != 0 && !(result == kEnoent && !config_.reset_all_blocks)) return refused();
      return send_entries(now);
    case Step::remove:
      if (result != 0 && result != kEnoent) return refused();
      entries_sent_ = 0;
      return send_entries(now);
    case Step::create:
    case Step::append:
      if (result == kEexist && p.step == Step::create && !removed_after_exists_) {
        removed_after_exists_ = true;
        return send(Step::remove, encode_log_delete_block(config_.block_id), 2, now);
      }
      if (result == kEnoent) {
        // The firmware does not know an id from the cache: drop that TOC and fetch again.
        cache_.erase(info_->crc);
        return fail(now, describe(p) + ": a variable id is unknown to the drone (ENOENT)", false);
      }
      if (result != 0) return refused();
      if (entries_sent_ < entries_.size()) return send_entries(now);
      layout_.clear();
      for (const LogBlockEntry& e : entries_) layout_.push_back(e.fetch_as);
      state_ = TelemetryState::starting;
      return send(Step::start, encode_log_start_block(config_.block_id, period_10ms_), 2, now);
    case Step::start:
      if (result != 0) return refused();
      state_ = TelemetryState::running;
      running_since_ = now;
      restart_at_.reset();
      return;
    case Step::toc_info:
    case Step::toc_item:
    case Step::stop:
      return;
  }
}

bool TelemetrySession::on_downlink(const DownlinkPacket& dp) {
  const CrtpPacket& p = dp.packet;
  if (p.port() != Port::log || p.channel() != kLogDataChannel) return false;
  const auto payload = p.payload();
  if (payload.empty() || payload[0] != config_.block_id) return false;
  if (!active_ || layout_.empty()) {
    ++stats_.ignored;
    return true;
  }
  auto data = decode_log_data(p);
  if (!data) {
    ++stats_.malformed;
    return true;
  }
  auto values = unpack_log_values(data->values.span(), layout_);
  if (!values) {
    ++stats_.malformed;
    return true;
  }
  if (!latest_) latest_.emplace();
  TelemetrySample& s = *latest_;
  s.received = dp.t;
  s.drone_ms = data->timestamp_ms;
  s.values = std::move(*values);
  const auto value = [&](std::size_t k) {
    const int i = known_index_[k];
    return i < 0 ? std::numeric_limits<double>::quiet_NaN() : s.values[static_cast<std::size_t>(i)];
  };
  s.position = {value(0), value(1), value(2)};
  s.velocity = {value(3), value(4), value(5)};
  ++stats_.samples;
  last_sample_ = dp.t;
  if (state_ == TelemetryState::running) {
    sampled_in_run_ = true;
    consecutive_failures_ = 0;
  }
  return true;
}

void TelemetrySession::tick(Nanos now) {
  last_now_ = now;
  // Results the owner never handed over: stale ones are forgotten, a current one fails.
  const Nanos give_up = request_budget() + kResultGrace;
  std::optional<Pending> lost;
  std::erase_if(pending_, [&](const Pending& p) {
    if (now - p.sent <= give_up) return false;
    if (active_ && p.generation == generation_ && !lost) lost = p;
    return true;
  });
  if (!active_) return;
  if (lost) {
    if (lost->step == Step::toc_item) cache_.release(lost->crc, lost->toc_id, owner_);
    return fail(now, describe(*lost) + ": no result from the link", false);
  }
  if (restart_at_) {
    if (now < *restart_at_) return;
    restart_at_.reset();
    ++stats_.retries;
    ++generation_;
    return begin(now);
  }
  if (state_ == TelemetryState::reading_toc) {
    // Waiting for items other sessions fetch (or for a free slot in the window).
    if (info_ && own_items_in_flight() < config_.toc_window) continue_toc(now);
    return;
  }
  if (state_ == TelemetryState::running) {
    const Nanos since = std::max(running_since_, last_sample_.value_or(running_since_));
    if (now - since <= watchdog()) return;
    ++stats_.restarts;
    const std::string what = "no log data for " + seconds_text(now - since);
    if (!sampled_in_run_) {
      // Started but never sent anything: a failure (with back-off), not a reboot.
      return fail(now, what + " since the block started", false);
    }
    last_error_ = what + ": starting over";
    cache_.release_all(owner_);
    ++generation_;
    begin(now);
  }
}

}  // namespace flockd::crtp
