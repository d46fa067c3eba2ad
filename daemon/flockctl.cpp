// flockctl: the command-line client of flockd's control socket (docs/control-protocol.md).
//
//   flockctl [--socket PATH] [--json] [--timeout SECONDS] COMMAND [ARGS...]
//
// One connection, the hello, one request, its reply. Every wait has a deadline, so it never
// hangs; `watch` waits for events without one, until a signal or the daemon goes away.
// Exit status: 0 ok, 1 error reply, 2 cannot connect / timed out / connection lost,
// 64 bad command line.

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <vector>

#include "daemon/scan_table.hpp"

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr int kExitOk = 0;
constexpr int kExitErrorReply = 1;
constexpr int kExitUnavailable = 2;
constexpr int kExitUsage = 64;
constexpr int kExitNoGo = 3;  // preflight: a drone is a no-go

constexpr const char* kDefaultSocket = "/run/flockd/control.sock";
constexpr std::size_t kMaxLine = 64u << 20;  // a reply longer than this is not a reply

// Ends the program with a status and a message on stderr (caught in main).
struct Exit {
  int status;
  std::string message;
};

[[noreturn]] void fail(int status, std::string message) {
  throw Exit{status, std::move(message)};
}

std::string errno_text(int err) {
  return std::error_code(err, std::system_category()).message();
}

std::string compact(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

// --- signals (watch) -----------------------------------------------------------------------

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int sig) {
  g_signal = sig;
}

// SIGINT/SIGTERM are blocked except inside ppoll, so a signal cannot slip in between the
// flag's check and the wait.
struct SignalWait {
  sigset_t during_wait{};
  bool active = false;

  void install() {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    sigprocmask(SIG_BLOCK, &block, &during_wait);
    sigdelset(&during_wait, SIGINT);
    sigdelset(&during_wait, SIGTERM);
    active = true;
  }
};

SignalWait g_signals;

// --- the connection --------------------------------------------------------------------------

// Waits for fd to become ready; false on timeout. deadline nullopt: no deadline.
bool wait_for(int fd, short events, std::optional<Clock::time_point> deadline) {
  for (;;) {
    if (g_signal != 0) return false;
    pollfd p{fd, events, 0};
    timespec ts{};
    timespec* tsp = nullptr;
    if (deadline) {
      const auto left = *deadline - Clock::now();
      if (left <= Clock::duration::zero()) return false;
      const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
      ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
      ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
      tsp = &ts;
    }
    const int r = ::ppoll(&p, 1, tsp, g_signals.active ? &g_signals.during_wait : nullptr);
    if (r > 0) return true;
    if (r == 0) return false;
    if (errno != EINTR) fail(kExitUnavailable, std::string("poll: ") + errno_text(errno));
  }
}

