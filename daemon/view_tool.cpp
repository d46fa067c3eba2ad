// flockd-view: the live view's page over a flight recording (docs/live-view.md), with
// play, pause, seek and speed, so a flight is reviewed the way it was watched.

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <boost/asio.hpp>
#include <cmath>
#include <fstream>
#include <iostream>

#include "config/config_loader.hpp"
#include "daemon/live_view.hpp"
#include "daemon/recording_reader.hpp"
#include "web/web_server.hpp"

namespace {

using namespace flockd;
using nlohmann::json;

constexpr int kNoInputExit = 66;    // EX_NOINPUT
constexpr int kDataErrorExit = 65;  // EX_DATAERR
constexpr int kUnavailableExit = 69;
constexpr double kMinSpeed = 0.1, kMaxSpeed = 10.0;

// Where the replay is: a playhead on the recording's clock, moved by the wall clock times
// the speed while playing.
class ReplayPlayer {
 public:
  explicit ReplayPlayer(double duration) : duration_(duration) {}

  void advance(double wall_s) {
    if (!playing_) return;
    t_ = std::min(duration_, t_ + wall_s * speed_);
    if (t_ >= duration_) playing_ = false;  // the end: stays on the last frame
  }
  void play() {
    if (t_ >= duration_) t_ = 0.0;  // play at the end starts over
    playing_ = true;
  }
  void pause() { playing_ = false; }
  void seek(double t) { t_ = std::clamp(t, 0.0, duration_); }
  void set_speed(double x) { speed_ = x; }
  double t() const { return t_; }

  json state() const {
    return {{"playing", playing_}, {"speed", speed_}, {"duration", duration_}, {"t", t_}};
  }

 private:
  double duration_;
  double t_ = 0.0;
  double speed_ = 1.0;
  bool playing_ = true;
};

std::string reply(const json& id, json result) {
  return json{{"type", "reply"}, {"id", id}, {"ok", true}, {"result", std::move(result)}}.dump();
}

std::string error(const json& id, const std::string& code, const std::string& message) {
  return json{{"type", "reply"},
              {"id", id},
              {"ok", false},
              {"error", {{"code", code}, {"message", message}}}}
      .dump();
}

std::optional<double> number_field(const json& request, const char* key) {
  const auto it = request.find(key);
  if (it == request.end() || !it->is_number()) return std::nullopt;
  const double v = it->get<double>();
  return std::isfinite(v) ? std::optional<double>(v) : std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"flockd-view: the live view's page over a flight recording (docs/live-view.md)"};
  std::string recording_path, config_path, listen = "127.0.0.1:8080";
  double rate_hz = 10.0;
  app.add_option("recording", recording_path, "the flight's recording (recording.path, CSV)")
      ->required();
  app.add_option("--listen", listen, "address:port to serve on (port 0: any free one)");
  app.add_option("--config", config_path, "the flight's config: draws its arena and pads");
  app.add_option("--rate", rate_hz, "frames a second")->check(CLI::Range(1.0, 50.0));
  CLI11_PARSE(app, argc, argv);
  // stdout is the serving line alone (scripts read the address from it); logs go to stderr.
  spdlog::set_default_logger(spdlog::stderr_color_mt("flockd-view"));

  std::ifstream in(recording_path);
  if (!in) {
    std::cerr << "flockd-view: cannot open " << recording_path << '\n';
    return kNoInputExit;
  }
  auto recording = daemon::read_recording(in, recording_path);
  if (!recording) {
    std::cerr << "flockd-view: " << recording.error() << '\n';
    return kDataErrorExit;
  }
  if (!recording->dropped_last_line.empty()) {
    std::cerr << "flockd-view: warning: " << recording->dropped_last_line
              << " (a last line cut short: dropped)\n";
  }
  if (recording->ticks.empty()) {
    std::cerr << "flockd-view: " << recording_path << ": no rows\n";
    return kDataErrorExit;
  }
  std::optional<config::FlightConfig> cfg;
  if (!config_path.empty()) {
    auto loaded = config::load_config(config_path);
    if (!loaded) {
      std::cerr << config::to_string(loaded.error());
      return config::kConfigErrorExit;
    }
    cfg = std::move(*loaded);
  }

  boost::asio::io_context io;
  ReplayPlayer player(recording->duration());
  web::WebServerConfig wc;
  wc.listen = listen;
  json hello{{"server", "flockd-view"},
             {"mode", "replay"},
             {"rate_hz", rate_hz},
             {"commands", true},
             {"scene", daemon::replay_scene(*recording, cfg ? &*cfg : nullptr)}};
  auto server = web::WebServer::open(io, wc, std::move(hello), nullptr);
  if (!server) {
    std::cerr << "flockd-view: " << server.error() << '\n';
    return kUnavailableExit;
  }
  auto publish = [&] {
    const auto* tick = daemon::tick_at(*recording, player.t());
    json frame = daemon::replay_frame(*recording, *tick);
    frame["replay"] = player.state();
    (*server)->publish_frame(std::move(frame));
  };
  (*server)->set_handler([&](const json& request) {
    const json id = request.contains("id") ? request["id"] : json(nullptr);
    const std::string cmd = request["cmd"].get<std::string>();
    if (cmd == "play") {
      player.play();
    } else if (cmd == "pause") {
      player.pause();
    } else if (cmd == "seek") {
      const auto t = number_field(request, "t");
      if (!t) return error(id, "bad_request", "seek needs \"t\", a number of seconds");
      player.seek(*t);
    } else if (cmd == "speed") {
      const auto x = number_field(request, "x");
      if (!x || *x < kMinSpeed || *x > kMaxSpeed) {
        return error(id, "bad_request", "speed needs \"x\" in [0.1, 10]");
      }
      player.set_speed(*x);
    } else {
      return error(id, "unknown_command",
                   "the replayer takes play, pause, seek and speed; '" + cmd + "' is not one");
    }
    publish();  // the page shows the new place at once, not a frame period later
    return reply(id, player.state());
  });

  std::cout << "flockd-view: serving " << recording_path << " on http://" << (*server)->address()
            << "/" << std::endl;

  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / rate_hz));
  boost::asio::steady_timer timer(io);
  auto last = std::chrono::steady_clock::now();
  std::function<void()> tick = [&] {
    timer.expires_at(timer.expiry() + period);
    timer.async_wait([&](const boost::system::error_code& ec) {
      if (ec) return;
      const auto now = std::chrono::steady_clock::now();
      player.advance(std::chrono::duration<double>(now - last).count());
      last = now;
      publish();
      tick();
    });
  };
  timer.expires_at(std::chrono::steady_clock::now());
  tick();
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code&, int) {
    timer.cancel();
    server->reset();
    io.stop();
  });
  io.run();
  return 0;
}
