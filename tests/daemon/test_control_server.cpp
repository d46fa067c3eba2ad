// The control socket (daemon/control_server.*) with real UNIX sockets, and flockctl
// against it. The io_context is polled from the test thread: every wait has a deadline.
#include "daemon/control_server.hpp"

#include <doctest/doctest.h>
#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace {

using flockd::daemon::ControlError;
using flockd::daemon::ControlHandler;
using flockd::daemon::ControlRequest;
using flockd::daemon::ControlServer;
using flockd::daemon::ControlServerConfig;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

// Runs ready handlers for at most about 1 ms.
void pump(boost::asio::io_context& io) {
  if (io.stopped()) io.restart();
  if (io.run_for(1ms) == 0 && io.stopped()) std::this_thread::sleep_for(200us);
}

bool pump_until(boost::asio::io_context& io, const std::function<bool()>& done,
                std::chrono::milliseconds timeout = 1000ms) {
  const auto deadline = Clock::now() + timeout;
  while (!done()) {
    if (Clock::now() > deadline) return false;
    pump(io);
  }
  return true;
}

struct TempDir {
  TempDir() {
    char tmpl[] = "/tmp/flockd-ctl-XXXXXX";
    REQUIRE(::mkdtemp(tmpl) != nullptr);
    path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string path;
};

// Logs off during these tests (connects, disconnects, slow clients are expected).
struct QuietLogs {
  QuietLogs() : saved(spdlog::get_level()) { spdlog::set_level(spdlog::level::off); }
  ~QuietLogs() { spdlog::set_level(saved); }
  spdlog::level::level_enum saved;
};

int connect_unix(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  REQUIRE(fd >= 0);
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  path.copy(sa.sun_path, sizeof(sa.sun_path) - 1);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof(sa)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// A bound, listening socket that never accepts (a daemon that never answers).
int listen_unix(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  REQUIRE(fd >= 0);
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  path.copy(sa.sun_path, sizeof(sa.sun_path) - 1);
  REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof(sa)) == 0);
  REQUIRE(::listen(fd, 4) == 0);
  return fd;
}

// A client on a real socket; its waits pump the server's io_context.
class TestClient {
 public:
  TestClient(boost::asio::io_context& io, const std::string& path)
      : io_(io), fd_(connect_unix(path)) {}
  ~TestClient() { close(); }
  TestClient(const TestClient&) = delete;
  TestClient& operator=(const TestClient&) = delete;

  bool connected() const { return fd_ >= 0; }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  void shutdown_write() const { ::shutdown(fd_, SHUT_WR); }

  // False when the server closed the connection first.
  bool send(std::string_view data, std::chrono::milliseconds timeout = 1000ms) {
    const auto deadline = Clock::now() + timeout;
    while (!data.empty()) {
      const auto n = ::send(fd_, data.data(), data.size(), MSG_NOSIGNAL);
      if (n > 0) {
        data.remove_prefix(static_cast<std::size_t>(n));
      } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
        if (Clock::now() > deadline) return false;
        pump(io_);
      } else {
        return false;
      }
    }
    return true;
  }
  bool send_json(const json& j) { return send(j.dump() + "\n"); }

  // The next line, parsed; nullopt on timeout or end of stream.
  std::optional<json> read(std::chrono::milliseconds timeout = 1000ms) {
    const auto line = read_line(timeout);
    if (!line) return std::nullopt;
    return json::parse(*line);
  }

  std::optional<std::string> read_line(std::chrono::milliseconds timeout = 1000ms) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
        std::string line = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return line;
      }
      if (eof_ || !fill()) {
        if (eof_ || Clock::now() > deadline) return std::nullopt;
        pump(io_);
      }
    }
  }

  // The reply to a request (events before it are kept for read()).
  json request(const json& req) {
    REQUIRE(send_json(req));
    std::vector<std::string> others;
    for (;;) {
      auto line = read_line();
      REQUIRE(line.has_value());
      json j = json::parse(*line);
      if (j["type"] == "reply") {
        for (auto it = others.rbegin(); it != others.rend(); ++it) buf_.insert(0, *it + "\n");
        return j;
      }
      others.push_back(*line);
    }
  }

  // Reads and discards until the server closes the connection.
  bool wait_closed(std::chrono::milliseconds timeout = 1000ms) {
    const auto deadline = Clock::now() + timeout;
    while (!eof_) {
      buf_.clear();
      if (!fill()) {
        if (Clock::now() > deadline) return false;
        pump(io_);
      }
    }
    return true;
  }

  bool eof() const { return eof_; }

 private:
  // Reads what is there; false when nothing was.
  bool fill() {
    char chunk[65536];
    const auto n = ::recv(fd_, chunk, sizeof(chunk), 0);
    if (n > 0) {
      buf_.append(chunk, static_cast<std::size_t>(n));
      return true;
    }
    if (n == 0 || (errno != EAGAIN && errno != EINTR)) eof_ = true;
    return false;
  }

  boost::asio::io_context& io_;
  int fd_;
  std::string buf_;
  bool eof_ = false;
};