class Connection {
 public:
  Connection(const std::string& path, Clock::time_point deadline) : path_(path) {
    sockaddr_un sa{};
    if (path.empty() || path.size() >= sizeof(sa.sun_path)) {
      fail(kExitUnavailable, "socket path '" + path + "' is empty or too long");
    }
    sa.sun_family = AF_UNIX;
    path.copy(sa.sun_path, sizeof(sa.sun_path) - 1);
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd_ < 0) fail(kExitUnavailable, std::string("socket: ") + errno_text(errno));
    for (;;) {
      if (::connect(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof(sa)) == 0) return;
      const int err = errno;
      if (err == EINTR) continue;
      if (err == EAGAIN) {  // the daemon's backlog is full: try again until the deadline
        if (Clock::now() >= deadline) fail(kExitUnavailable, "timed out connecting to " + path);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      if (err == EINPROGRESS) {
        if (!wait_for(fd_, POLLOUT, deadline)) {
          fail(kExitUnavailable, "timed out connecting to " + path);
        }
        int so = 0;
        socklen_t len = sizeof(so);
        ::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &so, &len);
        if (so == 0) return;
        fail(kExitUnavailable, "cannot connect to " + path + ": " + errno_text(so));
      }
      std::string hint;
      if (err == ENOENT || err == ECONNREFUSED) hint = " (is flockd running? see --socket)";
      fail(kExitUnavailable, "cannot connect to " + path + ": " + errno_text(err) + hint);
    }
  }
  ~Connection() {
    if (fd_ >= 0) ::close(fd_);
  }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  void send_line(const std::string& line, Clock::time_point deadline) {
    std::size_t done = 0;
    while (done < line.size()) {
      const auto n = ::send(fd_, line.data() + done, line.size() - done, MSG_NOSIGNAL);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
      } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
        if (!wait_for(fd_, POLLOUT, deadline)) {
          fail(kExitUnavailable, "timed out sending the request to " + path_);
        }
      } else {
        fail(kExitUnavailable, "lost the connection to " + path_ + ": " + errno_text(errno));
      }
    }
  }

  // The next non-empty line; nullopt on timeout (or a signal). The connection closing is
  // fatal.
  std::optional<std::string> read_line(std::optional<Clock::time_point> deadline) {
    for (;;) {
      if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
        std::string line = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        return line;
      }
      if (buf_.size() > kMaxLine) fail(kExitUnavailable, "the daemon sent an over-long line");
      char chunk[65536];
      const auto n = ::recv(fd_, chunk, sizeof(chunk), 0);
      if (n > 0) {
        buf_.append(chunk, static_cast<std::size_t>(n));
      } else if (n == 0) {
        fail(kExitUnavailable, "the daemon closed the connection");
      } else if (errno == EAGAIN || errno == EINTR) {
        if (!wait_for(fd_, POLLIN, deadline)) return std::nullopt;
      } else {
        fail(kExitUnavailable, "lost the connection to " + path_ + ": " + errno_text(errno));
      }
    }
  }

  // The next message that is a JSON object (anything else is skipped).
  std::optional<std::pair<json, std::string>> read_message(
      std::optional<Clock::time_point> deadline) {
    for (;;) {
      auto line = read_line(deadline);
      if (!line) return std::nullopt;
      json j = json::parse(*line, nullptr, false);
      if (j.is_object()) return std::make_pair(std::move(j), std::move(*line));
    }
  }

 private:
  std::string path_;
  int fd_ = -1;
  std::string buf_;
};

// --- rendering -------------------------------------------------------------------------------

const json* field(const json& obj, const char* key) {
  if (!obj.is_object()) return nullptr;
  const auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) return nullptr;
  return &*it;
}

std::string fixed(double v, int decimals) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(decimals);
  s << v;
  return s.str();
}

// A number with `decimals` decimals, an integer as is, anything else as text.
std::string number(const json* j, int decimals) {
  if (j == nullptr) return "-";
  if (j->is_number_integer()) return compact(*j);
  if (j->is_number()) return fixed(j->get<double>(), decimals);
  if (j->is_string()) return j->get<std::string>();
  return compact(*j);
}

// Any number with `decimals` decimals (an integer too: 0 -> "0.00").
std::string real(const json* j, int decimals) {
  if (j != nullptr && j->is_number()) return fixed(j->get<double>(), decimals);
  return number(j, decimals);
}

std::string text(const json* j) {
  if (j == nullptr) return "-";
  if (j->is_string()) return j->get<std::string>();
  if (j->is_boolean()) return j->get<bool>() ? "yes" : "no";
  return compact(*j);
}

std::string vector3(const json* j) {
  if (j == nullptr) return "-";
  if (!j->is_array()) return text(j);
  std::string s = "[";
  for (std::size_t i = 0; i < j->size(); ++i) {
    if (i > 0) s += ", ";
    s += real(&(*j)[i], 2);
  }
  return s + "]";
}

void print_table(const std::vector<std::vector<std::string>>& rows) {
  std::cout << flockd::daemon::text_table(rows);
}

