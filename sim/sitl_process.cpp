#include "sim/sitl_process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>
#include <utility>

namespace flockd::sim {

Result<SitlProcess> SitlProcess::start(const std::string& binary, std::uint16_t port,
                                       const std::string& log_path) {
  if (::access(binary.c_str(), X_OK) != 0) {
    return unexpected("sitl firmware " + binary + ": " + std::strerror(errno));
  }
  const std::string port_text = std::to_string(port);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) return unexpected(std::string("sitl firmware: fork: ") + std::strerror(errno));
  if (pid == 0) {
    // The child: only async-signal-safe calls until exec.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);  // the parent died before prctl
    const char* out = log_path.empty() ? "/dev/null" : log_path.c_str();
    const int fd = ::open(out, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    const int in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
    }
    if (in >= 0) ::dup2(in, STDIN_FILENO);
    // Its own process group: a terminal's Ctrl-C reaches flockd, which stops it in order.
    ::setpgid(0, 0);
    const char* argv[] = {binary.c_str(), port_text.c_str(), "127.0.0.1", nullptr};
    ::execv(binary.c_str(), const_cast<char* const*>(argv));
    ::_exit(127);
  }
  return SitlProcess(pid);
}

SitlProcess::SitlProcess(SitlProcess&& o) noexcept : pid_(std::exchange(o.pid_, -1)) {}

SitlProcess& SitlProcess::operator=(SitlProcess&& o) noexcept {
  if (this != &o) {
    stop();
    pid_ = std::exchange(o.pid_, -1);
  }
  return *this;
}

SitlProcess::~SitlProcess() {
  stop();
}

bool SitlProcess::running() {
  if (pid_ <= 0) return false;
  int status = 0;
  const pid_t r = ::waitpid(pid_, &status, WNOHANG);
  if (r == pid_ || (r < 0 && errno == ECHILD)) {
    pid_ = -1;
    return false;
  }
  return true;
}

void SitlProcess::stop() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
  int status = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    const pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_ || (r < 0 && errno == ECHILD)) {
      pid_ = -1;
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
}

}  // namespace flockd::sim
