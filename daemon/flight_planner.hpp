#pragma once
// The dry-run flight planner: a validated config becomes a FlightPlan, a summary a person
// reads, and the references sampled at the stream rate as CSV.

#include <optional>
#include <ostream>
#include <string>

#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "formation/flight_plan.hpp"

namespace flockd::daemon {

formation::FlightPlanSpec plan_spec_from(const config::FlightConfig& config);

struct PlannedFlight {
  formation::FlightPlan plan;
  formation::FlightPlanReport report;  // not feasible when the plan leaves the arena
  std::optional<formation::ArenaViolation> arena_violation;
  // The closest a drone trails another along the flight, when inside the column rule
  // (speed x health.lost_after_s + mission.keep_out_radius): a warning, not a refusal.
  std::optional<formation::ColumnExposure> column_exposure;
};

// Builds and analyses the plan (sampled at the stream rate), and checks it against the
// arena. An error says why no plan could be made.
Result<PlannedFlight> plan_flight(const config::FlightConfig& config);

// Human-readable summary: phases, duration, per-drone peaks, closest approach, verdict.
// "cf2 in fly at t = 12.30 s at (...): 0.10 m past the wall x = 7 (margin 0.3 m)"
std::string describe_arena_violation(const config::FlightConfig& config,
                                     const formation::ArenaViolation& v);

// "the arena: [-1, -3, 0] to [8, 8, 3], margin 0.3 m, 2 obstacles" (", the default: none was
// given" when it was sized from the flight).
std::string describe_arena(const formation::ArenaSpec& arena);

// "cf3 trails cf1 by 0.80 m at 1.50 m/s (t = 12.30 s, 0.00 m aside): a loss of cf1 is
// declared after cf3 has flown 0.45 m; trail by more than 1.05 m (speed x
// health.lost_after_s + mission.keep_out_radius), fly abreast, slower, or detect sooner"
std::string describe_column_exposure(const config::FlightConfig& config,
                                     const formation::ColumnExposure& e);

void print_summary(std::ostream& out, const config::FlightConfig& config, const PlannedFlight& f);

// Header t,drone,x,y,z,yaw,vx,vy,vz,ax,ay,az; one row per drone per tick, SI units, yaw in
// radians. Returns the number of rows written.
std::size_t write_csv(std::ostream& out, const config::FlightConfig& config,
                      const formation::FlightPlan& plan);

}  // namespace flockd::daemon