void print_status(const json& s) {
  if (!s.is_object()) {
    std::cout << compact(s) << '\n';
    return;
  }
  if (field(s, "state") != nullptr || field(s, "t") != nullptr) {
    std::string state = "state:     " + text(field(s, "state"));
    if (const json* t = field(s, "t")) state += "  (t = " + real(t, 3) + " s)";
    std::cout << state << '\n';
  }
  if (const json* vc = field(s, "vc")) {
    std::string line = "vc:        ";
    if (!vc->is_object()) {
      line += text(vc);
    } else {
      line += "position " + vector3(field(*vc, "position"));
      if (const json* yaw = field(*vc, "yaw_deg")) line += "  yaw " + real(yaw, 1) + " deg";
      if (const json* v = field(*vc, "velocity")) line += "  velocity " + vector3(v);
    }
    std::cout << line << '\n';
  }
  if (const json* f = field(s, "formation")) {
    std::string line = "formation: ";
    if (!f->is_object()) {
      line += text(f);
    } else {
      line += text(field(*f, "shape"));
      if (const json* slots = field(*f, "slots")) line += ", " + number(slots, 0) + " slots";
    }
    std::cout << line << '\n';
  }
  if (const json* st = field(s, "stream")) {
    std::string line = "stream:    ";
    if (!st->is_object()) {
      line += text(st);
    } else {
      std::vector<std::string> parts;
      if (const json* r = field(*st, "rate_hz")) parts.push_back(number(r, 0) + " Hz");
      if (const json* t = field(*st, "ticks")) parts.push_back(number(t, 0) + " ticks");
      if (const json* l = field(*st, "late_ticks")) parts.push_back(number(l, 0) + " late");
      if (const json* l = field(*st, "lateness_ms"); l && l->is_object()) {
        std::string late = "lateness";
        for (const char* k : {"p50", "p99", "max"}) {
          if (const json* v = field(*l, k)) late += std::string(" ") + k + " " + real(v, 2);
        }
        parts.push_back(late + " ms");
      }
      for (std::size_t i = 0; i < parts.size(); ++i) line += (i ? ", " : "") + parts[i];
    }
    std::cout << line << '\n';
  }
  if (const json* drones = field(s, "drones"); drones && drones->is_array()) {
    std::vector<std::vector<std::string>> rows = {
        {"DRONE", "LINK", "ATTACHED", "REFERENCE", "POSITION", "ACK", "LATENCY", "RADIO"}};
    for (const json& d : *drones) {
      const json* ack = field(d, "ack_rate");
      std::string ack_text = "-";
      if (ack != nullptr) {
        ack_text = ack->is_number() ? fixed(ack->get<double>() * 100.0, 1) + "%" : text(ack);
      }
      const json* lat = field(d, "latency_ms");
      rows.push_back({text(field(d, "name")), text(field(d, "link")), text(field(d, "attached")),
                      vector3(field(d, "reference")), vector3(field(d, "position")), ack_text,
                      lat != nullptr ? real(lat, 1) + " ms" : "-", text(field(d, "radio"))});
    }
    std::cout << "drones:    " << drones->size() << '\n';
    if (!drones->empty()) print_table(rows);
  }
  if (const json* radios = field(s, "radios"); radios && radios->is_array() && !radios->empty()) {
    std::vector<std::vector<std::string>> rows = {{"RADIO", "STATE", "SERIAL"}};
    for (const json& r : *radios) {
      rows.push_back({text(field(r, "id")), text(field(r, "state")), text(field(r, "serial"))});
    }
    std::cout << "radios:    " << radios->size() << '\n';
    print_table(rows);
  }
}

// One row per drone: its verdict and each check's value and verdict, then the reasons of
// every no-go.
void print_preflight(const json& r) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> reasons;
  const json* drones = field(r, "drones");
  if (drones == nullptr || !drones->is_array()) return print_status(r);
  for (const json& d : *drones) {
    std::vector<std::string> row{
        text(field(d, "drone")),
        field(d, "go") != nullptr && *field(d, "go") == true ? "GO" : "NO-GO"};
    const json* checks = field(d, "checks");
    for (const json& c : checks != nullptr && checks->is_array() ? *checks : json::array()) {
      const std::string verdict = text(field(c, "verdict"));
      const std::string mark = verdict == "go" ? "" : verdict == "no_go" ? " (no-go)" : " (?)";
      row.push_back(text(field(c, "check")) + " " + text(field(c, "value")) + mark);
      if (verdict != "go" && field(c, "detail") != nullptr) {
        reasons.push_back(text(field(d, "drone")) + " " + text(field(c, "check")) + ": " +
                          text(field(c, "detail")) + (verdict == "no_go" ? "" : " (unchecked)"));
      }
    }
    rows.push_back(std::move(row));
  }
  print_table(rows);
  for (const auto& line : reasons) std::cout << "  " << line << '\n';
  std::cout << "  " << text(field(r, "go")) << " go, " << text(field(r, "no_go"))
            << " no-go (mission.min_drones " << text(field(r, "min_drones")) << ")\n";
}

