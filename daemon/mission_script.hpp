#pragma once
// An unattended mission from the config (mission.script): each step is a command given to
// the station exactly as the control socket would give it. A step without after_s starts
// once the mission has settled after the previous one (no climb, assembly, flight, landing
// or reshape in progress; a wait's time elapsed); with after_s it starts that long after
// the previous step started. A refused step ends the script: whatever flies lands.

#include <cstddef>
#include <string>
#include <vector>

#include "config/flight_config.hpp"

namespace flockd::daemon {

class Station;

class MissionScript {
 public:
  explicit MissionScript(std::vector<config::ScriptStep> steps) : steps_(std::move(steps)) {}

  // After each tick, at mission time t.
  void tick(double t, Station& station);
  bool empty() const { return steps_.empty(); }
  // Every step ran (or the script failed) and the mission settled on the ground.
  bool done(const Station& station, double t) const;
  bool failed() const { return failed_; }
  const std::string& error() const { return error_; }
  std::size_t next_step() const { return next_; }

 private:
  bool settled(const Station& station, double t) const;

  std::vector<config::ScriptStep> steps_;
  std::size_t next_ = 0;
  double last_start_ = 0.0;
  double wait_until_ = 0.0;
  bool failed_ = false;
  std::string error_;
};

}  // namespace flockd::daemon
