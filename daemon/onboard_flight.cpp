#include "daemon/onboard_flight.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "crtp/high_level_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "formation/references.hpp"
#include "formation/se3.hpp"

namespace flockd::daemon {

using nlohmann::json;

std::string_view to_string(OnboardState s) {
  switch (s) {
    case OnboardState::streaming:
      return "streaming";
    case OnboardState::compiling:
      return "compiling";
    case OnboardState::uploading:
      return "uploading";
    case OnboardState::defining:
      return "defining";
    case OnboardState::ready:
      return "ready";
    case OnboardState::confirming:
      return "confirming";
    case OnboardState::handing_over:
      return "handing_over";
    case OnboardState::onboard:
      return "onboard";
  }
  return "?";
}

namespace {

constexpr double kSampleStep_s = 0.01;
constexpr std::size_t kCompilesPerTick = 2;
// Two copies: a drone that misses both is streamed instead (the confirmation finds it);
// more would widen the window a drone can start in (it starts at the last copy it hears).
constexpr int kStartCopies = 2;
// The start's copies are on the air within 2 ms of t0; the question whether it was heard
// goes after them and after the supervisor has looked: its info bits are updated at 25 Hz
// (supervisor.c, supervisorUpdate at RATE_SUPERVISOR -> updateLogData), so an answer within
// 40 ms of the start can still say "no plan". A "no" is asked again until kConfirmWithin_s.
constexpr double kConfirmAfter_s = 0.045;
constexpr double kConfirmWithin_s = 0.2;
constexpr double kDivergence_m = 0.02;
constexpr std::array<double, 4> kLookahead_s{0.0, 0.25, 0.5, 1.0};
constexpr double kDivergence_rad = 3.0 * formation::kPi / 180.0;
constexpr double kMinWindow_s = 1.0;
constexpr int kFirstSupervisorQueryProtocol = 12;

trajectory::ReferencePoint point_of(const formation::Reference& r) {
  trajectory::ReferencePoint p;
  p.position = r.position;
  p.velocity = r.velocity;
  p.acceleration = r.acceleration;
  p.yaw = r.yaw;
  p.yaw_rate = r.yaw_rate;
  return p;
}

}  // namespace

OnboardFlight::OnboardFlight(const config::StreamConfig& stream, std::size_t drones)
    : cfg_(stream), drones_(drones) {}

void OnboardFlight::event(double t, std::string kind, const std::string& drone, json fields) {
  json e = {{"t", t}, {"kind", std::move(kind)}};
  if (!drone.empty()) e["drone"] = drone;
  for (auto& [k, v] : fields.items()) e[k] = v;
  events_.push_back(std::move(e));
}

void OnboardFlight::prepare(double t, double t0, const Mission& future,
                            std::vector<OnboardMember> members) {
  phase_ = Phase::preparing;
  t0_ = t0;
  id_ = static_cast<std::uint8_t>(1 + flights_++ % 9);
  const auto& clock = future.vc_clock();
  window_s_ = std::max(0.0, clock.trajectory().duration() - clock.tau(t0));
  future_.emplace(future);  // Mission copies, but does not assign (its config is const)
  vc_.clear();
  const auto n = static_cast<std::size_t>(std::llround(window_s_ / kSampleStep_s));
  for (std::size_t k = 0; k <= n; ++k) {
    vc_.push_back(future.vc(t0 + static_cast<double>(k) * kSampleStep_s));
  }
  for (auto& d : drones_) d = Drone{};
  std::size_t eligible = 0;
  for (auto& m : members) {
    Drone& d = drones_.at(m.drone);
    d.m = m;
    if (!m.protocol_version || *m.protocol_version < kFirstSupervisorQueryProtocol) {
      d.state = OnboardState::streaming;
      d.why = m.protocol_version ? "protocol " + std::to_string(*m.protocol_version) +
                                       ": no supervisor query to confirm its start (needs 12)"
                                 : "its protocol version is not known";
      event(t, "onboard_fallback", m.name, {{"why", d.why}});
      continue;
    }
    d.state = OnboardState::compiling;
    ++eligible;
  }
  event(t, "onboard_prepare", "",
        {{"start_t", t0},
         {"duration_s", window_s_},
         {"members", members.size()},
         {"eligible", eligible},
         {"trajectory_id", id_}});
  spdlog::info("onboard: {} of {} members compile and upload a {:.1f} s flight, start at {:.2f}",
               eligible, members.size(), window_s_, t0);
}

bool firmware_reads_compressed_yaw(const std::optional<std::string>& firmware_tag) {
  if (!firmware_tag) return false;
  const auto tag = crtp::parse_firmware_tag(*firmware_tag);
  if (!tag) return false;
  constexpr int kFixed = 2026 * 12 + 8;  // 2026.08-rc1 is the first tag with 7ce8c762
  return tag->year * 12 + tag->month >= kFixed;
}

void OnboardFlight::compile(Drone& d) {
  using trajectory::TrajectoryFormat;
  // Its reference every 10 ms, from the mission as it will be.
  std::vector<trajectory::ReferencePoint> samples;
  samples.reserve(vc_.size());
  for (std::size_t k = 0; k < vc_.size(); ++k) {
    const double t = t0_ + static_cast<double>(k) * kSampleStep_s;
    samples.push_back(
        point_of(formation::reference_for(vc_[k], future_->predicted_member_slot(d.m.member, t))));
  }
  trajectory::CompileOptions o;
  bool yaw_zero = std::all_of(samples.begin(), samples.end(), [](const auto& p) {
    return std::abs(formation::wrap_angle(p.yaw)) < formation::deg2rad(0.05);
  });
  o.compressed_yaw = firmware_reads_compressed_yaw(d.m.firmware_version);
  o.format = cfg_.onboard_format == config::OnboardFormat::poly4d ? TrajectoryFormat::poly4d
             : cfg_.onboard_format == config::OnboardFormat::compressed
                 ? TrajectoryFormat::compressed
             : yaw_zero || o.compressed_yaw ? TrajectoryFormat::compressed
                                            : TrajectoryFormat::poly4d;
  std::size_t n = samples.size();
  while (true) {
    auto c = trajectory::compile_samples(std::span(samples).first(n), kSampleStep_s, o);
    if (c) {
      d.compiled = std::move(*c);
      break;
    }
    // Longer than the memory holds: a shorter flight onboard, the rest streamed.
    const bool too_long = c.error().find("this upload may use") != std::string::npos;
    const double now_s = static_cast<double>(n - 1) * kSampleStep_s;
    if (!too_long || now_s / 2 < kMinWindow_s) {
      d.why = c.error();
      return;
    }
    n = (n - 1) / 2 + 1;
  }
  auto plays = trajectory::decoded_trajectory(*d.compiled);
  if (!plays) {
    d.compiled.reset();
    d.why = "compile: " + plays.error();
    return;
  }
  d.plays = std::move(*plays);
}

void OnboardFlight::tick(double t, Nanos now) {
  if (phase_ == Phase::off) return;
  std::size_t compiled = 0;
  for (auto& d : drones_) {
    switch (d.state) {
      case OnboardState::compiling: {
        if (phase_ != Phase::preparing || compiled >= kCompilesPerTick) break;
        ++compiled;
        compile(d);
        if (!d.compiled) {
          fall_back(t, d, d.why);  // the compiler's error says "compile: ..."
          break;
        }
        const auto& rep = d.compiled->report;
        event(t, "onboard_compiled", d.m.name,
              {{"format", std::string(trajectory::to_string(d.compiled->format))},
               {"bytes", rep.bytes},
               {"pieces", rep.pieces},
               {"duration_s", rep.duration_s},
               {"max_position_error_m", rep.max_position_error_m},
               {"max_velocity_error_m_s", rep.max_velocity_error_m_s},
               {"max_yaw_error_rad", rep.max_yaw_error_rad}});
        d.upload =
            std::make_unique<crtp::TrajectoryUpload>(d.m.link, crtp::TrajectoryUploadConfig{});
        d.upload->start(0, d.compiled->bytes, now);
        d.state = OnboardState::uploading;
        break;
      }
      case OnboardState::uploading:
        d.upload->tick(now);
        if (d.upload->failed()) {
          fall_back(t, d, "upload: " + d.upload->error());
        } else if (d.upload->done()) {
          const auto& p = d.upload->progress();
          d.upload_s = to_seconds(p.finished.value_or(now) - p.started);
          d.upload_air_s = static_cast<double>(p.attempts) * d.m.exchange_air_s;
          crtp::HlDefineTrajectory def;
          def.trajectory_id = id_;
          def.type = d.compiled->format == trajectory::TrajectoryFormat::compressed
                         ? crtp::TrajectoryType::poly4d_compressed
                         : crtp::TrajectoryType::poly4d;
          def.offset = 0;
          def.n_pieces = d.compiled->n_pieces;
          const auto packet = crtp::encode_hl_define_trajectory(def);
          d.request = d.m.link->request(packet, crtp::ExpectedReply::echoing(packet, 2));
          d.state = OnboardState::defining;
        }
        break;
      case OnboardState::confirming:
        if (d.request == 0 && t >= t0_ + kConfirmAfter_s) {
          const auto q =
              crtp::encode_supervisor_info_request(crtp::SupervisorInfo::hl_control_active);
          const std::uint8_t code =
              static_cast<std::uint8_t>(crtp::SupervisorInfo::hl_control_active) |
              crtp::kSupervisorResponseBit;
          d.request = d.m.link->request(
              q, crtp::ExpectedReply::on(crtp::Port::supervisor, crtp::kSupervisorInfoChannel,
                                         std::span(&code, 1)));
        }
        break;
      default:
        break;
    }
  }
}

void OnboardFlight::start(double t, const std::vector<crtp::RadioScheduler*>& radios) {
  if (phase_ != Phase::preparing) return;
  phase_ = Phase::flying;
  // The trajectories are functions of the time since their start, and so is the VC the
  // station starts now: both count from this tick, not from the planned t0.
  t0_ = t;
  std::size_t starting = 0;
  for (auto& d : drones_) {
    if (d.state == OnboardState::ready) {
      d.m.link->clear_setpoint();  // from now on its last setpoint holds; nothing else comes
      d.state = OnboardState::confirming;
      d.request = 0;
      ++starting;
    } else if (d.state != OnboardState::streaming) {
      fall_back(t, d,
                std::string("not ready at the start (") + std::string(to_string(d.state)) + ")");
    }
  }
  if (starting > 0) {
    crtp::HlStartTrajectory s;
    s.trajectory_id = id_;
    crtp::BroadcastOptions bo;
    bo.repeats = kStartCopies;
    bo.spacing = Nanos{0};  // back to back: both within about 1.5 ms on a dongle
    const auto packet = crtp::encode_hl_start_trajectory(s).value();
    for (auto* r : radios) r->broadcast(packet, bo);
  }
  event(t, "onboard_start", "", {{"starting", starting}, {"trajectory_id", id_}});
}

void OnboardFlight::cancel(double t, const std::string& why) {
  if (phase_ == Phase::off) return;
  for (auto& d : drones_) {
    if (d.state != OnboardState::streaming) fall_back(t, d, why);
  }
  phase_ = Phase::off;
}

void OnboardFlight::fall_back(double t, Drone& d, std::string why) {
  const OnboardState was = d.state;
  d.state = OnboardState::streaming;
  d.why = std::move(why);
  d.request = 0;
  if (d.upload && !d.upload->done()) d.upload.reset();
  spdlog::warn("{}: streamed ({}: {})", d.m.name, to_string(was), d.why);
  event(t, "onboard_fallback", d.m.name, {{"was", std::string(to_string(was))}, {"why", d.why}});
}

bool OnboardFlight::on_result(std::size_t i, const crtp::RequestResult& r, double t, Nanos now) {
  if (i >= drones_.size()) return false;
  Drone& d = drones_[i];
  if (d.upload && d.state == OnboardState::uploading && d.upload->on_result(r, now)) return true;
  if (d.request == 0 || r.id != d.request) return false;
  d.request = 0;
  const bool replied = r.outcome.has_value() && r.outcome.value().has_value();
  switch (d.state) {
    case OnboardState::defining: {
      const auto reply = replied ? crtp::decode_hl_reply(*r.outcome.value())
                                 : Result<crtp::HlReply>(unexpected(std::string("no reply")));
      if (!reply || reply->result != 0) {
        fall_back(t, d,
                  reply ? "define_trajectory refused: result " + std::to_string(reply->result)
                        : "define_trajectory: " + reply.error());
        break;
      }
      d.state = OnboardState::ready;
      event(t, "onboard_ready", d.m.name,
            {{"upload_s", d.upload_s},
             {"upload_air_ms_estimated", d.upload_air_s * 1000.0},
             // The measure: air a drone per 10 s of the flight it uploads.
             {"upload_air_ms_per_10s",
              d.upload_air_s * 1000.0 * 10.0 / std::max(d.compiled->report.duration_s, 1e-3)},
             {"requests", d.upload->progress().requests}});
      break;
    }
    case OnboardState::confirming: {
      const auto reply =
          replied ? crtp::decode_supervisor_info_reply(*r.outcome.value())
                  : Result<crtp::SupervisorInfoReply>(unexpected(std::string("no reply")));
      if (!reply) {
        fall_back(t, d, "its start could not be confirmed: " + reply.error());
      } else if (reply->value == 0 && t < t0_ + kConfirmWithin_s) {
        d.request = 0;  // asked again next tick: the bits may predate the start
      } else if (reply->value == 0) {
        fall_back(t, d,
                  fmt::format("it did not start (its planner follows no plan {:.0f} ms after "
                              "the start)",
                              (t - t0_) * 1000.0));
      } else {
        d.request = d.m.link->command(crtp::encode_notify_setpoints_stop());
        d.state = OnboardState::handing_over;
      }
      break;
    }
    case OnboardState::handing_over:
      if (!r.outcome) {
        fall_back(t, d, "notify-setpoints-stop not acked");
      } else {
        d.state = OnboardState::onboard;
        d.onboard_t = t;
        event(t, "onboard_flying", d.m.name, {{"after_start_s", t - t0_}});
      }
      break;
    default:
      break;
  }
  return true;
}

void OnboardFlight::check(double t, const Mission& m) {
  if (phase_ != Phase::flying) return;
  // The VC ahead, once for every member.
  std::array<formation::VcState, kLookahead_s.size()> vc_ahead;
  for (std::size_t j = 1; j < kLookahead_s.size(); ++j) vc_ahead[j] = m.vc(t + kLookahead_s[j]);
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    Drone& d = drones_[i];
    if (d.state != OnboardState::confirming && d.state != OnboardState::handing_over &&
        d.state != OnboardState::onboard) {
      continue;
    }
    if (m.state() != MissionState::flying) {
      fall_back(t, d, "the mission is " + std::string(to_string(m.state())));
      continue;
    }
    if (m.role(i) != DroneRole::member) {
      fall_back(t, d, "no longer a member (" + std::string(to_string(m.role(i))) + ")");
      continue;
    }
    // The mission's plan now, ahead: a reshape or a formation change shows at once, before
    // the reference itself moves away from what the drone flies.
    double off = 0.0, yaw_off = 0.0;
    const auto& members = m.members();
    const auto k =
        static_cast<std::size_t>(std::find(members.begin(), members.end(), i) - members.begin());
    for (std::size_t j = 0; j < kLookahead_s.size(); ++j) {
      const double ahead = kLookahead_s[j];
      const trajectory::DecodedPoint p = d.plays(t + ahead - t0_);
      const formation::Reference r =
          j == 0 ? m.reference(i)
                 : formation::reference_for(vc_ahead[j], m.predicted_member_slot(k, t + ahead));
      off = std::max(off, (p.position - r.position).norm());
      yaw_off = std::max(yaw_off, std::abs(formation::wrap_angle(p.yaw - r.yaw)));
    }
    if (off > kDivergence_m || yaw_off > kDivergence_rad) {
      char why[160];
      std::snprintf(why, sizeof why,
                    "the mission's plan leaves its trajectory by %.3f m, %.1f deg within 1 s (a "
                    "reshape, a formation change, a pause, or the end of what was uploaded)",
                    off, yaw_off * 180.0 / formation::kPi);
      fall_back(t, d, why);
    }
  }
  if (std::none_of(drones_.begin(), drones_.end(),
                   [](const Drone& d) { return d.state != OnboardState::streaming; })) {
    phase_ = Phase::off;
  }
}