void print_result(const json& result) {
  std::cout << "ok\n";
  if (result.is_object()) {
    for (const auto& [key, value] : result.items()) {
      std::cout << key << ": " << (value.is_string() ? value.get<std::string>() : compact(value))
                << '\n';
    }
  } else if (!result.is_null()) {
    std::cout << compact(result) << '\n';
  }
}

void print_event(const json& e) {
  std::string line = "t=" + real(field(e, "t"), 3) + " " + text(field(e, "kind"));
  for (const auto& [key, value] : e.items()) {
    if (key == "type" || key == "t" || key == "kind") continue;
    line += " " + key + "=" + (value.is_string() ? value.get<std::string>() : compact(value));
  }
  std::cout << line << '\n';
}

// --- command line ----------------------------------------------------------------------------

// "3" -> 3, "0.5" -> 0.5, "[0,0,1]" -> [0,0,1]; anything else stays a string.
json parse_value(const std::string& v) {
  if (!v.empty() && v.find_first_not_of("0123456789+-.eE") == std::string::npos) {
    char* end = nullptr;
    errno = 0;
    const long long i = std::strtoll(v.c_str(), &end, 10);
    if (errno == 0 && end == v.c_str() + v.size()) return i;
    errno = 0;
    const double d = std::strtod(v.c_str(), &end);
    if (errno == 0 && end == v.c_str() + v.size() && std::isfinite(d)) return d;
  }
  if (!v.empty() && (v.front() == '[' || v.front() == '{')) {
    json j = json::parse(v, nullptr, false);
    if (!j.is_discarded()) return j;
  }
  return v;
}

std::optional<double> parse_number(const std::string& v) {
  const json j = parse_value(v);
  if (j.is_number()) return j.get<double>();
  return std::nullopt;
}

json read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(kExitUsage, path + ": cannot read: " + errno_text(errno));
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    json j = json::parse(ss.str());
    if (!j.is_object()) fail(kExitUsage, path + ": a trajectory must be a JSON object");
    return j;
  } catch (const json::exception& e) {
    fail(kExitUsage, path + ": " + e.what());
  }
}

struct Invocation {
  std::string socket = kDefaultSocket;
  bool json_output = false;
  double timeout = 5.0;
  json request;  // without an id unless `raw` gave one
  bool watch = false;
  bool status = false;     // human output: the status block
  bool preflight = false;  // human output: the preflight table; exit 3 on a no-go
  bool scan = false;       // waits for the scan's event; its table; exit 3 unless all found
  bool web_url = false;    // status, then the live view's address with the token read
};

// The live view's address with its token (docs/live-view.md): read from the token file
// status names, so only who may read that file (the socket's group) gets a working URL.
void print_web_url(const json& status) {
  const json* web = field(status, "web");
  if (web == nullptr || !web->is_object()) {
    fail(kExitErrorReply, "the live view is not enabled (web.enabled: true in the config)");
  }
  const std::string path = web->value("token_file", std::string());
  std::ifstream in(path);
  std::string token;
  if (!in || !std::getline(in, token) || token.empty()) {
    fail(kExitErrorReply, "cannot read the token file " + path +
                              " (it is readable by the control socket's group only)");
  }
  std::cout << "http://" << web->value("listen", std::string()) << "/#token=" << token << '\n';
}

