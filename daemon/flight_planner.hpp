#pragma once
// The dry-run flight planner: a validated config becomes a FlightPlan, a summary a person
// reads, and the references sampled at the stream rate as CSV.

#include <ostream>

#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "formation/flight_plan.hpp"

namespace flockd::daemon {

formation::FlightPlanSpec plan_spec_from(const config::FlightConfig& config);

struct PlannedFlight {
  formation::FlightPlan plan;
  formation::FlightPlanReport report;
};

// Builds and analyses the plan (sampled at the stream rate). An error says why no plan
// could be made.
Result<PlannedFlight> plan_flight(const config::FlightConfig& config);

// Human-readable summary: phases, duration, per-drone peaks, closest approach, verdict.
void print_summary(std::ostream& out, const config::FlightConfig& config, const PlannedFlight& f);

// Header t,drone,x,y,z,yaw,vx,vy,vz,ax,ay,az; one row per drone per tick, SI units, yaw in
// radians. Returns the number of rows written.
std::size_t write_csv(std::ostream& out, const config::FlightConfig& config,
                      const formation::FlightPlan& plan);

}  // namespace flockd::daemon
