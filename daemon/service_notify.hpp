#pragma once
// systemd's notify protocol (sd_notify(3)) for `Type=notify` with `WatchdogSec=`.
//
// A plain value over libsystemd: disabled (every call a no-op) unless NOTIFY_SOCKET was set
// when from_environment() ran. Nothing throws; a failed send is counted (failures(),
// last_error()) and the daemon carries on: systemd's view of the service is a diagnostic,
// never a reason to stop flying.
//
// The watchdog is fed only from a healthy streaming tick, at most every half interval:
// watchdog_if_due(now) on each tick that met its deadline. A hung loop stops feeding it and
// systemd kills and restarts the daemon (docs/operations.md says what that means for drones
// in the air).
//
// Not thread-safe: call it from the event loop's thread.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "base/clock.hpp"

namespace flockd::daemon {

class ServiceNotifier {
 public:
  // Disabled: every call is a no-op.
  ServiceNotifier() = default;

  // Enabled iff NOTIFY_SOCKET is set and not empty. The watchdog interval comes from
  // WATCHDOG_USEC (honouring WATCHDOG_PID: an interval meant for another process is none).
  // A malformed WATCHDOG_USEC leaves the watchdog off and counts as a failure.
  static ServiceNotifier from_environment();

  bool enabled() const { return enabled_; }
  // WatchdogSec= as the service manager passed it; nullopt when there is no watchdog.
  std::optional<Nanos> watchdog_interval() const { return watchdog_interval_; }

  // Each returns true when the message was sent (false: disabled, or the send failed and
  // was counted). Status texts are one line: '\n' and NUL become ' '.
  bool ready(std::string_view status);      // READY=1 + STATUS=
  bool status(std::string_view status);     // STATUS=
  bool watchdog();                          // WATCHDOG=1, unconditionally
  bool stopping(std::string_view status);   // STOPPING=1 + STATUS= (SIGTERM: landing)
  bool reloading(std::string_view status);  // RELOADING=1 + MONOTONIC_USEC= + STATUS=;
                                            // ready() ends the reload
  // Ask for more time before systemd's start/stop timeout fires (EXTEND_TIMEOUT_USEC=),
  // e.g. while a large swarm is still landing on SIGTERM.
  bool extend_timeout(Nanos extra);

  // The watchdog rate limit: due when there is a watchdog and nothing was sent yet, or at
  // least half the interval has passed since the last send. `now` is any monotonic clock,
  // the same one on every call.
  bool watchdog_due(Nanos now) const;
  // Sends WATCHDOG=1 if due; returns true when it sent. A failed attempt still counts as
  // the last send, so a broken socket is not retried on every tick.
  bool watchdog_if_due(Nanos now);

  // Sends that failed (and a malformed WATCHDOG_USEC), and the last one's errno (0: none).
  std::uint64_t failures() const { return failures_; }
  int last_error() const { return last_error_; }
  // Successful sends, for tests and the status report.
  std::uint64_t sent() const { return sent_; }

  // The exact datagram ready()/status()/stopping() send, for tests and logs.
  static std::string message(std::string_view head, std::string_view status);

 private:
  bool send(const std::string& msg);

  bool enabled_ = false;
  std::optional<Nanos> watchdog_interval_;
  std::optional<Nanos> last_watchdog_;
  std::uint64_t failures_ = 0;
  std::uint64_t sent_ = 0;
  int last_error_ = 0;
};

}  // namespace flockd::daemon