// The reply to the request with this id (skipping events); fails on an error reply.
json wait_reply(Connection& conn, const Invocation& inv, const json& id,
                Clock::time_point deadline) {
  for (;;) {
    auto msg = conn.read_message(deadline);
    if (!msg) fail(kExitUnavailable, "timed out waiting for the reply from " + inv.socket);
    const json& m = msg->first;
    if (m.value("type", json()) != "reply") continue;
    const bool ok = m.value("ok", json(false)) == true;
    const json rid = m.contains("id") ? m["id"] : json();
    // A reply without id is the server's answer to a request it could not read.
    if (rid != id && !(rid.is_null() && !ok)) continue;
    if (!ok) {
      const json* e = field(m, "error");
      if (inv.json_output) std::cout << compact(m) << std::endl;
      fail(kExitErrorReply,
           text(e ? field(*e, "code") : nullptr) + ": " + text(e ? field(*e, "message") : nullptr));
    }
    return m.contains("result") ? m["result"] : json::object();
  }
}

// flockctl scan: subscribed to `scan` events before asking, so the result cannot pass by;
// then waits for the event of this scan, as long as the daemon said the sweeps take.
int run_scan(Connection& conn, const Invocation& inv, Clock::time_point deadline) {
  conn.send_line(
      compact(json{{"cmd", "subscribe"}, {"events", {"scan"}}, {"id", "subscribe"}}) + "\n",
      deadline);
  wait_reply(conn, inv, "subscribe", deadline);
  conn.send_line(compact(json{{"cmd", "scan"}, {"id", 1}}) + "\n", deadline);
  const json started = wait_reply(conn, inv, 1, deadline);
  const json number = started.value("scan", json());
  const double eta = started.value("eta_s", 0.0);
  const auto until = std::max(
      deadline, Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(std::min(3.0 * eta + 10.0, 1e5))));
  for (;;) {
    auto msg = conn.read_message(until);
    if (!msg) fail(kExitUnavailable, "timed out waiting for scan " + text(&number) + "'s result");
    const json& m = msg->first;
    if (m.value("type", json()) != "event" || m.value("kind", json()) != "scan" ||
        m.value("scan", json()) != number) {
      continue;
    }
    const json result = m.value("result", json::object());
    if (inv.json_output) {
      std::cout << compact(result) << '\n';
    } else {
      std::cout << flockd::daemon::scan_table(result);
    }
    std::cout.flush();
    const json* summary = field(result, "summary");
    const json* all = summary ? field(*summary, "all_found") : nullptr;
    return all != nullptr && *all == true ? kExitOk : kExitNoGo;
  }
}