bool OnboardFlight::streamed(std::size_t i) const {
  const OnboardState s = drones_[i].state;
  return s != OnboardState::confirming && s != OnboardState::handing_over &&
         s != OnboardState::onboard;
}

json OnboardFlight::status_json() const {
  json drones = json::array();
  for (const auto& d : drones_) {
    if (d.m.name.empty()) continue;
    json j = {{"drone", d.m.name}, {"state", std::string(to_string(d.state))}};
    if (!d.why.empty()) j["why"] = d.why;
    if (d.compiled) {
      j["format"] = std::string(trajectory::to_string(d.compiled->format));
      j["bytes"] = d.compiled->report.bytes;
      j["pieces"] = d.compiled->report.pieces;
      j["max_position_error_m"] = d.compiled->report.max_position_error_m;
    }
    if (d.upload_s > 0.0) {
      j["upload_s"] = d.upload_s;
      j["upload_air_ms_estimated"] = d.upload_air_s * 1000.0;
    }
    drones.push_back(std::move(j));
  }
  const char* phase = phase_ == Phase::preparing ? "preparing"
                      : phase_ == Phase::flying  ? "flying"
                                                 : "off";
  return {{"phase", phase}, {"start_t", t0_}, {"trajectory_id", id_}, {"drones", drones}};
}

}  // namespace flockd::daemon
