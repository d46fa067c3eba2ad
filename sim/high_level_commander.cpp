#include "sim/high_level_commander.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <variant>

#include "crtp/high_level_codec.hpp"

namespace flockd::sim {

std::string_view to_string(HighLevelState s) {
  switch (s) {
    case HighLevelState::stopped:
      return "stopped";
    case HighLevelState::flying:
      return "flying";
    case HighLevelState::landing:
      return "landing";
    case HighLevelState::disabled:
      return "disabled";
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

// poly4d_eval's omega: the thrust direction's rate from the jerk orthogonal to it. Written
// here again, in float as the firmware computes it, rather than calling flockd's own
// formation/body_rates: the simulated firmware must not share the code it checks.
void set_body_rates(HighLevelEval& ev) {
  const Eigen::Vector3f thrust = ev.acc.cast<float>() + Eigen::Vector3f(0.0f, 0.0f, 9.81f);
  const Eigen::Vector3f z_body = thrust.normalized();
  const float yaw = static_cast<float>(ev.yaw);
  const Eigen::Vector3f x_world(std::cos(yaw), std::sin(yaw), 0.0f);
  const Eigen::Vector3f y_body = z_body.cross(x_world).normalized();
  const Eigen::Vector3f x_body = y_body.cross(z_body);
  const Eigen::Vector3f jerk = ev.jerk.cast<float>();
  const Eigen::Vector3f h_w = (jerk - jerk.dot(z_body) * z_body) / thrust.norm();
  ev.roll_rate = -h_w.dot(y_body);
  ev.pitch_rate = h_w.dot(x_body);
  ev.body_yaw_rate = z_body.z() * static_cast<float>(ev.yaw_rate);
}

// FwTrajEval in the simulation's units; the firmware hands these to the controller.
HighLevelEval from_firmware(const FwTrajEval& fw, bool finished) {
  HighLevelEval ev;
  ev.pos = fw.pos.cast<double>();
  ev.vel = fw.vel.cast<double>();
  ev.acc = fw.acc.cast<double>();
  ev.jerk = fw.jerk.cast<double>();
  ev.yaw = fw.yaw;  // not wrapped: the setpoint takes degrees(ev.yaw) as it is
  ev.yaw_rate = fw.omega.z();
  ev.roll_rate = fw.omega.x();
  ev.pitch_rate = fw.omega.y();
  ev.body_yaw_rate = fw.omega.z();
  ev.finished = finished;
  return ev;
}

}  // namespace

std::string_view to_string(PlanType t) {
  switch (t) {
    case PlanType::move:
      return "move";
    case PlanType::poly4d:
      return "poly4d";
    case PlanType::compressed:
      return "compressed";
  }
  return "?";
}

HighLevelEval evaluate(const HighLevelPlan& p, Nanos t) {
  const double tau = std::clamp(to_seconds(t - p.t0) / p.duration, 0.0, 1.0);
  double s = tau, ds = 1.0 / p.duration, dds = 0.0, ddds = 0.0;
  if (!p.linear) {
    const double t2 = tau * tau, t3 = t2 * tau;
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / p.duration;
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (p.duration * p.duration);
    ddds = 60.0 * (1.0 - 6.0 * tau + 6.0 * t2) / (p.duration * p.duration * p.duration);
  }
  if (tau >= 1.0 || tau <= 0.0) ddds = 0.0;
  if (tau >= 1.0) ds = dds = 0.0;
  const Eigen::Vector3d d = p.to - p.from;
  const double dyaw = wrap_angle(p.yaw_to - p.yaw_from);
  HighLevelEval ev;
  ev.pos = p.from + s * d;
  ev.vel = ds * d;
  ev.acc = dds * d;
  ev.yaw = wrap_angle(p.yaw_from + s * dyaw);
  ev.yaw_rate = ds * dyaw;
  ev.finished = tau >= 1.0;
  ev.jerk = ddds * d;
  set_body_rates(ev);
  return ev;
}

void HighLevelCommander::reset(Nanos boot) {
  state_ = HighLevelState::stopped;
  type_ = PlanType::move;
  blocked_ = false;
  have_plan_ = false;
  faulted_ = false;
  boot_ = boot;
  memory_.fill(0);
  descriptions_.fill({});
}

float HighLevelCommander::firmware_time(Nanos t) const {
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(t - boot_).count();
  return static_cast<float>(static_cast<double>(us) / 1e6);
}

HighLevelEval HighLevelCommander::current(Nanos t, bool* valid) const {
  if (valid) *valid = true;
  if (type_ == PlanType::move) return evaluate(plan_, t);
  const float ft = firmware_time(t);
  FwTrajEval fw;
  bool finished = false;
  if (type_ == PlanType::poly4d) {
    fw = reversed_ ? piecewise_eval_reversed(memory_, piecewise_, ft)
                   : piecewise_eval(memory_, piecewise_, ft);
    finished = piecewise_is_finished(memory_, piecewise_, ft);
  } else {
    fw = compressed_.eval(memory_, ft);
    finished = compressed_.is_finished(ft);
  }
  if (valid) *valid = fw.valid();
  return from_firmware(fw, finished);
}

void HighLevelCommander::block(bool blocked) {
  if (blocked && !blocked_ && following_plan()) stop();
  blocked_ = blocked;
}

void HighLevelCommander::tell_state(const Eigen::Vector3d& position, double yaw) {
  position_ = position;
  yaw_ = yaw;
}

void HighLevelCommander::run(Nanos t, Commander& commander, const Eigen::Vector3d& estimate,
                             double yaw) {
  SimSetpoint sp{SimSetpoint::Kind::stop};  // the null setpoint: motors off
  if (following_plan()) {
    // plan_current_goal: a landing whose plan is over stops the planner, and the same
    // call already hands out the null setpoint.
    bool valid = true;
    const HighLevelEval ev = current(t, &valid);
    if (!valid) {
      // An invalid evaluation: plan_disable, and the setpoint is left as it was.
      state_ = HighLevelState::disabled;
      return;
    }
    if (state_ == HighLevelState::landing && ev.finished) {
      state_ = HighLevelState::stopped;
    } else {
      position_ = ev.pos;
      yaw_ = ev.yaw;
      sp.kind = SimSetpoint::Kind::full_state;
      sp.position = ev.pos;
      sp.velocity = ev.vel;
      sp.acceleration = ev.acc;
      sp.yaw = ev.yaw;
      sp.yaw_rate = ev.body_yaw_rate;
      sp.roll_rate = ev.roll_rate;
      sp.pitch_rate = ev.pitch_rate;
    }
  }
  if (!following_plan()) {
    // Not flying a plan: its initial conditions follow the state estimate.
    tell_state(estimate, yaw);
    if (state_ == HighLevelState::disabled) return;  // leaves the setpoint alone
  }
  commander.set_high_level_setpoint(sp, t);  // taken only at or below high-level priority
}

bool HighLevelCommander::finished(Nanos now) const {
  // plan_is_finished: the plan's duration only (asked every stabilizer tick by the
  // supervisor), no evaluation.
  if (!have_plan_) return true;
  switch (type_) {
    case PlanType::move:
      return evaluate(plan_, now).finished;
    case PlanType::poly4d:
      return piecewise_is_finished(memory_, piecewise_, firmware_time(now));
    case PlanType::compressed:
      return compressed_.is_finished(firmware_time(now));
  }
  return true;
}

Handling HighLevelCommander::on_packet(const crtp::CrtpPacket& p, Nanos t, std::uint8_t group_mask,
                                       TransmitQueue& out) {
  const auto pl = p.payload();
  crtp::HlReply reply{pl.empty() ? std::uint8_t{0} : pl[0], pl.size() > 1 ? pl[1] : std::uint8_t{0},
                      pl.size() > 2 ? pl[2] : std::uint8_t{0}, 0};
  reply.result = command(p, t, group_mask);
  out.send(crtp::encode_hl_reply(reply));
  return Handling::handled;
}

std::uint8_t HighLevelCommander::command(const crtp::CrtpPacket& p, Nanos t,
                                         std::uint8_t group_mask) {
  using namespace fw_errno;
  auto in_group = [group_mask](std::uint8_t mask) {
    return mask == crtp::kAllGroups || (mask & group_mask) != 0;
  };
  auto cmd = crtp::decode_hl_command(p);
  if (!cmd) return kEnoexec;  // also the deprecated forms: not modelled
  if (const auto* takeoff = std::get_if<crtp::HlTakeoff>(&*cmd)) {
    if (blocked_) return kEbusy;
    if (!in_group(takeoff->group_mask)) return 0;
    // plan_takeoff: only from stopped (not while flying a plan, nor disabled).
    if (state_ != HighLevelState::stopped) return kPlannerRefused;
    const Eigen::Vector3d o = plan_origin(t);
    const double yaw = takeoff->use_current_yaw ? plan_origin_yaw(t) : takeoff->yaw_rad;
    start_plan(t, {o.x(), o.y(), takeoff->height_m}, yaw, takeoff->duration_s, false,
               HighLevelState::flying);
  } else if (const auto* land = std::get_if<crtp::HlLand>(&*cmd)) {
    if (blocked_) return kEbusy;
    if (!in_group(land->group_mask)) return 0;
    // plan_land: from any state but landing.
    if (state_ == HighLevelState::landing) return kPlannerRefused;
    const Eigen::Vector3d o = plan_origin(t);
    const double yaw = land->use_current_yaw ? plan_origin_yaw(t) : land->yaw_rad;
    start_plan(t, {o.x(), o.y(), land->height_m}, yaw, land->duration_s, false,
               HighLevelState::landing);
  } else if (const auto* stop = std::get_if<crtp::HlStop>(&*cmd)) {
    if (in_group(stop->group_mask)) this->stop();
  } else if (const auto* go = std::get_if<crtp::HlGoTo>(&*cmd)) {
    if (blocked_) return kEbusy;
    if (!in_group(go->group_mask)) return 0;
    Eigen::Vector3d to{go->x, go->y, go->z};
    double yaw = go->yaw_rad;
    if (go->relative) {
      to += plan_origin(t);
      yaw += plan_origin_yaw(t);
    }
    start_plan(t, to, yaw, go->duration_s, go->linear, HighLevelState::flying);
  } else if (const auto* start = std::get_if<crtp::HlStartTrajectory>(&*cmd)) {
    if (blocked_) return kEbusy;
    if (!in_group(start->group_mask)) return 0;
    return start_trajectory(*start, t);
  } else if (const auto* define = std::get_if<crtp::HlDefineTrajectory>(&*cmd)) {
    if (define->trajectory_id >= kHlTrajectoryDefinitions) return kEnoexec;
    descriptions_[define->trajectory_id] =
        TrajectoryDescription{true, define->type == crtp::TrajectoryType::poly4d_compressed,
                              define->offset, define->n_pieces};
  }
  return 0;
}

std::uint8_t HighLevelCommander::start_trajectory(const crtp::HlStartTrajectory& c, Nanos t) {
  // start_trajectory2: an id past the table, or one never defined, plays nothing (0).
  if (c.trajectory_id >= kHlTrajectoryDefinitions) return 0;
  const TrajectoryDescription& d = descriptions_[c.trajectory_id];
  if (!d.defined) return 0;
  const float ft = firmware_time(t);
  // The start is the last known setpoint (pos, yaw): the estimate while no plan runs.
  const Eigen::Vector3f start_from = plan_origin(t).cast<float>();
  const auto start_yaw = static_cast<float>(plan_origin_yaw(t));
  if (!d.compressed) {
    if (d.offset % 4 != 0) {
      faulted_ = true;  // the first float load from the pieces faults (see the header)
      return 0;
    }
    piecewise_ = FwPiecewise{ft, c.timescale, Eigen::Vector3f::Zero(), 0.0f, d.offset, d.n_pieces};
    reversed_ = c.reversed;
    if (c.relative_position) {
      // plan_start_trajectory: shifted so that it starts at start_from; turned (forward
      // only) by the shortest angle from its start yaw to start_yaw.
      const FwTrajEval init = reversed_ ? piecewise_eval_reversed(memory_, piecewise_, ft)
                                        : piecewise_eval(memory_, piecewise_, ft);
      piecewise_.shift = start_from - init.pos;
      if (c.relative_yaw) {
        piecewise_.shift_yaw = shortest_signed_angle_radians(normalize_radians(init.yaw),
                                                             normalize_radians(start_yaw));
      }
    }
    type_ = PlanType::poly4d;
  } else {
    if (c.timescale != 1.0f || c.reversed) return fw_errno::kEnoexec;
    compressed_.load(memory_, d.offset);
    compressed_.t_begin = ft;
    if (c.relative_position) {
      compressed_.shift = start_from - compressed_.eval(memory_, ft).pos;
    }
    type_ = PlanType::compressed;
  }
  have_plan_ = true;
  state_ = HighLevelState::flying;
  return 0;
}

void HighLevelCommander::start_plan(Nanos t, const Eigen::Vector3d& to, double yaw_to,
                                    double duration, bool linear, HighLevelState state) {
  Eigen::Vector3d from = position_;
  double yaw_from = yaw_;
  if (following_plan()) {
    const HighLevelEval ev = current(t);
    from = ev.pos;
    yaw_from = ev.yaw;
  }
  plan_ = HighLevelPlan{t, std::max(duration, 1e-3), from, to, yaw_from, yaw_to, linear};
  type_ = PlanType::move;
  have_plan_ = true;
  state_ = state;
}

Eigen::Vector3d HighLevelCommander::plan_origin(Nanos t) const {
  return following_plan() ? current(t).pos : position_;
}

double HighLevelCommander::plan_origin_yaw(Nanos t) const {
  return following_plan() ? current(t).yaw : yaw_;
}

}  // namespace flockd::sim