int run(const Invocation& inv) {
  const auto deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(
                         std::chrono::duration<double>(std::min(inv.timeout, 1e6)));
  Connection conn(inv.socket, deadline);

  auto hello = conn.read_message(deadline);
  if (!hello) fail(kExitUnavailable, "timed out waiting for the daemon's hello on " + inv.socket);
  const json& h = hello->first;
  const json* type = field(h, "type");
  if (type != nullptr && *type == "error") {
    const json* e = field(h, "error");
    fail(kExitUnavailable,
         text(e ? field(*e, "code") : nullptr) + ": " + text(e ? field(*e, "message") : nullptr));
  }
  if (type == nullptr || *type != "hello") {
    fail(kExitUnavailable, "not a flockd control socket (no hello): " + inv.socket);
  }
  const json* proto = field(h, "proto");
  const json* major = proto ? field(*proto, "major") : nullptr;
  if (major == nullptr || !major->is_number_integer() || major->get<int>() != 1) {
    fail(kExitUnavailable,
         "unsupported protocol version " + text(proto) + " (flockctl speaks 1.x)");
  }

  if (inv.scan) return run_scan(conn, inv, deadline);

  json request = inv.request;
  json id = 1;
  if (request.is_object()) {
    if (const auto it = request.find("id"); it != request.end()) {
      id = *it;
    } else {
      request["id"] = id;
    }
  }
  conn.send_line(compact(request) + "\n", deadline);
  const json result = wait_reply(conn, inv, id, deadline);
  if (!inv.watch) {
    if (inv.json_output) {
      std::cout << compact(result) << '\n';
    } else if (inv.web_url) {
      print_web_url(result);
    } else if (inv.status) {
      print_status(result);
    } else if (inv.preflight) {
      print_preflight(result);
    } else {
      print_result(result);
    }
    std::cout.flush();
    if (inv.preflight && result.value("no_go", 0) > 0) return kExitNoGo;
    return kExitOk;
  }

  // watch: events until a signal or the daemon goes away.
  for (;;) {
    auto msg = conn.read_message(std::nullopt);
    if (!msg) {
      if (g_signal != 0) return kExitOk;
      continue;
    }
    if (msg->first.value("type", json()) != "event") continue;
    if (inv.json_output) {
      std::cout << msg->second << '\n';
    } else {
      print_event(msg->first);
    }
    std::cout.flush();
    if (!std::cout) return kExitOk;  // stdout closed (e.g. | head): nothing more to do
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);
  CLI::App app{"flockctl: command a running flockd through its control socket"};
  Invocation inv;
  if (const char* env = std::getenv("FLOCKD_SOCKET"); env != nullptr && *env != '\0') {
    inv.socket = env;
  }
  app.add_option("--socket", inv.socket,
                 "the daemon's control socket (default: $FLOCKD_SOCKET, else " +
                     std::string(kDefaultSocket) + ")");
  app.add_flag("--json", inv.json_output, "print the reply's result (or events) as JSON lines");
  app.add_option("--timeout", inv.timeout, "seconds to wait for the connection and the reply")
      ->check(CLI::PositiveNumber);
  app.require_subcommand(1);
  app.fallthrough();  // the options above are accepted after the command too

  auto simple = [&](const char* name, const char* help) { return app.add_subcommand(name, help); };
  simple("status", "mission state, virtual centroid, stream and drones");
  simple("metrics", "the flight's metrics so far");
  simple("web-url",
         "the live view's address with its command token (needs read access to the token "
         "file: the control socket's group)");
  simple("preflight",
         "check every drone on the ground (link, params, position, battery): go or no-go; "
         "exit 3 on a no-go");
  simple("scan",
         "find the dongles and the drones: each drone where its URI says, elsewhere (wrong "
         "channel, rate), or silent; Crazyflies the config does not know; exit 3 unless every "
         "drone is found");
  simple("takeoff", "take off every attached drone");
  simple("assemble", "move the drones into the formation");
  simple("pause", "hold the virtual centroid where it is");
  simple("resume", "continue the trajectory");

  std::string trajectory_file;
  auto* go = app.add_subcommand("go", "fly the trajectory (the configured one, or --trajectory)");
  go->add_option("--trajectory", trajectory_file, "a JSON file holding a trajectory object");

  std::string shape;
  std::vector<std::string> shape_params;
  auto* formation = app.add_subcommand("formation", "change the formation: SHAPE [KEY=VALUE...]");
  formation->add_option("shape", shape, "the shape type (e.g. polygon, line, grid)")->required();
  formation->add_option("params", shape_params, "shape parameters, KEY=VALUE");

  std::string drone;
  auto* attach = app.add_subcommand("attach", "attach a drone to the formation");
  attach->add_option("drone", drone, "the drone's name")->required();
  auto* detach = app.add_subcommand("detach", "detach a drone from the formation");
  detach->add_option("drone", drone, "the drone's name")->required();
  auto* land = app.add_subcommand("land", "land every drone, or one");
  land->add_option("drone", drone, "the drone's name");
  auto* estop = app.add_subcommand("estop", "emergency stop: every drone, or one");
  estop->add_option("drone", drone, "the drone's name");

  auto* sim = app.add_subcommand("sim", "inject faults into the simulation");
  sim->require_subcommand(1);
  std::string fault, fault_value, radio_id;
  auto* sim_fault = sim->add_subcommand(
      "fault", "NAME FAULT [VALUE]: dead, alive, loss, latency, reboot, battery, signal, occluded");
  sim_fault->add_option("drone", drone, "the drone's name")->required();
  sim_fault
      ->add_option("fault", fault, "dead, alive, loss, latency, reboot, battery, signal, occluded")
      ->required()
      ->check(CLI::IsMember(
          {"dead", "alive", "loss", "latency", "reboot", "battery", "signal", "occluded"}));
  sim_fault->add_option(
      "value", fault_value,
      "a number (loss: probability 0..1, latency, occluded: seconds, battery: volts, "
      "signal: dBm)");
  std::string down_for;
  auto* sim_mocap = sim->add_subcommand("mocap_down", "SECONDS: the mock mocap sends nothing");
  sim_mocap->add_option("seconds", down_for, "for how long, (0, 3600]")->required();
  auto* sim_dongle = sim->add_subcommand("dongle", "ID FAULT: unplug, replug, stall");
  sim_dongle->add_option("radio", radio_id, "the dongle's radio id")->required();
  sim_dongle->add_option("fault", fault, "unplug, replug, stall")
      ->required()
      ->check(CLI::IsMember({"unplug", "replug", "stall"}));

  std::string raw_text;
  auto* raw = app.add_subcommand("raw", "send a JSON request as is");
  raw->add_option("request", raw_text, "the request, e.g. '{\"cmd\":\"status\"}'")->required();

  std::vector<std::string> kinds;
  auto* watch = app.add_subcommand("watch", "print events until interrupted: [KIND...]");
  watch->add_option("kinds", kinds, "only these kinds (state, link, attach, detach, ...)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUsage;
  }

  try {
    CLI::App* cmd = app.get_subcommands().front();
    const std::string name = cmd->get_name();
    json& req = inv.request;
    if (cmd == go) {
      req = {{"cmd", "go"}};
      if (!trajectory_file.empty()) req["trajectory"] = read_json_file(trajectory_file);
    } else if (cmd == formation) {
      json s = {{"type", shape}};
      for (const auto& p : shape_params) {
        const auto eq = p.find('=');
        if (eq == std::string::npos || eq == 0) {
          fail(kExitUsage, "formation: expected KEY=VALUE, got '" + p + "'");
        }
        s[p.substr(0, eq)] = parse_value(p.substr(eq + 1));
      }
      req = {{"cmd", "formation"}, {"shape", s}};
    } else if (cmd == attach || cmd == detach || cmd == land || cmd == estop) {
      req = {{"cmd", name}};
      if (!drone.empty()) req["drone"] = drone;
    } else if (cmd == sim) {
      CLI::App* sub = sim->get_subcommands().front();
      req = {{"cmd", "sim.fault"}, {"fault", fault}};
      if (sub == sim_fault) {
        req["drone"] = drone;
        if (!fault_value.empty()) {
          const auto v = parse_number(fault_value);
          if (!v) fail(kExitUsage, "sim fault: VALUE must be a number, got '" + fault_value + "'");
          req["value"] = *v;
        }
      } else if (sub == sim_mocap) {
        const auto v = parse_number(down_for);
        if (!v)
          fail(kExitUsage, "sim mocap_down: SECONDS must be a number, got '" + down_for + "'");
        req = {{"cmd", "sim.fault"}, {"fault", "mocap_down"}, {"value", *v}};
      } else {
        const json id = parse_value(radio_id);
        if (!id.is_number_integer()) {
          fail(kExitUsage, "sim dongle: ID must be an integer, got '" + radio_id + "'");
        }
        req["radio"] = id;
      }
    } else if (cmd == raw) {
      req = json::parse(raw_text, nullptr, false);
      if (req.is_discarded()) fail(kExitUsage, "raw: not valid JSON: " + raw_text);
    } else if (cmd == watch) {
      req = {{"cmd", "subscribe"}};
      if (!kinds.empty()) req["events"] = kinds;
      inv.watch = true;
      g_signals.install();
    } else {
      req = {{"cmd", name}};
      if (name == "web-url") {
        req = {{"cmd", "status"}};
        inv.web_url = true;
      }
      inv.status = name == "status";
      inv.preflight = name == "preflight";
      inv.scan = name == "scan";
    }
    return run(inv);
  } catch (const Exit& e) {
    std::cout.flush();
    if (!e.message.empty()) std::cerr << "flockctl: " << e.message << std::endl;
    return e.status;
  } catch (const std::exception& e) {
    std::cerr << "flockctl: " << e.what() << std::endl;
    return kExitUnavailable;
  }
}
