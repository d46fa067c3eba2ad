#pragma once
// A planned flight flown on the mock radio: the references at the stream rate are encoded
// as setpoints, streamed through the real links and radio schedulers to mock Crazyradios
// and simulated Crazyflies on a simulated clock, and the drones' actual states feed the
// paper's Reynolds metrics. The live daemon's event loop will replace this loop; the radio
// stack and the metrics are the ones it will use.

#include <ostream>
#include <string>
#include <vector>

#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "formation/flight_plan.hpp"
#include "formation/reynolds_metrics.hpp"

namespace flockd::daemon {

struct SimFlightResult {
  formation::ReynoldsSummary metrics;  // over the flight phase (take-off, assembly, landing pruned)
  double metrics_from = 0.0, metrics_to = 0.0;  // s, the steady-state window
  double max_reference_error = 0.0;             // m, whole flight after take-off
  std::vector<double> ack_rate;                 // per drone, over the flight
  std::vector<std::uint64_t> setpoints_sent;    // per drone, acked
  double simulated_s = 0.0;
  std::uint64_t capture_lines = 0;  // 0 without a capture
};

// Every radio of the config is simulated (a Crazyradio 2.0), every drone a simulated
// Crazyflie at its initial position. With `capture_path`, every USB exchange is written
// there as JSON lines (docs/capture.md).
Result<SimFlightResult> fly_on_mock(const config::FlightConfig& config,
                                    const formation::FlightPlan& plan,
                                    const std::string& capture_path = {});

// The paper's table: per drone cohesion, reference error, separation to each other drone,
// alignment, as mean ± std.
void print_metrics_table(std::ostream& out, const config::FlightConfig& config,
                         const SimFlightResult& result);

}  // namespace flockd::daemon
