#include "crtp/trajectory_upload.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "crtp/mem_codec.hpp"

namespace flockd::crtp {

std::string validate(const TrajectoryUploadConfig& c) {
  if (c.window == 0) return "window must be at least 1";
  if (!(c.max_requests_per_s > 0.0)) return "max_requests_per_s must be > 0";
  if (c.rewrites < 0) return "rewrites must be >= 0";
  if (c.request.attempts < 1) return "request.attempts must be at least 1";
  return {};
}

std::string_view to_string(UploadState s) {
  switch (s) {
    case UploadState::idle:
      return "idle";
    case UploadState::locating:
      return "locating";
    case UploadState::writing:
      return "writing";
    case UploadState::verifying:
      return "verifying";
    case UploadState::done:
      return "done";
    case UploadState::failed:
      return "failed";
  }
  return "?";
}

namespace {

constexpr std::size_t kEchoCount = 1;
constexpr std::size_t kEchoInfo = 2;
constexpr std::size_t kEchoAddressed = 5;  // id and address

std::string status_name(std::uint8_t s) {
  return s == kMemStatusIoError ? "EIO" : "status " + std::to_string(s);
}

}  // namespace

TrajectoryUpload::TrajectoryUpload(std::shared_ptr<CrazyflieLink> link,
                                   TrajectoryUploadConfig config)
    : link_(std::move(link)), config_(std::move(config)) {
  if (auto e = validate(config_); !e.empty())
    throw std::invalid_argument("trajectory upload: " + e);
}

TrajectoryUpload::~TrajectoryUpload() = default;

void TrajectoryUpload::start(std::uint32_t offset, std::vector<std::uint8_t> bytes, Nanos now) {
  ++generation_;
  error_.clear();
  progress_ = {};
  progress_.total_bytes = bytes.size();
  progress_.started = now;
  base_ = offset;
  bytes_ = std::move(bytes);
  to_write_.clear();
  to_read_.clear();
  for (std::size_t at = 0; at < bytes_.size(); at += kMemMaxWrite) {
    to_write_.push_back(
        {static_cast<std::uint32_t>(at), std::min(kMemMaxWrite, bytes_.size() - at)});
  }
  rewrites_.assign((bytes_.size() + kMemMaxRead - 1) / kMemMaxRead, 0);
  tokens_ = static_cast<double>(config_.window);
  last_refill_ = now;
  state_ = memory_id_ ? UploadState::writing : UploadState::locating;
  if (!memory_id_) {
    memory_count_ = 0;
    next_info_ = 0;
  }
  tick(now);
}

bool TrajectoryUpload::may_send(Nanos now) {
  // A token bucket: max_requests_per_s on average, bursts no larger than the window.
  tokens_ = std::min(static_cast<double>(config_.window),
                     tokens_ + to_seconds(now - last_refill_) * config_.max_requests_per_s);
  last_refill_ = now;
  if (tokens_ < 1.0) return false;
  tokens_ -= 1.0;
  return true;
}

std::size_t TrajectoryUpload::in_flight() const {
  return static_cast<std::size_t>(
      std::count_if(pending_.begin(), pending_.end(),
                    [this](const Pending& p) { return p.generation == generation_; }));
}

void TrajectoryUpload::send(Step step, const CrtpPacket& packet, std::size_t echo,
                            std::uint32_t offset, std::size_t length, Nanos now) {
  Pending p;
  p.id = link_->request(packet, ExpectedReply::echoing(packet, echo), config_.request);
  p.step = step;
  p.offset = offset;
  p.length = length;
  p.generation = generation_;
  p.sent = now;
  pending_.push_back(p);
  ++progress_.requests;
}

void TrajectoryUpload::tick(Nanos now) {
  if (state_ == UploadState::idle || done() || failed()) return;
  if (state_ == UploadState::locating) {
    if (in_flight() > 0 || !may_send(now)) return;
    if (memory_count_ == 0) {
      send(Step::count, encode_mem_count_request(), kEchoCount, 0, 0, now);
    } else {
      send(Step::info, encode_mem_info_request(next_info_), kEchoInfo, next_info_, 0, now);
    }
    return;
  }
  while (in_flight() < config_.window && (!to_write_.empty() || !to_read_.empty())) {
    if (!may_send(now)) return;
    if (!to_write_.empty()) {
      const Range r = to_write_.front();
      to_write_.pop_front();
      const auto data = std::span(bytes_).subspan(r.offset, r.length);
      const auto packet = encode_mem_write_request(
          {*memory_id_, base_ + r.offset, *SmallBytes<kMemMaxWrite>::from(data)});
      send(Step::write, packet.value(), kEchoAddressed, r.offset, r.length, now);
    } else {
      const Range r = to_read_.front();
      to_read_.pop_front();
      const auto packet = encode_mem_read_request(
          {*memory_id_, base_ + r.offset, static_cast<std::uint8_t>(r.length)});
      send(Step::read, packet.value(), kEchoAddressed, r.offset, r.length, now);
    }
  }
  next_stage(now);
}

void TrajectoryUpload::next_stage(Nanos now) {
  if (in_flight() > 0 || !to_write_.empty() || !to_read_.empty()) return;
  if (state_ == UploadState::writing && config_.verify) {
    state_ = UploadState::verifying;
    for (std::size_t at = 0; at < bytes_.size(); at += kMemMaxRead) {
      to_read_.push_back(
          {static_cast<std::uint32_t>(at), std::min(kMemMaxRead, bytes_.size() - at)});
    }
    tick(now);
    return;
  }
  state_ = UploadState::done;
  progress_.finished = now;
}

void TrajectoryUpload::fail(std::string why, Nanos now) {
  state_ = UploadState::failed;
  error_ = std::move(why);
  progress_.finished = now;
  ++generation_;  // what is still in flight is no longer the upload's
}

bool TrajectoryUpload::on_result(const RequestResult& r, Nanos now) {
  const auto it = std::find_if(pending_.begin(), pending_.end(),
                               [&r](const Pending& p) { return p.id == r.id; });
  if (it == pending_.end()) return false;
  const Pending p = *it;
  pending_.erase(it);
  if (p.generation != generation_) return true;  // an upload since dropped
  progress_.attempts += static_cast<std::uint64_t>(std::max(0, r.attempts));
  if (!r.outcome || !r.outcome.value()) {
    const char* what = p.step == Step::count   ? "memory count"
                       : p.step == Step::info  ? "memory info"
                       : p.step == Step::write ? "memory write"
                                               : "memory read";
    fail(std::string(what) + " at address " + std::to_string(base_ + p.offset) + ": " +
             (r.outcome ? std::string("no reply") : why_no_reply(p.sent, r)),
         now);
    return true;
  }
  const CrtpPacket& reply = *r.outcome.value();
  switch (p.step) {
    case Step::count:
      on_count(reply, now);
      break;
    case Step::info:
      on_info(reply, static_cast<std::uint8_t>(p.offset), now);
      break;
    case Step::write:
      on_write(reply, p, now);
      break;
    case Step::read:
      on_read(reply, p, now);
      break;
  }
  if (!failed()) tick(now);
  return true;
}

void TrajectoryUpload::on_count(const CrtpPacket& reply, Nanos now) {
  const auto n = decode_mem_count_reply(reply);
  if (!n) return fail(n.error(), now);
  if (*n == 0) return fail("the drone has no memories", now);
  memory_count_ = *n;
  next_info_ = 0;
}

void TrajectoryUpload::on_info(const CrtpPacket& reply, std::uint8_t id, Nanos now) {
  const auto info = decode_mem_info_reply(reply);
  if (!info) return fail(info.error(), now);
  if (info->info && info->info->type == MemType::trajectory) {
    const std::uint64_t end = std::uint64_t{base_} + bytes_.size();
    if (end > info->info->size) {
      return fail("the upload ends at byte " + std::to_string(end) + ", past the " +
                      std::to_string(info->info->size) + " bytes of the trajectory memory",
                  now);
    }
    memory_id_ = id;
    state_ = UploadState::writing;
    return;
  }
  if (++next_info_ >= memory_count_) {
    fail("no trajectory memory among the drone's " + std::to_string(memory_count_) + " memories",
         now);
  }
}

void TrajectoryUpload::on_write(const CrtpPacket& reply, const Pending& p, Nanos now) {
  const auto w = decode_mem_write_reply(reply);
  if (!w) return fail(w.error(), now);
  if (w->status != kMemStatusOk) {
    return fail("the drone refused " + std::to_string(p.length) + " bytes at address " +
                    std::to_string(base_ + p.offset) + ": " + status_name(w->status),
                now);
  }
  progress_.written_bytes = std::min(progress_.total_bytes, progress_.written_bytes + p.length);
  // A rewrite while verifying is read again.
  if (state_ == UploadState::verifying) to_read_.push_back({p.offset, p.length});
}

void TrajectoryUpload::on_read(const CrtpPacket& reply, const Pending& p, Nanos now) {
  const auto rd = decode_mem_read_reply(reply);
  if (!rd) return fail(rd.error(), now);
  if (rd->status != kMemStatusOk) {
    return fail("the drone refused to read " + std::to_string(p.length) + " bytes at address " +
                    std::to_string(base_ + p.offset) + ": " + status_name(rd->status),
                now);
  }
  const auto got = rd->data.span();
  const auto want = std::span(bytes_).subspan(p.offset, p.length);
  if (got.size() == want.size() && std::equal(got.begin(), got.end(), want.begin())) {
    progress_.verified_bytes += p.length;
    return;
  }
  int& n = rewrites_[p.offset / kMemMaxRead];
  if (++n > config_.rewrites) {
    return fail("address " + std::to_string(base_ + p.offset) + " reads back different after " +
                    std::to_string(config_.rewrites) + " rewrites",
                now);
  }
  ++progress_.rewritten_ranges;
  to_write_.push_back({p.offset, p.length});
}

}  // namespace flockd::crtp