const json kStatus = json::parse(R"({
  "state":"flying","t":12.3,"vc":{"position":[0,0,1],"yaw_deg":0,"velocity":[0.5,0,0]},
  "formation":{"shape":"polygon","slots":3},
  "stream":{"rate_hz":100,"ticks":1234,"late_ticks":0,
            "lateness_ms":{"p50":0.05,"p99":0.2,"max":0.4}},
  "drones":[{"name":"cf1","link":"ok","attached":true,"reference":[0,0,1],
             "position":[0,0,1.01],"ack_rate":0.99,"latency_ms":1.2,"radio":0},
            {"name":"cf2","link":"lost","attached":false}],
  "radios":[{"id":0,"state":"running","serial":"MOCK0"}]})");

// A server on a fresh socket with a handler that echoes, fails and throws on command.
struct Fixture {
  explicit Fixture(ControlServerConfig cfg = {}) {
    path = dir.path + "/control.sock";
    cfg.socket_path = path;
    config = cfg;
    auto s = ControlServer::open(io, cfg, handler(), hello_info());
    REQUIRE_MESSAGE(s.has_value(), (s.has_value() ? "" : s.error()));
    server = std::move(s).value();
  }

  static json hello_info() { return {{"server", "flockd"}, {"version", "0.1.0"}, {"pid", 42}}; }

  ControlHandler handler() {
    return [this](const ControlRequest& r) -> flockd::Result<json, ControlError> {
      seen.push_back(r);
      if (r.cmd == "echo") return json{{"cmd", r.cmd}, {"body", r.body}};
      if (r.cmd == "status") return status;
      if (r.cmd == "fail") return flockd::unexpected(ControlError{"invalid_state", "not now"});
      if (r.cmd == "throw") throw std::runtime_error("a bug");
      if (r.cmd == "emit") {
        server->publish_event(r.body.at("event"));
        return json{{"emitted", true}};
      }
      if (r.cmd == "null") return json();
      return flockd::unexpected(ControlError{"unknown_command", "unknown command '" + r.cmd + "'"});
    };
  }

  // A connected client that has read its hello.
  std::unique_ptr<TestClient> client() {
    auto c = std::make_unique<TestClient>(io, path);
    REQUIRE(c->connected());
    const auto hello = c->read();
    REQUIRE(hello.has_value());
    REQUIRE((*hello)["type"] == "hello");
    return c;
  }

  QuietLogs quiet;
  TempDir dir;
  boost::asio::io_context io;
  std::string path;
  ControlServerConfig config;
  json status = kStatus;
  std::vector<ControlRequest> seen;
  std::unique_ptr<ControlServer> server;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// flockctl as a child process; stdout and stderr go to files in dir.
struct Ctl {
  pid_t pid = -1;
  std::string out_path, err_path;
  Clock::time_point started;
};

struct CtlResult {
  int status = -1;  // exit status; -1: killed or still running at the deadline
  std::string out, err;
  double seconds = 0;
};

Ctl start_ctl(const std::string& dir, const std::vector<std::string>& args,
              const std::vector<std::string>& extra_env = {}) {
  static int counter = 0;
  Ctl c;
  const std::string stem = dir + "/ctl" + std::to_string(++counter);
  c.out_path = stem + ".out";
  c.err_path = stem + ".err";
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, c.out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addopen(&fa, 2, c.err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  std::vector<std::string> argv_s = {FLOCKCTL_EXE};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::string_view(*e).rfind("FLOCKD_SOCKET=", 0) != 0) env_s.emplace_back(*e);
  }
  env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);
  c.started = Clock::now();
  const int r = ::posix_spawn(&c.pid, FLOCKCTL_EXE, &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  REQUIRE(r == 0);
  return c;
}

// Waits for the child (pumping io, when given, so a server in this process answers).
CtlResult finish_ctl(Ctl& c, boost::asio::io_context* io,
                     std::chrono::milliseconds timeout = 5000ms) {
  CtlResult r;
  const auto deadline = c.started + timeout;
  int st = 0;
  for (;;) {
    const pid_t w = ::waitpid(c.pid, &st, WNOHANG);
    if (w == c.pid) {
      r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      break;
    }
    if (Clock::now() > deadline) {
      ::kill(c.pid, SIGKILL);
      ::waitpid(c.pid, &st, 0);
      break;
    }
    if (io != nullptr) {
      pump(*io);
    } else {
      std::this_thread::sleep_for(1ms);
    }
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - c.started).count();
  r.out = slurp(c.out_path);
  r.err = slurp(c.err_path);
  return r;
}

