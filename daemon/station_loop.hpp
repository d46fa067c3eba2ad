#pragma once
// Drives a Station: the fixed-rate tick on absolute deadlines k*T after the epoch (never
// "sleep T", so there is no drift), SIGTERM/SIGINT (land whatever flies, then exit), the
// mission script, and the end of the run. Single-threaded on an Asio io_context shared with
// the control socket; the radios run on their own worker threads.
//
// Two clocks:
//   real time:      a steady_timer per tick; lateness = when the handler ran - its deadline;
//                   a tick more than a period late is run once, the missed ones are counted
//                   and skipped (a drone only ever needs the newest setpoint);
//   simulated time: the radios are stepped to each deadline, then the io_context is polled,
//                   then the tick runs; as fast as the machine goes, deterministically.

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>

#include <functional>
#include <optional>
#include <string>

#include "daemon/mission_script.hpp"
#include "daemon/station.hpp"

namespace flockd::daemon {

struct LoopOptions {
  bool exit_when_done = false;    // end after the script, exit 0 if the flight completed
  double land_timeout_s = 60.0;   // after SIGTERM: exit when landed or after this
  double max_simulated_s = 3600;  // simulated clock: give up after this much mission time
  // Called after every tick (sd_notify watchdog and status).
  std::function<void(const Station&, Nanos now)> after_tick;
  // Called once when a stop is requested (SIGTERM): systemd's STOPPING while drones land.
  std::function<void(const std::string& why)> on_stop_request;
};

class StationLoop {
 public:
  StationLoop(Station& station, boost::asio::io_context& io, MissionScript* script,
              LoopOptions options);
  // Runs until done; returns the process exit status.
  int run();
  // SIGTERM's path: land (if flying), then stop.
  void request_stop(const std::string& why);
  std::uint64_t missed_ticks() const { return missed_; }

 private:
  void on_tick(Nanos deadline);
  void schedule_next();
  bool finished(double t);
  void on_signal(const boost::system::error_code& ec, int signo);

  Station& station_;
  boost::asio::io_context& io_;
  MissionScript* script_;
  LoopOptions options_;
  boost::asio::steady_timer timer_;
  boost::asio::signal_set signals_;
  std::uint64_t k_ = 0;
  std::uint64_t missed_ = 0;
  bool stopping_ = false;
  double stop_requested_t_ = 0.0;
  bool done_ = false;
  int exit_code_ = 0;
};

}  // namespace flockd::daemon
