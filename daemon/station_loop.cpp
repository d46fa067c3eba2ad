#include "daemon/station_loop.hpp"

#include <spdlog/spdlog.h>
#include <sys/prctl.h>

#include <csignal>

namespace flockd::daemon {

namespace {
constexpr int kFlightIncompleteExit = 1;
}

StationLoop::StationLoop(Station& station, boost::asio::io_context& io, MissionScript* script,
                         LoopOptions options)
    : station_(station),
      io_(io),
      script_(script),
      options_(std::move(options)),
      timer_(io),
      signals_(io, SIGTERM, SIGINT) {
  signals_.async_wait(
      [this](const boost::system::error_code& ec, int signo) { on_signal(ec, signo); });
}

void StationLoop::on_signal(const boost::system::error_code& ec, int signo) {
  if (ec) return;
  if (stopping_) {
    spdlog::warn(
        "flockd: second {} : exiting now; flying drones fall back on their firmware "
        "watchdog (level after 0.5 s, motors off after 2 s)",
        signo == SIGINT ? "SIGINT" : "SIGTERM");
    done_ = true;
    exit_code_ = kFlightIncompleteExit;
    timer_.cancel();
    io_.stop();
    return;
  }
  request_stop(signo == SIGINT ? "SIGINT" : "SIGTERM");
  signals_.async_wait([this](const boost::system::error_code& e, int s) { on_signal(e, s); });
}

void StationLoop::request_stop(const std::string& why) {
  if (stopping_) return;
  stopping_ = true;
  stop_requested_t_ = station_.mission_time(station_.clock().now());
  if (options_.on_stop_request) options_.on_stop_request(why);
  const MissionState s = station_.mission().state();
  if (is_airborne(s) && s != MissionState::landing) {
    spdlog::warn("flockd: {}: landing every flying drone before exiting", why);
    (void)station_.command("land", nlohmann::json::object(), CommandOrigin{why});
  } else {
    spdlog::info("flockd: {}: stopping", why);
  }
}

bool StationLoop::finished(double t) {
  if (stopping_) {
    const MissionState s = station_.mission().state();
    if (!is_airborne(s)) {
      exit_code_ = 0;
      return true;
    }
    if (t - stop_requested_t_ > options_.land_timeout_s) {
      spdlog::error("flockd: drones still airborne {} s after the stop request; exiting",
                    options_.land_timeout_s);
      exit_code_ = kFlightIncompleteExit;
      return true;
    }
    return false;
  }
  if (options_.exit_when_done && script_ && script_->done(station_, t)) {
    exit_code_ = (station_.flight_completed() && !script_->failed()) ? 0 : kFlightIncompleteExit;
    if (exit_code_ != 0) {
      spdlog::error("flockd: the mission did not complete ({}{})",
                    to_string(station_.mission().state()),
                    script_->failed() ? ", " + script_->error() : std::string());
    }
    return true;
  }
  if (station_.simulated_clock() && t > options_.max_simulated_s) {
    spdlog::error("flockd: the mission did not end within {} s of simulated time",
                  options_.max_simulated_s);
    exit_code_ = kFlightIncompleteExit;
    return true;
  }
  return false;
}

void StationLoop::on_tick(Nanos deadline) {
  const Nanos now = station_.clock().now();
  station_.tick(deadline, now);
  const double t = station_.mission_time(deadline);
  if (script_ && !stopping_) script_->tick(t, station_);
  if (options_.after_tick) options_.after_tick(station_, now);
  if (finished(t)) done_ = true;
}

void StationLoop::schedule_next() {
  const Nanos period = from_seconds(station_.period_s());
  ++k_;
  Nanos deadline = station_.epoch() + period * static_cast<std::int64_t>(k_);
  const Nanos now = station_.clock().now();
  if (now - deadline > period) {
    // Far behind (the machine stalled): run once now, skip the ticks that are gone.
    const auto behind = static_cast<std::uint64_t>((now - deadline) / period);
    missed_ += behind;
    k_ += behind;
    deadline = station_.epoch() + period * static_cast<std::int64_t>(k_);
  }
  timer_.expires_at(boost::asio::steady_timer::time_point(
      std::chrono::duration_cast<boost::asio::steady_timer::duration>(deadline)));
  timer_.async_wait([this, deadline](const boost::system::error_code& ec) {
    if (ec) return;
    on_tick(deadline);
    if (done_) {
      io_.stop();
      return;
    }
    schedule_next();
  });
}

int StationLoop::run() {
  station_.start();
  if (station_.simulated_clock()) {
    const Nanos period = from_seconds(station_.period_s());
    while (!done_) {
      const Nanos deadline = station_.epoch() + period * static_cast<std::int64_t>(k_);
      // What happens between ticks outside the radios (the mock mocap's frames) at its own
      // time, its sockets polled right after, as a lab's would be served.
      for (auto e = station_.next_sim_event(); e && *e < deadline; e = station_.next_sim_event()) {
        station_.advance_to(*e);
        io_.poll();
      }
      station_.advance_to(deadline);
      io_.poll();
      if (done_) break;
      on_tick(deadline);
      ++k_;
    }
  } else {
    // The kernel may fire a normal thread's timers up to 50 us late to batch wake-ups;
    // the tick's timer is the one that must not be (1 ns: as exact as the hardware).
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    on_tick(station_.epoch());
    if (!done_) {
      schedule_next();
      io_.run();
    }
  }
  signals_.cancel();
  timer_.cancel();
  station_.shutdown();
  return exit_code_;
}

}  // namespace flockd::daemon
