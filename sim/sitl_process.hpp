#pragma once
// One software-in-the-loop Crazyflie firmware process (CrazySim's cf2, GPL-3.0, never
// linked: run as a separate program), owned: started with the port of the physics' socket,
// stopped and reaped when this object goes. Only the process it started is ever signalled;
// if flockd dies first, the kernel kills it (PR_SET_PDEATHSIG).

#include <sys/types.h>

#include <cstdint>
#include <string>

#include "base/result.hpp"

namespace flockd::sim {

class SitlProcess {
 public:
  // `binary PORT 127.0.0.1`, its output appended to `log_path` (empty: discarded). Fails
  // when the binary is not executable or the fork fails.
  static Result<SitlProcess> start(const std::string& binary, std::uint16_t port,
                                   const std::string& log_path);

  SitlProcess(SitlProcess&& o) noexcept;
  SitlProcess& operator=(SitlProcess&& o) noexcept;
  SitlProcess(const SitlProcess&) = delete;
  SitlProcess& operator=(const SitlProcess&) = delete;
  ~SitlProcess();

  pid_t pid() const { return pid_; }
  // False once it exited (reaped here).
  bool running();
  // SIGTERM, up to 200 ms to exit, then SIGKILL; reaped. Idempotent.
  void stop();

 private:
  explicit SitlProcess(pid_t pid) : pid_(pid) {}
  pid_t pid_ = -1;
};

}  // namespace flockd::sim
