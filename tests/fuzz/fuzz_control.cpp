// libFuzzer harness for the control protocol (docs/control-protocol.md): the real line parser
// and reply writer of the control socket (daemon/control_server.hpp: parse_request_line,
// reply_line) and the real dispatcher, Station::command, against a simulated station: the
// flight of tests/fuzz/fuzz_control.yaml (three Crazyflies on the mock radio) on a simulated
// clock, created afresh for every input so that a crash input replays alone.
//
// The input is text, one line at a time:
//   - "@<seconds>": let the simulated station run that long (at most 20 s), so that commands
//     hit the mission in different states (taking off, flying, landing, ...);
//   - any other line: a request line as a client sends it. It goes through the server's
//     parser; a request goes to Station::command (subscribe/unsubscribe are the socket's own,
//     not the station's: they only go through the parser), and the station runs 0.1 s.
// At most 64 lines and 40 s of simulated time per input (the rest is ignored).
//
// Oracles, besides ASan/UBSan: every reply line is a JSON object with "type":"reply", the
// request's id, and either "ok":true and a "result" object, or "ok":false and an "error"
// whose code is one the protocol documents (the parser's bad_request, the station's
// unknown_command, invalid_state, not_found, bad_request, infeasible, outside_arena, misplaced)
// and a message;
// never "internal" (an exception escaping the handler: a bug). Every event is an object with a
// string "kind" and a finite "t" that serialises to a JSON line. The station keeps ticking:
// every tick runs, and after the input it still ticks and answers status.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "config/config_loader.hpp"
#include "daemon/control_server.hpp"
#include "daemon/station.hpp"

namespace {

using namespace flockd;
using json = nlohmann::json;

constexpr std::size_t kMaxLines = 64;
constexpr double kMaxSimulatedS = 40.0;
constexpr double kMaxWaitS = 20.0;
constexpr double kAfterRequestS = 0.1;
constexpr double kConnectTimeoutS = 5.0;

[[noreturn]] void fail(std::string_view what, std::string_view detail) {
  std::fprintf(stderr, "fuzz_control: %.*s\n  %.*s\n", static_cast<int>(what.size()), what.data(),
               static_cast<int>(detail.size()), detail.data());
  std::abort();
}

const config::FlightConfig& flight() {
  static const config::FlightConfig cfg = [] {
    auto loaded = config::load_config(FLOCKD_FUZZ_CONTROL_CONFIG);
    if (!loaded) fail("cannot load " FLOCKD_FUZZ_CONTROL_CONFIG, config::to_string(loaded.error()));
    return *loaded;
  }();
  return cfg;
}

// The codes a reply may carry (docs/control-protocol.md "Error codes"; Station::command).
const std::set<std::string, std::less<>>& station_codes() {
  static const std::set<std::string, std::less<>> codes = {
      "bad_request", "unknown_command", "invalid_state", "not_found",
      "infeasible",  "outside_arena",   "misplaced",     "preflight"};
  return codes;
}

// One reply line, as the server would send it, checked.
void check_reply(const std::string& line, const json& id, bool parser_rejected) {
  if (line.empty() || line.back() != '\n') fail("reply does not end its line", line);
  json reply;
  try {
    reply = json::parse(std::string_view(line).substr(0, line.size() - 1));
  } catch (const json::exception& e) {
    fail(std::string("reply is not JSON: ") + e.what(), line);
  }
  if (!reply.is_object()) fail("reply is not an object", line);
  if (reply.value("type", "") != "reply") fail("reply without \"type\":\"reply\"", line);
  if (!reply.contains("id") || reply["id"] != id) fail("reply id is not the request's", line);
  const auto ok = reply.find("ok");
  if (ok == reply.end() || !ok->is_boolean()) fail("reply without a boolean \"ok\"", line);
  if (ok->get<bool>()) {
    if (parser_rejected) fail("the parser rejected the line, the reply says ok", line);
    const auto result = reply.find("result");
    if (result == reply.end() || !result->is_object())
      fail("ok reply without a result object", line);
    if (reply.contains("error")) fail("ok reply with an error", line);
    return;
  }
  const auto error = reply.find("error");
  if (error == reply.end() || !error->is_object())
    fail("error reply without an error object", line);
  const auto code = error->find("code");
  const auto message = error->find("message");
  if (code == error->end() || !code->is_string()) fail("error without a string code", line);
  if (message == error->end() || !message->is_string()) fail("error without a message", line);
  const std::string& c = code->get_ref<const std::string&>();
  if (parser_rejected ? c != "bad_request" : station_codes().count(c) == 0) {
    fail("undocumented error code", line);
  }
  if (reply.contains("result")) fail("error reply with a result", line);
}

void check_event(const json& event) {
  if (!event.is_object())
    fail("event is not an object", event.dump(-1, ' ', false, json::error_handler_t::replace));
  const auto kind = event.find("kind");
  const auto t = event.find("t");
  const std::string text = event.dump(-1, ' ', false, json::error_handler_t::replace);
  if (kind == event.end() || !kind->is_string() || kind->get_ref<const std::string&>().empty()) {
    fail("event without a kind", text);
  }
  if (t == event.end() || !t->is_number() || !std::isfinite(t->get<double>())) {
    fail("event without a finite t", text);
  }
  // As ControlServer::publish_event sends it.
  json sent = event;
  sent["type"] = "event";
  const std::string line = sent.dump(-1, ' ', false, json::error_handler_t::replace);
  try {
    if (!json::parse(line).is_object()) fail("event line is not an object", line);
  } catch (const json::exception& e) {
    fail(std::string("event line is not JSON: ") + e.what(), line);
  }
}

// The station on its simulated clock, ticked as StationLoop ticks it.
class Harness {
 public:
  Harness() {
    daemon::StationOptions options;
    options.simulated_clock = true;
    auto created = daemon::Station::create(flight(), options);
    if (!created) fail("Station::create failed", created.error());
    station_ = std::move(*created);
    station_->set_event_sink([](const json& e) { check_event(e); });
    station_->start();
    // Commands on a station still connecting are all invalid_state: start where they count.
    while (station_->mission().state() == daemon::MissionState::connecting &&
           simulated_s() < kConnectTimeoutS) {
      tick();
    }
  }
  ~Harness() { station_->shutdown(); }
  Harness(const Harness&) = delete;
  Harness& operator=(const Harness&) = delete;