CtlResult run_ctl(Fixture& f, const std::vector<std::string>& args) {
  std::vector<std::string> all = {"--socket", f.path};
  all.insert(all.end(), args.begin(), args.end());
  auto c = start_ctl(f.dir.path, all);
  return finish_ctl(c, &f.io);
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// The request a flockctl command line sends (without its id); the test handler knows none of
// these commands, so flockctl exits 1.
json sent_by(Fixture& f, const std::vector<std::string>& args) {
  f.seen.clear();
  const auto r = run_ctl(f, args);
  CHECK(r.status == 1);
  REQUIRE(f.seen.size() == 1);
  CHECK(f.seen[0].id == 1);
  json body = f.seen[0].body;
  body.erase("id");
  return body;
}

// Each command line is a usage error: exit 64 and a message, before any connection. (They
// run at once: no server is involved.)
void expect_usage_errors(const std::vector<std::vector<std::string>>& lines) {
  TempDir dir;
  std::vector<Ctl> running;
  for (const auto& args : lines) {
    std::vector<std::string> all = {"--socket", dir.path + "/nobody.sock"};
    all.insert(all.end(), args.begin(), args.end());
    running.push_back(start_ctl(dir.path, all));
  }
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto r = finish_ctl(running[i], nullptr);
    std::string joined;
    for (const auto& a : lines[i]) joined += a + " ";
    CHECK_MESSAGE(r.status == 64, joined, r.err);
    CHECK_MESSAGE(!r.err.empty(), joined);
  }
}

}  // namespace

