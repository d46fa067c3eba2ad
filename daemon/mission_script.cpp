#include "daemon/mission_script.hpp"

#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>

#include "daemon/station.hpp"

namespace flockd::daemon {

using nlohmann::json;

bool MissionScript::settled(const Station& station, double t) const {
  const Mission& m = station.mission();
  if (station.onboard_go_pending()) return false;  // an onboard go waits for its start
  switch (m.state()) {
    case MissionState::idle:
    case MissionState::connecting:
    case MissionState::taking_off:
    case MissionState::assembling:
    case MissionState::flying:
    case MissionState::landing:
      return false;
    default:
      return !m.reshaping(t) && t >= wait_until_;
  }
}

void MissionScript::tick(double t, Station& station) {
  if (failed_ || next_ >= steps_.size()) return;
  const config::ScriptStep& step = steps_[next_];
  const bool due = step.after_s ? t >= last_start_ + *step.after_s : settled(station, t);
  if (!due) return;
  last_start_ = t;
  ++next_;
  const CommandOrigin origin{"script line " + std::to_string(step.line)};
  json body = json::object();
  std::string cmd;
  switch (step.action) {
    case config::ScriptAction::wait:
      wait_until_ = t + step.duration_s;
      spdlog::info("script: line {}: wait {} s", step.line, step.duration_s);
      return;
    case config::ScriptAction::takeoff:
      cmd = "takeoff";
      break;
    case config::ScriptAction::assemble:
      cmd = "assemble";
      break;
    case config::ScriptAction::go:
      cmd = "go";
      break;
    case config::ScriptAction::pause:
      cmd = "pause";
      break;
    case config::ScriptAction::resume:
      cmd = "resume";
      break;
    case config::ScriptAction::formation:
      cmd = "formation";
      break;
    case config::ScriptAction::detach:
      cmd = "detach";
      body["drone"] = step.drone;
      break;
    case config::ScriptAction::attach:
      cmd = "attach";
      body["drone"] = step.drone;
      break;
    case config::ScriptAction::land:
      cmd = "land";
      if (!step.drone.empty()) body["drone"] = step.drone;
      break;
    case config::ScriptAction::estop:
      cmd = "estop";
      if (!step.drone.empty()) body["drone"] = step.drone;
      break;
    case config::ScriptAction::fault:
      cmd = "sim.fault";
      body["fault"] = std::string(config::to_string(step.fault));
      if (config::is_dongle_fault(step.fault)) {
        body["radio"] = step.radio.value_or(0);
      } else if (config::is_mocap_fault(step.fault)) {
        // the mock mocap as a whole
      } else {
        body["drone"] = step.drone;
      }
      if (config::fault_takes_value(step.fault) || step.value != 0.0) {
        body["value"] = step.value;
      }
      break;
  }
  Result<json, CommandError> r = unexpected(CommandError{"internal", "not run"});
  if (step.action == config::ScriptAction::formation && step.shape) {
    r = station.change_formation_to(*step.shape, origin);
  } else {
    r = station.command(cmd, body, origin);
  }
  if (!r) {
    failed_ = true;
    error_ = "line " + std::to_string(step.line) + ": " + cmd + ": " + r.error().code + ": " +
             r.error().message;
    spdlog::error("script: {}", error_);
    if (is_airborne(station.mission().state()) &&
        station.mission().state() != MissionState::landing) {
      (void)station.command("land", json::object(), CommandOrigin{"script (after a failed step)"});
    }
  }
}

bool MissionScript::done(const Station& station, double t) const {
  if (next_ < steps_.size() && !failed_) return false;
  const MissionState s = station.mission().state();
  const bool on_ground =
      s == MissionState::landed || s == MissionState::ready || s == MissionState::emergency;
  return on_ground && settled(station, t);
}

}  // namespace flockd::daemon