  double simulated_s() const { return static_cast<double>(k_) * station_->period_s(); }

  void run_for(double seconds) {
    const auto ticks = static_cast<std::int64_t>(std::llround(seconds / station_->period_s()));
    for (std::int64_t i = 0; i < ticks && simulated_s() < kMaxSimulatedS; ++i) tick();
  }

  void request(std::string_view line) {
    auto parsed = daemon::parse_request_line(line);
    if (!parsed) return;  // blank: no reply
    if (!parsed->has_value()) {
      const daemon::RejectedRequest& r = parsed->error();
      check_reply(daemon::reply_line(r.id, unexpected(r.error)), r.id, true);
      return;
    }
    const daemon::ParsedRequest& req = parsed->value();
    if (req.cmd == "subscribe" || req.cmd == "unsubscribe") return;  // the socket's own
    Result<json, daemon::ControlError> outcome =
        unexpected(daemon::ControlError{"internal", "not run"});
    try {
      // As flockd's handler (daemon/main.cpp) calls it.
      auto r = station_->command(req.cmd, req.body, daemon::CommandOrigin{"uid 0 pid 0"});
      if (r) {
        outcome = std::move(*r);
      } else {
        outcome = unexpected(daemon::ControlError{r.error().code, r.error().message});
      }
    } catch (const std::exception& e) {
      fail(std::string("Station::command threw (the client would get \"internal\"): ") + e.what(),
           line);
    }
    check_reply(daemon::reply_line(req.id, std::move(outcome)), req.id, false);
  }

  // After the input: the station still ticks, its clock follows and it reports its state.
  void check_alive() {
    for (int i = 0; i < 50; ++i) tick();
    const json status = station_->status();
    const std::string text = status.dump(-1, ' ', false, json::error_handler_t::replace);
    if (!status.is_object() || !status.contains("state") || !status["state"].is_string()) {
      fail("status has no state", text);
    }
    const double expected_t = static_cast<double>(k_ - 1) * station_->period_s();
    // The clock is at the last tick's deadline or a little past it (the exchange then on
    // the air, which an injected latency of up to 1 s may lengthen).
    if (!status.contains("t") || !status["t"].is_number() ||
        status["t"].get<double>() < expected_t - 1e-3 ||
        status["t"].get<double>() > expected_t + 2.5) {
      fail("status time is not the last tick's", text);
    }
  }

 private:
  void tick() {
    const Nanos deadline = station_->epoch() + from_seconds(station_->period_s()) * k_;
    station_->advance_to(deadline);
    // The radios (mock dongle, simulated Crazyflies) ran up to the deadline: none is stuck.
    if (station_->clock().now() < deadline) fail("the radios did not reach the tick's time", "");
    station_->tick(deadline, deadline);
    ++k_;
  }

  std::unique_ptr<daemon::Station> station_;
  std::int64_t k_ = 0;
};

std::optional<double> wait_seconds(std::string_view line) {
  if (line.empty() || line.front() != '@') return std::nullopt;
  const std::string text(line.substr(1));
  char* end = nullptr;
  const double s = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || !std::isfinite(s) || s < 0.0) return 0.0;
  return std::min(s, kMaxWaitS);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // The station logs every command and state change: thousands of lines a second here.
  if (std::getenv("FLOCKD_FUZZ_LOG") == nullptr) spdlog::set_level(spdlog::level::off);
  (void)flight();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  Harness h;
  std::size_t start = 0;
  for (std::size_t lines = 0; start <= input.size() && lines < kMaxLines; ++lines) {
    if (h.simulated_s() >= kMaxSimulatedS) break;
    std::size_t end = input.find('\n', start);
    if (end == std::string_view::npos) end = input.size();
    const std::string_view line = input.substr(start, end - start);
    start = end + 1;
    if (const auto wait = wait_seconds(line)) {
      h.run_for(*wait);
    } else {
      h.request(line);
      h.run_for(kAfterRequestS);
    }
  }
  h.check_alive();
  return 0;
}