TEST_SUITE("control_server") {
  TEST_CASE("a client gets the hello with the protocol version and hello_info") {
    Fixture f;
    TestClient c(f.io, f.path);
    REQUIRE(c.connected());
    const auto hello = c.read();
    REQUIRE(hello.has_value());
    CHECK((*hello)["type"] == "hello");
    CHECK((*hello)["proto"] == json({{"major", 1}, {"minor", 0}}));
    CHECK((*hello)["server"] == "flockd");
    CHECK((*hello)["version"] == "0.1.0");
    CHECK((*hello)["pid"] == 42);
    CHECK((*hello)["client"].is_number_integer());
    CHECK(f.server->clients() == 1);
    CHECK(f.server->stats().accepted == 1);
  }

  TEST_CASE("a reply echoes the id; without one it is null") {
    Fixture f;
    auto c = f.client();
    auto r = c->request({{"id", 7}, {"cmd", "echo"}, {"x", 1}});
    CHECK(r["type"] == "reply");
    CHECK(r["id"] == 7);
    CHECK(r["ok"] == true);
    CHECK(r["result"]["body"]["x"] == 1);
    REQUIRE(f.seen.size() == 1);
    CHECK(f.seen[0].cmd == "echo");
    CHECK(f.seen[0].id == 7);
    CHECK(f.seen[0].body["x"] == 1);

    r = c->request({{"id", "abc"}, {"cmd", "echo"}});
    CHECK(r["id"] == "abc");
    r = c->request({{"cmd", "echo"}});
    CHECK(r.contains("id"));
    CHECK(r["id"].is_null());
    CHECK(r["ok"] == true);

    SUBCASE("a null result is an empty object") {
      r = c->request({{"id", 1}, {"cmd", "null"}});
      CHECK(r["result"] == json::object());
    }
    SUBCASE("several lines in one write, a line split across writes, CRLF, blank lines") {
      REQUIRE(
          c->send("{\"id\":1,\"cmd\":\"echo\"}\n\n   \r\n{\"id\":2,\"cmd\":\"echo\"}\r\n{\"id\""));
      auto a = c->read();
      auto b = c->read();
      REQUIRE(a.has_value());
      REQUIRE(b.has_value());
      CHECK((*a)["id"] == 1);
      CHECK((*b)["id"] == 2);
      for (int i = 0; i < 5; ++i) pump(f.io);
      REQUIRE(c->send(":3,\"cmd\":\"echo\"}\n"));
      auto d = c->read();
      REQUIRE(d.has_value());
      CHECK((*d)["id"] == 3);
      CHECK((*d)["ok"] == true);
      CHECK(f.server->stats().errors == 0);
    }
  }

  TEST_CASE("malformed requests get bad_request and the connection goes on") {
    Fixture f;
    auto c = f.client();
    auto bad = [&](const std::string& line) {
      REQUIRE(c->send(line + "\n"));
      auto r = c->read();
      REQUIRE(r.has_value());
      CHECK((*r)["type"] == "reply");
      CHECK((*r)["ok"] == false);
      CHECK((*r)["error"]["code"] == "bad_request");
      CHECK((*r)["error"]["message"].is_string());
      return *r;
    };
    auto r = bad("{\"id\":1,\"cmd\":");
    CHECK(r["id"].is_null());
    CHECK(contains(r["error"]["message"], "column"));
    r = bad("not json at all");
    r = bad("[1,2,3]");
    CHECK(contains(r["error"]["message"], "object"));
    r = bad("{\"id\":4}");
    CHECK(r["id"] == 4);
    CHECK(contains(r["error"]["message"], "cmd"));
    r = bad("{\"id\":5,\"cmd\":17}");
    CHECK(r["id"] == 5);
    r = bad("{\"id\":{\"a\":1},\"cmd\":\"echo\"}");
    CHECK(contains(r["error"]["message"], "id"));
    r = bad("{\"id\":6,\"cmd\":\"subscribe\",\"events\":\"link\"}");
    CHECK(r["id"] == 6);
    CHECK(f.seen.empty());  // none reached the handler

    const auto ok = c->request({{"id", 9}, {"cmd", "echo"}});
    CHECK(ok["ok"] == true);
    CHECK(ok["id"] == 9);
    CHECK(f.server->stats().errors == 7);
    CHECK(f.server->stats().requests == 8);
  }

  TEST_CASE("the handler's errors pass through; an exception becomes internal") {
    Fixture f;
    auto c = f.client();
    auto r = c->request({{"id", 1}, {"cmd", "fly_to_the_moon"}});
    CHECK(r["ok"] == false);
    CHECK(r["error"]["code"] == "unknown_command");
    CHECK(contains(r["error"]["message"], "fly_to_the_moon"));
    r = c->request({{"id", 2}, {"cmd", "fail"}});
    CHECK(r["error"] == json({{"code", "invalid_state"}, {"message", "not now"}}));
    r = c->request({{"id", 3}, {"cmd", "throw"}});
    CHECK(r["id"] == 3);
    CHECK(r["ok"] == false);
    CHECK(r["error"]["code"] == "internal");
    r = c->request({{"id", 4}, {"cmd", "echo"}});
    CHECK(r["ok"] == true);
    auto other = f.client();
    CHECK(other->request({{"id", 5}, {"cmd", "echo"}})["ok"] == true);
  }

  TEST_CASE("a line over max_line_bytes: line_too_long, then closed; others go on") {
    ControlServerConfig cfg;
    cfg.max_line_bytes = 1024;
    Fixture f(cfg);
    auto other = f.client();
    auto c = f.client();
    std::string line;
    SUBCASE("a complete line") {
      line = "{\"cmd\":\"echo\",\"pad\":\"" + std::string(2000, 'x') + "\"}\n";
    }
    SUBCASE("no newline yet") {
      line = std::string(5000, ' ');
    }
    SUBCASE("exactly the limit is fine, one more is not") {
      std::string ok = "{\"id\":1,\"cmd\":\"echo\",\"pad\":\"\"}";
      ok.insert(ok.size() - 2, std::string(1024 - ok.size(), 'y'));
      REQUIRE(ok.size() == 1024);
      CHECK(c->request(json::parse(ok))["ok"] == true);
      line = ok;
      line.insert(line.size() - 2, "z");
      line += "\n";
    }
    c->send(line);  // may fail part way once the server has closed
    auto r = c->read();
    REQUIRE(r.has_value());
    CHECK((*r)["type"] == "reply");
    CHECK((*r)["ok"] == false);
    CHECK((*r)["error"]["code"] == "line_too_long");
    CHECK(c->wait_closed());
    CHECK(f.server->stats().oversize_lines == 1);
    CHECK(pump_until(f.io, [&] { return f.server->clients() == 1; }));
    CHECK(other->request({{"id", 2}, {"cmd", "echo"}})["ok"] == true);
    auto again = f.client();
    CHECK(again->request({{"id", 3}, {"cmd", "echo"}})["ok"] == true);
  }

  TEST_CASE("max_clients + 1: the extra one gets an error line and is closed") {
    ControlServerConfig cfg;
    cfg.max_clients = 2;
    Fixture f(cfg);
    auto a = f.client();
    auto b = f.client();
    TestClient extra(f.io, f.path);
    REQUIRE(extra.connected());
    const auto e = extra.read();
    REQUIRE(e.has_value());
    CHECK((*e)["type"] == "error");
    CHECK((*e)["error"]["code"] == "too_many_clients");
    CHECK(extra.wait_closed());
    CHECK(f.server->stats().rejected_full == 1);
    CHECK(a->request({{"id", 1}, {"cmd", "echo"}})["ok"] == true);
    CHECK(b->request({{"id", 2}, {"cmd", "echo"}})["ok"] == true);
    CHECK(f.server->clients() == 2);

    // A slot freed is a slot again.
    a->close();
    REQUIRE(pump_until(f.io, [&] { return f.server->clients() == 1; }));
    auto c = f.client();
    CHECK(c->request({{"id", 3}, {"cmd", "echo"}})["ok"] == true);
  }

  TEST_CASE("a slow client is disconnected, its output bounded; others are still answered") {
    ControlServerConfig cfg;
    cfg.max_output_bytes = 256 * 1024;
    Fixture f(cfg);
    auto slow = f.client();
    auto fast = f.client();
    REQUIRE(slow->request({{"id", 1}, {"cmd", "subscribe"}})["ok"] == true);
    const json event = {{"kind", "state"}, {"t", 1.0}, {"data", std::string(32 * 1024, 'x')}};
    bool answered_while_backed_up = false;
    for (int i = 0; i < 256 && f.server->stats().slow_disconnects == 0; ++i) {
      f.server->publish_event(event);
      CHECK(f.server->stats().queued_bytes <= cfg.max_output_bytes);
      f.io.poll();
      if (!answered_while_backed_up && f.server->stats().queued_bytes > 64 * 1024) {
        // The slow client's queue is full of events: a request of another client is
        // answered at once all the same.
        const auto t0 = Clock::now();
        CHECK(fast->request({{"id", 2}, {"cmd", "estop"}})["id"] == 2);
        CHECK(Clock::now() - t0 < 500ms);
        answered_while_backed_up = true;
      }
    }
    CHECK(answered_while_backed_up);
    CHECK(f.server->stats().slow_disconnects == 1);
    CHECK(f.server->stats().queued_bytes == 0);
    CHECK(f.server->clients() == 1);
    CHECK(slow->wait_closed());
    CHECK(fast->request({{"id", 3}, {"cmd", "echo"}})["ok"] == true);
  }

  TEST_CASE("subscribe: events with the type set, filtered by kind; unsubscribe stops them") {
    Fixture f;
    auto all = f.client();
    auto links = f.client();
    auto none = f.client();
    auto r = all->request({{"id", 1}, {"cmd", "subscribe"}});
    CHECK(r["result"]["subscribed"] == true);
    r = links->request({{"id", 2}, {"cmd", "subscribe"}, {"events", {"link", "estop"}}});
    CHECK(r["result"]["subscribed"] == true);
    CHECK(f.server->subscribers() == 2);

    f.server->publish_event({{"kind", "state"}, {"t", 1.0}, {"from", "idle"}, {"to", "flying"}});
    f.server->publish_event({{"kind", "link"}, {"t", 2.0}, {"drone", "cf1"}, {"to", "lost"}});
    f.server->publish_event({{"t", 2.5}});  // no kind: unfiltered subscribers only
    // Published from inside a command (the daemon's estop does this).
    r = none->request({{"id", 3}, {"cmd", "emit"}, {"event", {{"kind", "estop"}, {"t", 3.0}}}});
    CHECK(r["ok"] == true);

    auto kinds = [](TestClient& c, std::size_t n) {
      std::vector<std::string> k;
      for (std::size_t i = 0; i < n; ++i) {
        auto e = c.read();
        REQUIRE(e.has_value());
        CHECK((*e)["type"] == "event");
        k.push_back((*e).value("kind", std::string("-")));
      }
      return k;
    };
    CHECK(kinds(*all, 4) == std::vector<std::string>{"state", "link", "-", "estop"});
    CHECK(kinds(*links, 2) == std::vector<std::string>{"link", "estop"});
    CHECK(!none->read(50ms).has_value());

    r = all->request({{"id", 4}, {"cmd", "unsubscribe"}});
    CHECK(r["result"]["subscribed"] == false);
    CHECK(f.server->subscribers() == 1);
    f.server->publish_event({{"kind", "link"}, {"t", 5.0}});
    auto e = links->read();
    REQUIRE(e.has_value());
    CHECK((*e)["t"] == 5.0);
    CHECK(!all->read(50ms).has_value());
  }

  TEST_CASE("a client that half-closes still gets its replies, then is closed") {
    Fixture f;
    auto c = f.client();
    REQUIRE(c->send("{\"id\":1,\"cmd\":\"echo\"}\n{\"id\":2,\"cmd\":\"status\"}\n"));
    c->shutdown_write();
    auto a = c->read();
    auto b = c->read();
    REQUIRE(a.has_value());
    REQUIRE(b.has_value());
    CHECK((*a)["id"] == 1);
    CHECK((*b)["result"]["state"] == "flying");
    CHECK(c->wait_closed());
    CHECK(pump_until(f.io, [&] { return f.server->clients() == 0; }));
  }

  TEST_CASE("every request carries the peer's credentials (SO_PEERCRED)") {
    Fixture f;
    auto c = f.client();
    REQUIRE(c->request({{"id", 1}, {"cmd", "echo"}})["ok"] == true);
    REQUIRE(f.seen.size() == 1);
    CHECK(f.seen[0].peer.pid == ::getpid());
    CHECK(f.seen[0].peer.uid == ::getuid());
    CHECK(f.seen[0].peer.gid == ::getgid());
    CHECK(f.seen[0].client >= 1);
  }

  TEST_CASE("the socket file: mode, group, and removed by the destructor") {
    SUBCASE("mode 0660 by default") {
      Fixture f;
      struct stat st {};
      REQUIRE(::stat(f.path.c_str(), &st) == 0);
      CHECK(S_ISSOCK(st.st_mode));
      CHECK((st.st_mode & 07777) == 0660);
    }
    SUBCASE("another mode and the process's own group by name") {
      const group* g = ::getgrgid(::getgid());
      REQUIRE(g != nullptr);
      ControlServerConfig cfg;
      cfg.mode = 0600;
      cfg.group = g->gr_name;
      Fixture f(cfg);
      struct stat st {};
      REQUIRE(::stat(f.path.c_str(), &st) == 0);
      CHECK((st.st_mode & 07777) == 0600);
      CHECK(st.st_gid == ::getgid());
    }
    SUBCASE("an unknown group is an error, no file left") {
      QuietLogs quiet;
      TempDir dir;
      boost::asio::io_context io;
      ControlServerConfig cfg;
      cfg.socket_path = dir.path + "/control.sock";
      cfg.group = "no-such-group-flockd-test";
      auto s = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE(!s.has_value());
      CHECK(contains(s.error(), "unknown group"));
      CHECK(!fs::exists(cfg.socket_path));
    }
    SUBCASE("the destructor closes the clients and unlinks the file") {
      Fixture f;
      auto c = f.client();
      REQUIRE(fs::exists(f.path));
      f.server.reset();
      CHECK(!fs::exists(f.path));
      CHECK(c->wait_closed());
    }
  }

  TEST_CASE("a stale socket file is replaced, a live one is refused, anything else kept") {
    QuietLogs quiet;
    TempDir dir;
    boost::asio::io_context io;
    ControlServerConfig cfg;
    cfg.socket_path = dir.path + "/control.sock";
    SUBCASE("stale: bound once, nobody listening any more") {
      ::close(listen_unix(cfg.socket_path));
      REQUIRE(fs::is_socket(cfg.socket_path));
      auto s = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE_MESSAGE(s.has_value(), (s.has_value() ? "" : s.error()));
      TestClient c(io, cfg.socket_path);
      REQUIRE(c.connected());
      CHECK(c.read().has_value());
    }
    SUBCASE("live: another server answers") {
      auto first = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE(first.has_value());
      auto second = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE(!second.has_value());
      CHECK(contains(second.error(), "socket in use"));
      // The first is untouched.
      REQUIRE(fs::is_socket(cfg.socket_path));
      TestClient c(io, cfg.socket_path);
      REQUIRE(c.connected());
      auto hello = c.read();
      REQUIRE(hello.has_value());
      CHECK((*hello)["type"] == "hello");
    }
    SUBCASE("a regular file is not a socket: an error, and it stays") {
      std::ofstream(cfg.socket_path) << "precious";
      auto s = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE(!s.has_value());
      CHECK(contains(s.error(), "not a socket"));
      CHECK(slurp(cfg.socket_path) == "precious");
    }
    SUBCASE("a missing directory is an error") {
      cfg.socket_path = dir.path + "/no/such/dir/control.sock";
      auto s = ControlServer::open(io, cfg, nullptr, {});
      REQUIRE(!s.has_value());
      CHECK(contains(s.error(), cfg.socket_path));
    }
  }

  // --- flockctl against a server in this process ---------------------------------------------

  TEST_CASE("flockctl status: human block and --json") {
    Fixture f;
    auto r = run_ctl(f, {"status"});
    CHECK(r.status == 0);
    CHECK(contains(r.out, "flying"));
    CHECK(contains(r.out, "polygon"));
    CHECK(contains(r.out, "100 Hz"));
    CHECK(contains(r.out, "cf1"));
    CHECK(contains(r.out, "cf2"));
    CHECK(contains(r.out, "MOCK0"));
    CHECK(contains(r.out, "99.0%"));
    CHECK(r.err.empty());

    r = run_ctl(f, {"--json", "status"});
    CHECK(r.status == 0);
    CHECK(json::parse(r.out) == kStatus);
    CHECK(std::count(r.out.begin(), r.out.end(), '\n') == 1);

    // Options after the command, too.
    r = run_ctl(f, {"status", "--json"});
    CHECK(r.status == 0);
    CHECK(json::parse(r.out) == kStatus);
  }

  TEST_CASE("flockctl status: another shape is printed as far as it goes, never a crash") {
    Fixture f;
    CtlResult r;
    for (const char* odd :
         {R"({"state":null,"vc":[1,2],"stream":"x","drones":[1,{"name":3,"position":"up"}]})",
          R"({"drones":{"cf1":{}},"radios":[null],"formation":7,"vc":{"position":null}})",
          R"([1,2,3])", R"({})"}) {
      f.status = json::parse(odd);
      r = run_ctl(f, {"status"});
      CHECK_MESSAGE(r.status == 0, odd);
      CHECK(r.err.empty());
    }
  }

  TEST_CASE("flockctl: other commands print ok and the result; simple commands") {
    Fixture f;
    auto r = run_ctl(f, {"raw", R"({"cmd":"echo","x":1})"});
    CHECK(r.status == 0);
    CHECK(r.out.rfind("ok\n", 0) == 0);
    CHECK(contains(r.out, "cmd: echo"));
    for (const char* simple : {"metrics", "takeoff", "assemble", "pause", "resume", "go"}) {
      CHECK(sent_by(f, {simple}) == json({{"cmd", simple}}));
    }
  }

  TEST_CASE("flockctl: formation, attach, detach, land, estop requests") {
    Fixture f;
    CHECK(sent_by(f,
                  {"formation", "polygon", "d_max=1.5", "slots=3", "name=tri", "center=[0,0,1]"}) ==
          json::parse(R"({"cmd":"formation","shape":{"type":"polygon","d_max":1.5,"slots":3,
                          "name":"tri","center":[0,0,1]}})"));
    CHECK(sent_by(f, {"attach", "cf2"}) == json({{"cmd", "attach"}, {"drone", "cf2"}}));
    CHECK(sent_by(f, {"detach", "cf2"}) == json({{"cmd", "detach"}, {"drone", "cf2"}}));
    CHECK(sent_by(f, {"land"}) == json({{"cmd", "land"}}));
    CHECK(sent_by(f, {"land", "cf1"}) == json({{"cmd", "land"}, {"drone", "cf1"}}));
    CHECK(sent_by(f, {"estop"}) == json({{"cmd", "estop"}}));
    CHECK(sent_by(f, {"estop", "cf3"}) == json({{"cmd", "estop"}, {"drone", "cf3"}}));
  }

  TEST_CASE("flockctl: sim faults, go --trajectory, raw with its own id") {
    Fixture f;
    CHECK(sent_by(f, {"sim", "fault", "cf1", "dead"}) ==
          json({{"cmd", "sim.fault"}, {"drone", "cf1"}, {"fault", "dead"}}));
    CHECK(sent_by(f, {"sim", "fault", "cf1", "loss", "0.25"}) ==
          json({{"cmd", "sim.fault"}, {"drone", "cf1"}, {"fault", "loss"}, {"value", 0.25}}));
    CHECK(sent_by(f, {"sim", "dongle", "1", "unplug"}) ==
          json({{"cmd", "sim.fault"}, {"radio", 1}, {"fault", "unplug"}}));

    const std::string traj = f.dir.path + "/traj.json";
    std::ofstream(traj) << R"({"waypoints":[[0,0,1],[5,0,1]],"max_speed":0.5})";
    CHECK(sent_by(f, {"go", "--trajectory", traj}) ==
          json::parse(
              R"({"cmd":"go","trajectory":{"waypoints":[[0,0,1],[5,0,1]],"max_speed":0.5}})"));

    f.seen.clear();
    const auto r = run_ctl(f, {"--json", "raw", R"({"id":"mine","cmd":"echo"})"});
    CHECK(r.status == 0);
    REQUIRE(f.seen.size() == 1);
    CHECK(f.seen[0].id == "mine");
    CHECK(json::parse(r.out)["cmd"] == "echo");
  }

  TEST_CASE("flockctl: an error reply exits 1 with code and message on stderr") {
    Fixture f;
    auto r = run_ctl(f, {"raw", R"({"cmd":"fail"})"});
    CHECK(r.status == 1);
    CHECK(contains(r.err, "flockctl: invalid_state: not now"));
    r = run_ctl(f, {"--json", "takeoff"});
    CHECK(r.status == 1);
    const auto reply = json::parse(r.out);
    CHECK(reply["ok"] == false);
    CHECK(reply["error"]["code"] == "unknown_command");
    // A request the server cannot read is answered with a null id: still ours.
    r = run_ctl(f, {"raw", "[1,2]"});
    CHECK(r.status == 1);
    CHECK(contains(r.err, "bad_request"));
  }

  TEST_CASE("flockctl: no server exits 2 at once; a silent one after --timeout") {
    TempDir dir;
    auto c = start_ctl(dir.path, {"--socket", dir.path + "/nobody.sock", "status"});
    auto r = finish_ctl(c, nullptr);
    CHECK(r.status == 2);
    CHECK(r.seconds < 2.0);  // at once, not after the 5 s default timeout
    CHECK(contains(r.err, "cannot connect"));

    // Listening, never accepting nor writing.
    const std::string silent = dir.path + "/silent.sock";
    const int fd = listen_unix(silent);
    c = start_ctl(dir.path, {"--socket", silent, "--timeout", "0.4", "status"});
    r = finish_ctl(c, nullptr);
    ::close(fd);
    CHECK(r.status == 2);
    CHECK(r.seconds >= 0.35);
    CHECK(r.seconds < 2.5);  // the 0.4 s given (and process start-up), not the default 5 s
    CHECK(contains(r.err, "timed out"));
  }

  TEST_CASE("flockctl: a full server is exit 2 with its message") {
    ControlServerConfig cfg;
    cfg.max_clients = 1;
    Fixture f(cfg);
    auto a = f.client();
    auto r = run_ctl(f, {"status"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "too_many_clients"));
  }

  TEST_CASE("flockctl: a bad command line exits 64 without connecting") {
    expect_usage_errors({{},
                         {"frobnicate"},
                         {"formation"},
                         {"attach"},
                         {"sim"},
                         {"--timeout", "abc", "status"},
                         {"--timeout", "-1", "status"},
                         {"status", "extra"}});
    TempDir dir;
    auto c = start_ctl(dir.path, {"--help"});
    const auto r = finish_ctl(c, nullptr);
    CHECK(r.status == 0);
    CHECK(contains(r.out, "watch"));
  }

  TEST_CASE("flockctl: bad values exit 64 without connecting") {
    expect_usage_errors({{"formation", "polygon", "novalue"},
                         {"sim", "fault", "cf1", "explode"},
                         {"sim", "fault", "cf1", "loss", "lots"},
                         {"sim", "dongle", "x", "unplug"},
                         {"sim", "dongle", "0", "melt"},
                         {"raw", "{not json"},
                         {"go", "--trajectory", "/nonexistent/flockd-test/missing.json"}});
  }

  TEST_CASE("flockctl: FLOCKD_SOCKET names the socket; --socket wins over it") {
    Fixture f;
    auto c = start_ctl(f.dir.path, {"--json", "status"}, {"FLOCKD_SOCKET=" + f.path});
    auto r = finish_ctl(c, &f.io);
    CHECK(r.status == 0);
    CHECK(json::parse(r.out)["state"] == "flying");
    c = start_ctl(f.dir.path, {"--socket", f.dir.path + "/nobody.sock", "status"},
                  {"FLOCKD_SOCKET=" + f.path});
    r = finish_ctl(c, &f.io);
    CHECK(r.status == 2);
  }

  TEST_CASE("flockctl watch: filtered events, one line each; SIGINT exits 0") {
    Fixture f;
    auto wait_lines = [&](Ctl& c, std::size_t n) {
      return pump_until(
          f.io,
          [&] {
            const auto out = slurp(c.out_path);
            return static_cast<std::size_t>(std::count(out.begin(), out.end(), '\n')) >= n;
          },
          5000ms);
    };
    SUBCASE("--json: the events verbatim") {
      auto c = start_ctl(f.dir.path, {"--socket", f.path, "--json", "watch", "link", "estop"});
      REQUIRE(pump_until(
          f.io, [&] { return f.server->subscribers() == 1; }, 5000ms));
      f.server->publish_event({{"kind", "state"}, {"t", 1.0}, {"from", "idle"}, {"to", "flying"}});
      f.server->publish_event(
          {{"kind", "link"}, {"t", 1.5}, {"drone", "cf1"}, {"from", "ok"}, {"to", "lost"}});
      f.server->publish_event({{"kind", "estop"}, {"t", 2.0}});
      REQUIRE(wait_lines(c, 2));
      ::kill(c.pid, SIGINT);
      const auto r = finish_ctl(c, &f.io);
      CHECK(r.status == 0);
      std::istringstream lines(r.out);
      std::string line;
      std::vector<json> events;
      while (std::getline(lines, line)) events.push_back(json::parse(line));
      REQUIRE(events.size() == 2);
      CHECK(events[0] == json({{"type", "event"},
                               {"kind", "link"},
                               {"t", 1.5},
                               {"drone", "cf1"},
                               {"from", "ok"},
                               {"to", "lost"}}));
      CHECK(events[1]["kind"] == "estop");
    }
    SUBCASE("human: t=... kind fields; SIGTERM exits 0 too") {
      auto c = start_ctl(f.dir.path, {"--socket", f.path, "watch"});
      REQUIRE(pump_until(
          f.io, [&] { return f.server->subscribers() == 1; }, 5000ms));
      f.server->publish_event(
          {{"kind", "link"}, {"t", 1.5}, {"drone", "cf1"}, {"from", "ok"}, {"to", "lost"}});
      REQUIRE(wait_lines(c, 1));
      ::kill(c.pid, SIGTERM);
      const auto r = finish_ctl(c, &f.io);
      CHECK(r.status == 0);
      CHECK(r.out == "t=1.500 link drone=cf1 from=ok to=lost\n");
    }
    SUBCASE("the daemon going away exits 2") {
      auto c = start_ctl(f.dir.path, {"--socket", f.path, "watch"});
      REQUIRE(pump_until(
          f.io, [&] { return f.server->subscribers() == 1; }, 5000ms));
      f.server.reset();
      const auto r = finish_ctl(c, &f.io);
      CHECK(r.status == 2);
      CHECK(contains(r.err, "closed"));
    }
  }
}
