#include "sim/high_level_commander.hpp"

#include <algorithm>
#include <cmath>
#include <variant>

#include "crtp/high_level_codec.hpp"

namespace flockd::sim {

std::string_view to_string(HighLevelState s) {
  switch (s) {
    case HighLevelState::disabled:
      return "disabled";
    case HighLevelState::active:
      return "active";
    case HighLevelState::stopped:
      return "stopped";
  }
  return "?";
}

namespace {

constexpr std::uint8_t kHlTrajectoryDefinitions = 10;  // NUM_TRAJECTORY_DEFINITIONS
constexpr double kPi = 3.14159265358979323846;

double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

}  // namespace

HighLevelEval evaluate(const HighLevelPlan& p, Nanos t) {
  const double tau = std::clamp(to_seconds(t - p.t0) / p.duration, 0.0, 1.0);
  double s = tau, ds = 1.0 / p.duration, dds = 0.0;
  if (!p.linear) {
    const double t2 = tau * tau, t3 = t2 * tau;
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / p.duration;
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (p.duration * p.duration);
  }
  if (tau >= 1.0) ds = dds = 0.0;
  const Eigen::Vector3d d = p.to - p.from;
  const double dyaw = wrap_angle(p.yaw_to - p.yaw_from);
  return {p.from + s * d, ds * d,    dds * d, wrap_angle(p.yaw_from + s * dyaw),
          ds * dyaw,      tau >= 1.0};
}

void HighLevelCommander::tell_state(const Eigen::Vector3d& position, double yaw) {
  position_ = position;
  yaw_ = yaw;
}

void HighLevelCommander::run(Nanos t, Commander& commander, const Eigen::Vector3d& estimate,
                             double yaw) {
  if (state_ != HighLevelState::active) {
    // Not flying a plan: its initial conditions follow the state estimate.
    tell_state(estimate, yaw);
  }
  if (state_ == HighLevelState::disabled || commander.priority() > CommanderPriority::high_level) {
    return;
  }
  SimSetpoint sp = commander.setpoint();
  if (state_ == HighLevelState::active) {
    const HighLevelEval ev = evaluate(plan_, t);
    position_ = ev.pos;
    yaw_ = ev.yaw;
    if (plan_.landing && ev.finished) {
      state_ = HighLevelState::stopped;
    } else {
      sp.kind = SimSetpoint::Kind::full_state;
      sp.position = ev.pos;
      sp.velocity = ev.vel;
      sp.acceleration = ev.acc;
      sp.yaw = ev.yaw;
      sp.yaw_rate = ev.yaw_rate;
    }
  }
  if (state_ == HighLevelState::stopped) sp = SimSetpoint{SimSetpoint::Kind::stop};
  commander.set_high_level_setpoint(sp, t);
}

bool HighLevelCommander::finished(Nanos now) const {
  return state_ != HighLevelState::active || evaluate(plan_, now).finished;
}

Handling HighLevelCommander::on_packet(const crtp::CrtpPacket& p, Nanos t, bool locked,
                                       std::uint8_t group_mask, TransmitQueue& out) {
  const auto pl = p.payload();
  crtp::HlReply reply{pl.empty() ? std::uint8_t{0} : pl[0], pl.size() > 1 ? pl[1] : std::uint8_t{0},
                      pl.size() > 2 ? pl[2] : std::uint8_t{0}, 0};
  Handling handling = Handling::handled;
  reply.result = command(p, t, locked, group_mask, handling);
  out.send(crtp::encode_hl_reply(reply));
  return handling;
}

std::uint8_t HighLevelCommander::command(const crtp::CrtpPacket& p, Nanos t, bool locked,
                                         std::uint8_t group_mask, Handling& handling) {
  using namespace fw_errno;
  auto in_group = [group_mask](std::uint8_t mask) {
    return mask == crtp::kAllGroups || (mask & group_mask) != 0;
  };
  auto cmd = crtp::decode_hl_command(p);
  if (!cmd) return kEnoexec;  // also the deprecated forms: not modelled
  if (const auto* takeoff = std::get_if<crtp::HlTakeoff>(&*cmd)) {
    if (locked) return kEbusy;
    if (!in_group(takeoff->group_mask)) return 0;
    const Eigen::Vector3d o = plan_origin(t);
    const double yaw = takeoff->use_current_yaw ? plan_origin_yaw(t) : takeoff->yaw_rad;
    start_plan(t, {o.x(), o.y(), takeoff->height_m}, yaw, takeoff->duration_s, false, false);
  } else if (const auto* land = std::get_if<crtp::HlLand>(&*cmd)) {
    if (locked) return kEbusy;
    if (!in_group(land->group_mask)) return 0;
    const Eigen::Vector3d o = plan_origin(t);
    const double yaw = land->use_current_yaw ? plan_origin_yaw(t) : land->yaw_rad;
    start_plan(t, {o.x(), o.y(), land->height_m}, yaw, land->duration_s, false, true);
  } else if (const auto* stop = std::get_if<crtp::HlStop>(&*cmd)) {
    if (in_group(stop->group_mask)) state_ = HighLevelState::stopped;
  } else if (const auto* go = std::get_if<crtp::HlGoTo>(&*cmd)) {
    if (locked) return kEbusy;
    if (!in_group(go->group_mask)) return 0;
    Eigen::Vector3d to{go->x, go->y, go->z};
    double yaw = go->yaw_rad;
    if (go->relative) {
      to += plan_origin(t);
      yaw += plan_origin_yaw(t);
    }
    start_plan(t, to, yaw, go->duration_s, go->linear, false);
  } else if (std::holds_alternative<crtp::HlStartTrajectory>(*cmd)) {
    if (locked) return kEbusy;
    handling = Handling::unsupported;  // no trajectory memory: accepted, nothing flown
  } else if (const auto* define = std::get_if<crtp::HlDefineTrajectory>(&*cmd)) {
    if (define->trajectory_id >= kHlTrajectoryDefinitions) return kEnoexec;
  }
  return 0;
}

void HighLevelCommander::start_plan(Nanos t, const Eigen::Vector3d& to, double yaw_to,
                                    double duration, bool linear, bool landing) {
  Eigen::Vector3d from = position_;
  double yaw_from = yaw_;
  if (state_ == HighLevelState::active) {
    const HighLevelEval ev = evaluate(plan_, t);
    from = ev.pos;
    yaw_from = ev.yaw;
  }
  plan_ = HighLevelPlan{t, std::max(duration, 1e-3), from, to, yaw_from, yaw_to, linear, landing};
  state_ = HighLevelState::active;
}

Eigen::Vector3d HighLevelCommander::plan_origin(Nanos t) const {
  return state_ == HighLevelState::active ? evaluate(plan_, t).pos : position_;
}

double HighLevelCommander::plan_origin_yaw(Nanos t) const {
  return state_ == HighLevelState::active ? evaluate(plan_, t).yaw : yaw_;
}

}  // namespace flockd::sim
