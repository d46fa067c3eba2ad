#include "crtp/param_session.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <unordered_set>
#include <variant>

namespace flockd::crtp {
namespace {

using namespace std::chrono_literals;

// A result the owner has not handed over this long after the link should have given up on
// it is taken as lost, as in TelemetrySession.
constexpr Nanos kResultGrace = 1s;
// The firmware's answer to a write or read of an id it does not have (param_logic.c).
constexpr std::uint8_t kEnoent = 2;

// The shortest text that reads back as the same number (300, 0.001, 1e+39).
template <class F>
std::string shortest(F v) {
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::string("?");
}

std::string number_text(double v) {
  return shortest(v);
}

template <class T>
Result<ParamValue> whole(ParamType type, double v) {
  if (std::trunc(v) != v) {
    return unexpected(number_text(v) + " is not a whole number (the parameter is " +
                      std::string(to_string(type)) + ")");
  }
  // As doubles, the upper ends of int64 and uint64 round up to 2^63 and 2^64, which the
  // types cannot hold.
  const double lo = static_cast<double>(std::numeric_limits<T>::min());
  const double hi = static_cast<double>(std::numeric_limits<T>::max());
  if (v < lo || v > hi || (v == hi && sizeof(T) == 8)) {
    return unexpected(number_text(v) + " is out of range for " + std::string(to_string(type)) +
                      " [" + std::to_string(std::numeric_limits<T>::min()) + ", " +
                      std::to_string(std::numeric_limits<T>::max()) + "]");
  }
  return ParamValue{static_cast<T>(v)};
}

}  // namespace

std::string validate(const ParamSessionConfig& c) {
  std::unordered_set<std::string_view> seen;
  for (const auto& s : c.settings) {
    const auto dot = s.name.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == s.name.size()) {
      return "parameter \"" + s.name + "\" is not group.name";
    }
    if (!seen.insert(s.name).second) return "parameter " + s.name + " is listed twice";
    if (!std::isfinite(s.value)) return "parameter " + s.name + ": not a finite number";
  }
  if (c.request.timeout <= Nanos(0) || c.request.attempts < 1) {
    return "request timeout must be positive and attempts at least 1";
  }
  if (c.retry_after <= Nanos(0)) return "retry_after must be positive";
  if (c.toc_window < 1) return "toc_window must be at least 1";
  return {};
}

Result<ParamValue> to_param_value(ParamType type, double v) {
  switch (type) {
    case ParamType::int8:
      return whole<std::int8_t>(type, v);
    case ParamType::int16:
      return whole<std::int16_t>(type, v);
    case ParamType::int32:
      return whole<std::int32_t>(type, v);
    case ParamType::int64:
      return whole<std::int64_t>(type, v);
    case ParamType::uint8:
      return whole<std::uint8_t>(type, v);
    case ParamType::uint16:
      return whole<std::uint16_t>(type, v);
    case ParamType::uint32:
      return whole<std::uint32_t>(type, v);
    case ParamType::uint64:
      return whole<std::uint64_t>(type, v);
    case ParamType::float32:
      if (std::abs(v) > std::numeric_limits<float>::max()) {
        return unexpected(number_text(v) + " is out of range for float32");
      }
      return ParamValue{static_cast<float>(v)};
    case ParamType::float64:
      return ParamValue{v};
    case ParamType::fp16:
      break;
  }
  return unexpected(std::string("an fp16 parameter: flockd does not write fp16"));
}

