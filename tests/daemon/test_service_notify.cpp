// ServiceNotifier against a real AF_UNIX datagram socket standing in for systemd's
// NOTIFY_SOCKET: the exact datagrams, the environment it honours, the watchdog rate limit.

#include <doctest/doctest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include "daemon/service_notify.hpp"

namespace {

using flockd::Nanos;
using flockd::daemon::ServiceNotifier;
using namespace std::chrono_literals;

// Saves and restores the variables sd_notify and sd_watchdog_enabled read, so no test
// leaks them into the others (or into the flockd processes other tests spawn).
class EnvGuard {
 public:
  EnvGuard() {
    for (std::size_t i = 0; i < kNames.size(); ++i) {
      const char* v = std::getenv(kNames[i]);
      if (v != nullptr) saved_[i] = std::string(v);
      ::unsetenv(kNames[i]);
    }
  }
  ~EnvGuard() {
    for (std::size_t i = 0; i < kNames.size(); ++i) {
      if (saved_[i]) {
        ::setenv(kNames[i], saved_[i]->c_str(), 1);
      } else {
        ::unsetenv(kNames[i]);
      }
    }
  }
  EnvGuard(const EnvGuard&) = delete;
  EnvGuard& operator=(const EnvGuard&) = delete;

 private:
  static constexpr std::array<const char*, 3> kNames = {"NOTIFY_SOCKET", "WATCHDOG_USEC",
                                                        "WATCHDOG_PID"};
  std::array<std::optional<std::string>, 3> saved_;
};

// A bound datagram socket in a fresh temp dir, removed with it.
class NotifySocket {
 public:
  NotifySocket() {
    std::string base = std::filesystem::temp_directory_path().string();
    if (base.size() > 60) base = "/tmp";  // sun_path holds 107 characters
    std::string tmpl = base + "/flockd-notify-XXXXXX";
    REQUIRE(::mkdtemp(tmpl.data()) != nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/notify.sock";
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    REQUIRE(fd_ >= 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    REQUIRE(path_.size() < sizeof(addr.sun_path));
    std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
    REQUIRE(::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0);
  }
  ~NotifySocket() {
    if (fd_ >= 0) ::close(fd_);
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  const std::string& path() const { return path_; }

  // The next datagram, or nullopt when none arrives within `timeout`.
  std::optional<std::string> receive(std::chrono::milliseconds timeout = 1000ms) const {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) != 1) return std::nullopt;
    std::array<char, 4096> buf{};
    const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    if (n < 0) return std::nullopt;
    return std::string(buf.data(), static_cast<std::size_t>(n));
  }
  // Nothing queued right now.
  bool empty() const { return !receive(0ms).has_value(); }

 private:
  std::string dir_;
  std::string path_;
  int fd_ = -1;
};

void set_env(const char* name, const std::string& value) {
  REQUIRE(::setenv(name, value.c_str(), 1) == 0);
}

}  // namespace

TEST_SUITE("service_notify") {
  TEST_CASE("disabled without NOTIFY_SOCKET: every call is a no-op") {
    EnvGuard env;
    set_env("WATCHDOG_USEC", "2000000");  // ignored without a socket
    ServiceNotifier n = ServiceNotifier::from_environment();
    CHECK_FALSE(n.enabled());
    CHECK_FALSE(n.watchdog_interval().has_value());
    CHECK_FALSE(n.ready("up"));
    CHECK_FALSE(n.status("flying"));
    CHECK_FALSE(n.watchdog());
    CHECK_FALSE(n.stopping("landing"));
    CHECK_FALSE(n.reloading(""));
    CHECK_FALSE(n.extend_timeout(5s));
    CHECK_FALSE(n.watchdog_due(Nanos(0)));
    CHECK_FALSE(n.watchdog_if_due(Nanos(0)));
    CHECK(n.failures() == 0);
    CHECK(n.sent() == 0);

    set_env("NOTIFY_SOCKET", "");  // empty is unset
    CHECK_FALSE(ServiceNotifier::from_environment().enabled());
    CHECK_FALSE(ServiceNotifier().enabled());  // default-constructed: disabled
  }

  TEST_CASE("ready, status, watchdog, stopping: the exact datagrams") {
    EnvGuard env;
    NotifySocket sock;
    set_env("NOTIFY_SOCKET", sock.path());
    ServiceNotifier n = ServiceNotifier::from_environment();
    REQUIRE(n.enabled());
    CHECK_FALSE(n.watchdog_interval().has_value());  // no WATCHDOG_USEC

    CHECK(n.ready("config ok, control socket up, 0/2 radios"));
    CHECK(sock.receive() == "READY=1\nSTATUS=config ok, control socket up, 0/2 radios");
    CHECK(n.ready(""));
    CHECK(sock.receive() == "READY=1");
    CHECK(n.status("flying: 3/3 drones, tick 100 Hz"));
    CHECK(sock.receive() == "STATUS=flying: 3/3 drones, tick 100 Hz");
    CHECK_FALSE(n.status(""));  // nothing to say: nothing sent
    CHECK(n.watchdog());
    CHECK(sock.receive() == "WATCHDOG=1");
    CHECK(n.stopping("SIGTERM: landing 3 drones"));
    CHECK(sock.receive() == "STOPPING=1\nSTATUS=SIGTERM: landing 3 drones");
    CHECK(n.extend_timeout(30s));
    CHECK(sock.receive() == "EXTEND_TIMEOUT_USEC=30000000");
    CHECK(n.extend_timeout(1ns));  // rounded up, never 0
    CHECK(sock.receive() == "EXTEND_TIMEOUT_USEC=1");
    CHECK_FALSE(n.extend_timeout(Nanos(0)));

    CHECK(n.reloading("reloading"));
    const auto reload = sock.receive();
    REQUIRE(reload.has_value());
    CHECK(reload->rfind("RELOADING=1\nMONOTONIC_USEC=", 0) == 0);
    CHECK(reload->size() > std::strlen("RELOADING=1\nMONOTONIC_USEC=\nSTATUS=reloading"));
    CHECK(reload->substr(reload->size() - std::strlen("\nSTATUS=reloading")) ==
          "\nSTATUS=reloading");

    CHECK(sock.empty());
    CHECK(n.sent() == 8);
    CHECK(n.failures() == 0);
    CHECK(n.last_error() == 0);
  }

  TEST_CASE("a status text is one line: no newline or NUL can inject an assignment") {
    EnvGuard env;
    NotifySocket sock;
    set_env("NOTIFY_SOCKET", sock.path());
    ServiceNotifier n = ServiceNotifier::from_environment();
    using namespace std::string_view_literals;
    CHECK(n.status("radio[0] lost\nREADY=1\0x"sv));
    CHECK(sock.receive() == "STATUS=radio[0] lost READY=1 x");
    CHECK(ServiceNotifier::message("STOPPING=1", "a\nb") == "STOPPING=1\nSTATUS=a b");
  }

  TEST_CASE("WATCHDOG_USEC and WATCHDOG_PID are honoured") {
    EnvGuard env;
    NotifySocket sock;
    set_env("NOTIFY_SOCKET", sock.path());

    set_env("WATCHDOG_USEC", "2000000");
    set_env("WATCHDOG_PID", std::to_string(::getpid()));
    ServiceNotifier mine = ServiceNotifier::from_environment();
    REQUIRE(mine.watchdog_interval().has_value());
    CHECK(*mine.watchdog_interval() == 2s);
    CHECK(mine.failures() == 0);

    ::unsetenv("WATCHDOG_PID");  // unset: meant for us
    CHECK(ServiceNotifier::from_environment().watchdog_interval() == Nanos(2s));

    // Another process's watchdog (set for a parent further up the tree): not ours.
    set_env("WATCHDOG_PID", std::to_string(::getpid() + 1));
    ServiceNotifier other = ServiceNotifier::from_environment();
    CHECK(other.enabled());
    CHECK_FALSE(other.watchdog_interval().has_value());
    CHECK_FALSE(other.watchdog_due(Nanos(0)));
    CHECK_FALSE(other.watchdog_if_due(Nanos(0)));
    CHECK(sock.empty());

    // Malformed: no watchdog, counted, never thrown.
    set_env("WATCHDOG_PID", std::to_string(::getpid()));
    set_env("WATCHDOG_USEC", "two seconds");
    ServiceNotifier bad = ServiceNotifier::from_environment();
    CHECK(bad.enabled());
    CHECK_FALSE(bad.watchdog_interval().has_value());
    CHECK(bad.failures() == 1);
    CHECK(bad.last_error() != 0);

    ::unsetenv("WATCHDOG_USEC");
    CHECK_FALSE(ServiceNotifier::from_environment().watchdog_interval().has_value());
  }

  TEST_CASE("the watchdog is fed at most every half interval") {
    EnvGuard env;
    NotifySocket sock;
    set_env("NOTIFY_SOCKET", sock.path());
    set_env("WATCHDOG_USEC", "2000000");
    set_env("WATCHDOG_PID", std::to_string(::getpid()));
    ServiceNotifier n = ServiceNotifier::from_environment();
    REQUIRE(n.watchdog_interval() == Nanos(2s));

    const Nanos t0 = 10s;
    CHECK(n.watchdog_due(t0));  // never sent: due at once
    CHECK(n.watchdog_if_due(t0));
    CHECK(sock.receive() == "WATCHDOG=1");

    // 100 Hz ticks for just under a second: nothing more.
    for (Nanos t = t0 + 10ms; t < t0 + 1s; t += 10ms) {
      CHECK_FALSE(n.watchdog_if_due(t));
    }
    CHECK_FALSE(n.watchdog_due(t0 + 1s - 1ns));
    CHECK(sock.empty());

    CHECK(n.watchdog_due(t0 + 1s));  // exactly half the interval
    CHECK(n.watchdog_if_due(t0 + 1s));
    CHECK(sock.receive() == "WATCHDOG=1");
    CHECK_FALSE(n.watchdog_if_due(t0 + 1500ms));
    CHECK(n.watchdog_if_due(t0 + 2500ms));  // a late tick sends at once, and restarts
    CHECK(sock.receive() == "WATCHDOG=1");
    CHECK_FALSE(n.watchdog_due(t0 + 3s));
    CHECK(n.watchdog_due(t0 + 3500ms));
    CHECK(sock.empty());
    CHECK(n.sent() == 3);
  }

  TEST_CASE("a send that fails is counted, not thrown, and not retried on every tick") {
    EnvGuard env;
    NotifySocket sock;
    set_env("NOTIFY_SOCKET", sock.path() + ".missing");
    set_env("WATCHDOG_USEC", "1000000");
    ServiceNotifier n = ServiceNotifier::from_environment();
    REQUIRE(n.enabled());
    CHECK_FALSE(n.ready("up"));
    CHECK(n.failures() == 1);
    CHECK(n.last_error() == ENOENT);

    CHECK_FALSE(n.watchdog_if_due(Nanos(0)));  // attempted, failed
    CHECK(n.failures() == 2);
    CHECK_FALSE(n.watchdog_if_due(100ms));  // not due yet: no second attempt
    CHECK(n.failures() == 2);
    CHECK(n.watchdog_due(500ms));
    CHECK(n.sent() == 0);
  }
}
