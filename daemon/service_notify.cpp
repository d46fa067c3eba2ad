#include "daemon/service_notify.hpp"

#include <systemd/sd-daemon.h>

#include <chrono>
#include <cstdlib>
#include <ctime>

namespace flockd::daemon {

namespace {

// Microseconds of CLOCK_MONOTONIC, what RELOADING=1's MONOTONIC_USEC= names (systemd 253's
// Type=notify-reload requires it; 252 ignores it).
std::uint64_t monotonic_usec() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000u +
         static_cast<std::uint64_t>(ts.tv_nsec) / 1'000u;
}

}  // namespace

ServiceNotifier ServiceNotifier::from_environment() {
  ServiceNotifier n;
  const char* socket = std::getenv("NOTIFY_SOCKET");
  n.enabled_ = socket != nullptr && socket[0] != '\0';
  if (!n.enabled_) return n;
  std::uint64_t usec = 0;
  // 0: keep the variables (nothing we spawn may feed our watchdog, but a re-read must work).
  const int r = sd_watchdog_enabled(0, &usec);
  if (r > 0 && usec > 0) {
    n.watchdog_interval_ = std::chrono::microseconds(usec);
  } else if (r < 0) {
    ++n.failures_;
    n.last_error_ = -r;
  }
  return n;
}

std::string ServiceNotifier::message(std::string_view head, std::string_view status) {
  std::string msg(head);
  if (!status.empty()) {
    if (!msg.empty()) msg += '\n';
    msg += "STATUS=";
    const std::size_t at = msg.size();
    msg += status;
    // One assignment per line, and sd_notify takes a C string.
    for (std::size_t i = at; i < msg.size(); ++i) {
      if (msg[i] == '\n' || msg[i] == '\0') msg[i] = ' ';
    }
  }
  return msg;
}

bool ServiceNotifier::send(const std::string& msg) {
  if (!enabled_ || msg.empty()) return false;
  const int r = sd_notify(0, msg.c_str());
  if (r > 0) {
    ++sent_;
    return true;
  }
  ++failures_;
  // 0 means NOTIFY_SOCKET vanished from the environment since from_environment().
  last_error_ = r < 0 ? -r : 0;
  return false;
}

bool ServiceNotifier::ready(std::string_view status) {
  return enabled_ && send(message("READY=1", status));
}

bool ServiceNotifier::status(std::string_view status) {
  return enabled_ && !status.empty() && send(message("", status));
}

bool ServiceNotifier::watchdog() {
  return enabled_ && send("WATCHDOG=1");
}

bool ServiceNotifier::stopping(std::string_view status) {
  return enabled_ && send(message("STOPPING=1", status));
}

bool ServiceNotifier::reloading(std::string_view status) {
  if (!enabled_) return false;
  return send(message("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(monotonic_usec()), status));
}

bool ServiceNotifier::extend_timeout(Nanos extra) {
  if (!enabled_ || extra <= Nanos(0)) return false;
  const auto usec = std::chrono::ceil<std::chrono::microseconds>(extra).count();
  return send("EXTEND_TIMEOUT_USEC=" + std::to_string(usec));
}

bool ServiceNotifier::watchdog_due(Nanos now) const {
  if (!enabled_ || !watchdog_interval_) return false;
  if (!last_watchdog_) return true;
  return now - *last_watchdog_ >= *watchdog_interval_ / 2;
}

bool ServiceNotifier::watchdog_if_due(Nanos now) {
  if (!watchdog_due(now)) return false;
  last_watchdog_ = now;
  return watchdog();
}

}  // namespace flockd::daemon