double to_double(const ParamValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

std::string format_param_value(const ParamValue& v) {
  return std::visit(
      [](auto x) -> std::string {
        using T = decltype(x);
        if constexpr (std::is_floating_point_v<T>) {
          return shortest(x);
        } else if constexpr (std::is_signed_v<T>) {
          return std::to_string(static_cast<long long>(x));
        } else {
          return std::to_string(static_cast<unsigned long long>(x));
        }
      },
      v);
}

std::string_view to_string(ParamSessionState s) {
  switch (s) {
    case ParamSessionState::idle:
      return "idle";
    case ParamSessionState::reading_toc:
      return "reading_toc";
    case ParamSessionState::writing:
      return "writing";
    case ParamSessionState::reading_back:
      return "reading_back";
    case ParamSessionState::verified:
      return "verified";
    case ParamSessionState::refused:
      return "refused";
  }
  return "?";
}

ParamSession::ParamSession(std::shared_ptr<CrazyflieLink> link, ParamSessionConfig config,
                           TocCache& cache)
    : link_(std::move(link)), config_(std::move(config)), cache_(cache), owner_(cache.new_owner()) {
  if (!link_) throw std::invalid_argument("params: no link");
  if (std::string e = validate(config_); !e.empty()) {
    throw std::invalid_argument("params " + link_->name() + ": " + e);
  }
  for (const auto& s : config_.settings) {
    ParamCheck c;
    c.name = s.name;
    c.requested = s.value;
    checks_.push_back(std::move(c));
  }
}

ParamSession::~ParamSession() {
  cache_.release_all(owner_);
}

Nanos ParamSession::request_budget() const {
  return config_.request.timeout * (config_.request.attempts + 1);
}

std::size_t ParamSession::own_items_in_flight() const {
  return static_cast<std::size_t>(std::count_if(
      pending_.begin(), pending_.end(),
      [&](const Pending& p) { return p.step == Step::toc_item && p.generation == generation_; }));
}

void ParamSession::start(Nanos now) {
  if (state_ == ParamSessionState::refused) return;
  restart_at_.reset();
  begin(now);
}

void ParamSession::begin(Nanos now) {
  cache_.release_all(owner_);
  ++generation_;
  info_.reset();
  current_ = 0;
  for (auto& c : checks_) {
    c.type.reset();
    c.written.reset();
    c.read_back.reset();
    c.verified = false;
  }
  if (config_.settings.empty()) {
    state_ = ParamSessionState::verified;
    return;
  }
  state_ = ParamSessionState::reading_toc;
  send(Step::toc_info, encode_toc_info_request(TocKind::param), 1, now);
}

void ParamSession::send(Step step, const CrtpPacket& packet, std::size_t echo, Nanos now,
                        std::uint16_t toc_id) {
  pending_.push_back(send_session_request(*link_, config_.request, step, packet, echo, now, toc_id,
                                          info_ ? info_->crc : 0, generation_));
}

void ParamSession::refuse(std::string reason) {
  state_ = ParamSessionState::refused;
  error_ = std::move(reason);
  restart_at_.reset();
  ++generation_;
  cache_.release_all(owner_);
}

void ParamSession::retry_later(Nanos now, std::string reason) {
  state_ = ParamSessionState::idle;
  error_ = std::move(reason);
  ++generation_;
  cache_.release_all(owner_);
  restart_at_ = now + config_.retry_after;
}

bool ParamSession::on_result(const RequestResult& r, Nanos now) {
  const auto it = std::find_if(pending_.begin(), pending_.end(),
                               [&](const Pending& p) { return p.id == r.id; });
  if (it == pending_.end()) return false;
  const Pending p = *it;
  pending_.erase(it);
  const bool current = p.generation == generation_ && !done();
  if (p.step == Step::toc_item) {
    const bool ok = r.outcome && r.outcome->has_value();
    if (ok) {
      auto item = decode_toc_item_reply(TocKind::param, **r.outcome);
      if (item && item->has_value() && (*item)->id == p.toc_id) {
        cache_.put(p.crc, **item);
      } else {
        cache_.put(p.crc, TocItem{p.toc_id, 0, {}, {}});  // unusable: never asked again
      }
    }
    cache_.release(p.crc, p.toc_id, owner_);
    if (!current) return true;
    if (!ok) {
      retry_later(now,
                  "param TOC item " + std::to_string(p.toc_id) + ": " + why_no_reply(p.sent, r));
      return true;
    }
    continue_toc(now);
    return true;
  }
  if (!current) return true;
  if (!r.outcome || !r.outcome->has_value()) {
    const std::string what = p.step == Step::toc_info ? std::string("param TOC info")
                             : p.step == Step::write
                                 ? config_.settings[current_].name + ": write"
                                 : config_.settings[current_].name + ": read back";
    retry_later(now, what + ": " + why_no_reply(p.sent, r));
    return true;
  }
  const CrtpPacket& reply = **r.outcome;
  switch (p.step) {
    case Step::toc_info: {
      auto info = decode_toc_info_reply(TocKind::param, reply);
      if (!info) {
        retry_later(now, "param TOC info: " + info.error());
        return true;
      }
      info_ = *info;
      cache_.prepare(info_->crc, info_->count);
      continue_toc(now);
      break;
    }
    case Step::write:
      on_write_echo(reply, now);
      break;
    case Step::read:
      on_read_back(reply, now);
      break;
    case Step::toc_item:
      break;
  }
  return true;
}

void ParamSession::continue_toc(Nanos now) {
  if (!info_ || state_ != ParamSessionState::reading_toc) return;
  const std::uint32_t crc = info_->crc;
  std::string missing;
  for (const auto& s : config_.settings) {
    if (!cache_.find(crc, s.name)) missing += (missing.empty() ? "" : ", ") + s.name;
  }
  if (missing.empty()) {
    state_ = ParamSessionState::writing;
    return write_next(now);
  }
  if (cache_.complete(crc)) {
    return refuse("the drone's param TOC has no " + missing + " (" + std::to_string(info_->count) +
                  " parameters)");
  }
  while (own_items_in_flight() < config_.toc_window) {
    const auto id = cache_.claim_next(crc, owner_, now, now + request_budget());
    if (!id) break;
    send(Step::toc_item, encode_toc_item_request(TocKind::param, *id), 3, now, *id);
  }
}

void ParamSession::write_next(Nanos now) {
  if (current_ == config_.settings.size()) {
    state_ = ParamSessionState::verified;
    error_.clear();
    return;
  }
  const ParamSetting& s = config_.settings[current_];
  ParamCheck& c = checks_[current_];
  const TocItem item = *cache_.find(info_->crc, s.name);
  auto type = param_type_info(item.type);
  if (!type) return refuse(s.name + ": " + type.error());
  c.type = type->type;
  if (type->read_only) return refuse(s.name + ": read-only on the drone");
  auto value = to_param_value(type->type, s.value);
  if (!value) return refuse(s.name + ": " + value.error());
  c.written = *value;
  state_ = ParamSessionState::writing;
  send(Step::write, encode_param_write(item.id, *value), 2, now);
}

void ParamSession::on_write_echo(const CrtpPacket& reply, Nanos now) {
  const ParamCheck& c = checks_[current_];
  const std::size_t size = param_type_size(*c.type);
  // [id, 2] is also the echo of a one-byte write of 2: ENOENT only when the size differs.
  if (reply.size() == 3 && size != 1 && reply.payload()[2] == kEnoent) {
    return refuse(c.name + ": the drone answered the write with ENOENT (no such id)");
  }
  if (reply.size() != 2 + size) {
    return refuse(c.name + ": the write's echo has " + std::to_string(reply.size()) +
                  " bytes, expected " + std::to_string(2 + size));
  }
  const std::uint16_t id = cache_.find(info_->crc, c.name)->id;
  state_ = ParamSessionState::reading_back;
  send(Step::read, encode_param_read_request(id), 2, now);
}

void ParamSession::on_read_back(const CrtpPacket& reply, Nanos now) {
  ParamCheck& c = checks_[current_];
  auto r = decode_param_read_reply(reply);
  if (!r) return refuse(c.name + ": read back: " + r.error());
  if (r->status != 0) {
    return refuse(c.name + ": read back: the drone answered errno " + std::to_string(r->status));
  }
  auto got = decode_param_value(*c.type, r->value.span());
  if (!got) return refuse(c.name + ": read back: " + got.error());
  c.read_back = *got;
  const bool same = encode_param_value(*c.written) == encode_param_value(*got);
  const bool auto_select = to_double(*c.written) == 0.0 &&
                           std::find(config_.auto_select.begin(), config_.auto_select.end(),
                                     c.name) != config_.auto_select.end();
  const bool trigger =
      to_double(*got) == 0.0 &&
      std::find(config_.triggers.begin(), config_.triggers.end(), c.name) != config_.triggers.end();
  if (!same && !auto_select && !trigger) {
    return refuse(c.name + ": wrote " + format_param_value(*c.written) + ", read back " +
                  format_param_value(*got));
  }
  c.verified = true;
  ++current_;
  write_next(now);
}

void ParamSession::tick(Nanos now) {
  const Nanos give_up = request_budget() + kResultGrace;
  bool lost = false;
  std::erase_if(pending_, [&](const Pending& p) {
    if (now - p.sent <= give_up) return false;
    if (p.step == Step::toc_item) cache_.release(p.crc, p.toc_id, owner_);
    lost = lost || (p.generation == generation_ && !done());
    return true;
  });
  if (done()) return;
  if (lost) return retry_later(now, "no result from the link");
  if (restart_at_) {
    if (now < *restart_at_) return;
    restart_at_.reset();
    return begin(now);
  }
  // Waiting for items other sessions fetch, or for a free slot in the window.
  if (state_ == ParamSessionState::reading_toc && info_) continue_toc(now);
}

}  // namespace flockd::crtp
