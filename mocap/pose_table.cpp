#include "mocap/pose_table.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flockd::mocap {

std::string_view to_string(TrackingState s) {
  switch (s) {
    case TrackingState::never:
      return "never";
    case TrackingState::tracked:
      return "tracked";
    case TrackingState::stale:
      return "stale";
    case TrackingState::lost:
      return "lost";
  }
  return "?";
}

std::string validate(const PoseTableConfig& c) {
  if (c.max_age <= Nanos{0}) return "max_age must be positive";
  if (c.lost_after < c.max_age) return "lost_after must be at least max_age";
  if (!(c.max_speed > 0.0) || !std::isfinite(c.max_speed)) return "max_speed must be positive";
  if (!(c.jump_slack >= 0.0) || !std::isfinite(c.jump_slack)) return "jump_slack must be >= 0";
  if (c.reacquire_after < 1) return "reacquire_after must be at least 1";
  return {};
}

PoseTable::PoseTable(std::vector<std::string> bodies, PoseTableConfig config) : config_(config) {
  if (auto e = validate(config_); !e.empty()) throw std::invalid_argument("pose table: " + e);
  bodies_.reserve(bodies.size());
  for (auto& n : bodies) {
    Body b;
    b.name = std::move(n);
    bodies_.push_back(std::move(b));
  }
}

std::optional<std::size_t> PoseTable::index(std::string_view name) const {
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    if (bodies_[i].name == name) return i;
  }
  return std::nullopt;
}

bool PoseTable::take(Body& b, const BodyPose& p, Nanos exposure, Nanos received,
                     std::uint64_t sequence) {
  if (!p.tracked) {
    ++b.stats.untracked;
    return false;
  }
  if (b.pose && exposure <= b.pose->exposure) return false;  // late or repeated: keep the newer
  if (b.pose && exposure - b.pose->exposure < config_.lost_after) {
    const double dt = to_seconds(exposure - b.pose->exposure);
    const double jump = (p.position - b.pose->position).norm();
    if (jump > config_.max_speed * dt + config_.jump_slack) {
      ++b.stats.outliers;
      if (++b.outliers_in_row < config_.reacquire_after) return false;
      ++b.stats.reacquired;  // consistently elsewhere: the old place was the wrong one
    }
  }
  b.outliers_in_row = 0;
  b.pose = TrackedPose{p.position, p.attitude, exposure, received, sequence};
  ++b.stats.poses;
  b.receipts[b.next_receipt] = received;
  b.next_receipt = (b.next_receipt + 1) % kRateWindow;
  b.receipts_kept = std::min(b.receipts_kept + 1, kRateWindow);
  return true;
}

std::size_t PoseTable::ingest(const PoseFrame& frame, Nanos received) {
  const Nanos exposure = received - std::chrono::microseconds(frame.latency_us);
  std::size_t taken = 0;
  for (const auto& p : frame.bodies) {
    auto i = index(p.name);
    if (!i) {
      ++unknown_;
      continue;
    }
    taken += take(bodies_[*i], p, exposure, received, frame.sequence);
  }
  return taken;
}

std::optional<TrackedPose> PoseTable::fresh(std::size_t body, Nanos now) const {
  const auto& p = bodies_[body].pose;
  if (!p || now - p->exposure > config_.max_age) return std::nullopt;
  return p;
}

std::optional<Nanos> PoseTable::age(std::size_t body, Nanos now) const {
  const auto& p = bodies_[body].pose;
  if (!p) return std::nullopt;
  return now - p->exposure;
}

TrackingState PoseTable::state(std::size_t body, Nanos now) const {
  const auto a = age(body, now);
  if (!a) return TrackingState::never;
  if (*a <= config_.max_age) return TrackingState::tracked;
  if (*a < config_.lost_after) return TrackingState::stale;
  return TrackingState::lost;
}

double PoseTable::rate_hz(std::size_t body, Nanos now) const {
  const Body& b = bodies_[body];
  std::size_t n = 0;
  for (std::size_t k = 0; k < b.receipts_kept; ++k) {
    if (now - b.receipts[k] <= std::chrono::seconds(1)) ++n;
  }
  return static_cast<double>(n);
}

}  // namespace flockd::mocap
