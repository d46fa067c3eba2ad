// flockd: ground station for a Crazyflie swarm flown as one formation.

#include <malloc.h>
#include <sched.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <boost/asio.hpp>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iostream>

#include "base/listen_address.hpp"
#include "config/config_loader.hpp"
#include "daemon/air_budget.hpp"
#include "daemon/control_server.hpp"
#include "daemon/flight_planner.hpp"
#include "daemon/mission_script.hpp"
#include "daemon/report.hpp"
#include "daemon/scan_table.hpp"
#include "daemon/service_notify.hpp"
#include "daemon/sim_flight.hpp"
#include "daemon/station.hpp"
#include "daemon/station_loop.hpp"
#include "daemon/web_token.hpp"
#include "mocap/natnet_source.hpp"
#include "mocap/plain_udp_source.hpp"
#include "mocap/qtm_source.hpp"
#include "web/web_server.hpp"

namespace {

using namespace flockd;
using nlohmann::json;

constexpr int kUsageExit = 64;  // sysexits.h EX_USAGE
constexpr int kFailureExit = 1;
constexpr int kUnavailableExit = 69;  // EX_UNAVAILABLE: a radio or the socket cannot be opened
constexpr int kIoExit = 74;           // EX_IOERR

struct Options {
  std::string config_path;
  std::vector<std::string> sets;
  bool check = false, print = false, dry_run = false, simulate = false;
  bool scan = false, json_output = false;
  std::string out_path, capture_path, report_path;
  bool exit_when_done = false;
  int runs = 1;
  std::optional<std::uint64_t> seed;
  int verbosity = 0;
  bool quiet = false;
};

bool all_mock(const config::FlightConfig& cfg) {
  for (const auto& r : cfg.radios) {
    if (r.driver != config::RadioDriver::mock) return false;
  }
  return true;
}

void setup_logging(const Options& o, bool simulated_clock) {
  auto logger = spdlog::stderr_color_mt("flockd");
  spdlog::set_default_logger(logger);
  // Under systemd the journal stamps every line; simulated runs have no meaningful wall time.
  if (std::getenv("JOURNAL_STREAM") || simulated_clock) {
    spdlog::set_pattern("%^%l%$ %v");
  } else {
    spdlog::set_pattern("[%H:%M:%S.%e] %^%l%$ %v");
  }
  spdlog::set_level(o.quiet           ? spdlog::level::warn
                    : o.verbosity > 0 ? spdlog::level::debug
                                      : spdlog::level::info);
}

void apply_realtime(const config::FlightConfig& cfg) {
  if (cfg.stream.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
      spdlog::warn(
          "flockd: stream.lock_memory: mlockall not permitted ({}); running unlocked "
          "(needs CAP_IPC_LOCK or LimitMEMLOCK)",
          std::strerror(errno));
    } else {
      spdlog::info("flockd: memory locked");
    }
  }
  if (cfg.stream.priority > 0) {
    sched_param p{};
    p.sched_priority = cfg.stream.priority;
    if (sched_setscheduler(0, SCHED_FIFO, &p) != 0) {
      spdlog::warn(
          "flockd: stream.priority {}: SCHED_FIFO not permitted ({}); normal scheduling "
          "(needs CAP_SYS_NICE or LimitRTPRIO)",
          cfg.stream.priority, std::strerror(errno));
    } else {
      spdlog::info("flockd: SCHED_FIFO priority {}", cfg.stream.priority);
    }
  }
}

bool write_json(const std::string& path, const json& j) {
  std::ofstream f(path);
  f << j.dump(2) << '\n';
  f.close();
  return static_cast<bool>(f);
}

int plan_only(const Options& o, const config::FlightConfig& cfg) {
  auto flight = daemon::plan_flight(cfg);
  if (!flight) {
    std::cerr << "flockd: no feasible plan: " << flight.error() << '\n';
    return kFailureExit;
  }
  daemon::print_summary(std::cout, cfg, *flight);
  if (!o.out_path.empty()) {
    std::ofstream out(o.out_path);
    if (!out) {
      std::cerr << "flockd: cannot write " << o.out_path << '\n';
      return kIoExit;
    }
    const auto rows = daemon::write_csv(out, cfg, flight->plan);
    out.close();
    if (!out) {
      std::cerr << "flockd: error writing " << o.out_path << '\n';
      return kIoExit;
    }
    std::cout << "wrote " << rows << " rows to " << o.out_path << '\n';
  }
  if (o.simulate) {
    auto flown = daemon::fly_on_mock(cfg, flight->plan, o.capture_path);
    if (!flown) {
      std::cerr << "flockd: simulation failed: " << flown.error() << '\n';
      return kFailureExit;
    }
    daemon::print_metrics_table(std::cout, cfg, *flown);
    if (!o.capture_path.empty()) {
      std::cout << "wrote " << flown->capture_lines << " radio exchanges to " << o.capture_path
                << " (flockd-capture prints them)\n";
    }
  }
  return flight->report.feasible ? 0 : kFailureExit;
}

// positioning.source: external: the pose source on the loop's io_context, feeding the
// station (null without one). In simulation the mock mocap sends to the port it bound.
Result<std::unique_ptr<mocap::PoseSource>> open_pose_source(boost::asio::io_context& io,
                                                            daemon::Station& station) {
  const auto& p = station.config().positioning;
  if (p.source != config::PositioningSource::external || !p.mocap) {
    return std::unique_ptr<mocap::PoseSource>();
  }
  const auto on_frame = [&station](const mocap::PoseFrame& f, Nanos t) {
    station.on_pose_frame(f, t);
  };
  const auto up = p.mocap->up_axis == config::MocapUpAxis::y ? mocap::UpAxis::y : mocap::UpAxis::z;
  const bool markers = p.mocap->tracking == config::MocapTracking::single_marker;
  if (p.mocap->protocol == config::MocapProtocol::qualisys) {
    mocap::QtmSourceConfig qc;
    qc.server = p.mocap->server;
    qc.up_axis = up;
    qc.read_markers = markers;
    qc.stream =
        p.mocap->stream == config::MocapStream::tcp ? mocap::QtmStream::tcp : mocap::QtmStream::udp;
    // In simulation the mock mocap is QTM, on loopback.
    if (const auto port = station.start_mock_server(sim::MockMocapWire::qtm)) {
      qc.server = "127.0.0.1:" + std::to_string(*port);
      qc.up_axis = mocap::UpAxis::z;
    }
    auto source = mocap::QtmSource::open(io, qc, station.clock(), on_frame);
    if (!source) return unexpected(source.error());
    station.set_pose_source(source->get());
    spdlog::info("mocap: qualisys client of {} ({} stream)", (*source)->endpoint(),
                 mocap::to_string(qc.stream));
    return std::unique_ptr<mocap::PoseSource>(std::move(*source));
  }
  if (p.mocap->protocol == config::MocapProtocol::natnet) {
    mocap::NatNetSourceConfig nc;
    nc.server = p.mocap->server;
    nc.up_axis = up;
    nc.read_markers = markers;
    // In simulation the mock mocap is the server, on loopback.
    if (const auto port = station.start_mock_server(sim::MockMocapWire::natnet)) {
      nc.server = "127.0.0.1:" + std::to_string(*port);
      nc.up_axis = mocap::UpAxis::z;
    }
    auto source = mocap::NatNetSource::open(io, nc, station.clock(), on_frame);
    if (!source) return unexpected(source.error());
    station.set_pose_source(source->get());
    spdlog::info("mocap: natnet client of {}", (*source)->endpoint());
    return std::unique_ptr<mocap::PoseSource>(std::move(*source));
  }
  auto source = mocap::PlainUdpSource::open(io, p.mocap->listen, station.clock(), on_frame);
  if (!source) return unexpected(source.error());
  station.set_mock_mocap_target((*source)->port());
  station.set_pose_source(source->get());
  spdlog::info("mocap: {} input on {}", (*source)->protocol(), (*source)->endpoint());
  return std::unique_ptr<mocap::PoseSource>(std::move(*source));
}

// Simulated clock, no socket: the script flown `runs` times with seeds seed, seed+1, ...
int run_batch(const Options& o, const config::FlightConfig& base) {
  std::vector<json> reports;
  int failures = 0;
  for (int k = 0; k < o.runs; ++k) {
    config::FlightConfig cfg = base;
    cfg.simulation.seed = base.simulation.seed + static_cast<std::uint64_t>(k);
    daemon::StationOptions so;
    so.simulated_clock = true;
    if (k == 0) so.capture_path = o.capture_path;
    if (!cfg.recording.path.empty() && o.runs > 1) {
      so.recording_path = cfg.recording.path + ".run" + std::to_string(k);
    }
    auto station = daemon::Station::create(cfg, so);
    if (!station) {
      spdlog::error("flockd: {}", station.error());
      return kUnavailableExit;
    }
    daemon::MissionScript script(cfg.mission.script);
    boost::asio::io_context io;
    auto pose_source = open_pose_source(io, **station);
    if (!pose_source) {
      spdlog::error("flockd: {}", pose_source.error());
      return kUnavailableExit;
    }
    daemon::LoopOptions lo;
    lo.exit_when_done = true;
    daemon::StationLoop loop(**station, io, &script, lo);
    const int code = loop.run();
    failures += code != 0;
    reports.push_back((*station)->report());
    if (o.runs > 1) {
      spdlog::info("flockd: run {}/{} (seed {}): {}", k + 1, o.runs, cfg.simulation.seed,
                   code == 0 ? "completed" : "NOT completed");
    }
  }
  const json report = o.runs == 1 ? reports.front() : daemon::aggregate_reports(reports);
  daemon::print_report_table(std::cout, report);
  if (!o.report_path.empty()) {
    if (!write_json(o.report_path, report)) {
      std::cerr << "flockd: cannot write " << o.report_path << '\n';
      return kIoExit;
    }
    std::cout << "report: " << o.report_path << '\n';
  }
  return failures == 0 ? 0 : kFailureExit;
}

// The station with the command line's capture; null (logged) when it cannot be built.
std::unique_ptr<daemon::Station> create_station(const Options& o, const config::FlightConfig& cfg,
                                                bool simulated_clock) {
  daemon::StationOptions so;
  so.simulated_clock = simulated_clock;
  so.capture_path = o.capture_path;
  auto created = daemon::Station::create(cfg, so);
  if (!created) {
    spdlog::error("flockd: {}", created.error());
    return nullptr;
  }
  return std::move(*created);
}

// The live view's server, bound, commands refused until the caller writes the token
// (write_live_view_token) and sets the handler.
Result<std::unique_ptr<web::WebServer>> open_live_view(boost::asio::io_context& io,
                                                       const config::FlightConfig& cfg,
                                                       const daemon::Station& station,
                                                       std::string& token_path) {
  token_path = cfg.web.token_file.empty() ? daemon::default_token_path(cfg.control.socket_path)
                                          : cfg.web.token_file;
  web::WebServerConfig wc;
  wc.listen = cfg.web.listen;
  wc.max_clients = static_cast<std::size_t>(cfg.web.max_clients);
  // A placeholder no message can match (a token is 32 hex digits) until the real one is
  // written, once the control socket is ours too.
  wc.token = "-";
  if (auto a = parse_listen(cfg.web.listen); a && !is_loopback(*a)) {
    spdlog::warn(
        "web: serving on {}, which other machines can reach: anyone there sees the "
        "swarm (commands still need the token); an SSH tunnel is safer "
        "(docs/operations.md)",
        cfg.web.listen);
  }
  json hello{{"server", "flockd"}, {"version", FLOCKD_VERSION},
             {"mode", "live"},     {"rate_hz", cfg.web.rate_hz},
             {"commands", true},   {"scene", station.view_scene()}};
  return web::WebServer::open(io, wc, std::move(hello), nullptr);
}

// Real time: the event loop with the control socket, systemd notification and signals.
int run_station(const Options& o, const config::FlightConfig& cfg) {
  apply_realtime(cfg);
  auto created = create_station(o, cfg, false);
  if (!created) return kUnavailableExit;
  daemon::Station& station = *created;
  // Validating and building the trajectory freed megabytes of temporaries that glibc would
  // otherwise keep for the whole flight.
  malloc_trim(0);
  boost::asio::io_context io;
  auto pose_source = open_pose_source(io, station);
  if (!pose_source) {
    spdlog::error("flockd: {}", pose_source.error());
    return kUnavailableExit;
  }

  // The live view (web.enabled): opened before the socket's handler, which reports it.
  std::unique_ptr<web::WebServer> view;
  std::string token_path;
  if (cfg.web.enabled) {
    auto opened = open_live_view(io, cfg, station, token_path);
    if (!opened) {
      spdlog::error("web: {}", opened.error());
      return kUnavailableExit;
    }
    view = std::move(*opened);
  }
  auto handle = [&station, &view, &token_path](
                    const std::string& cmd, const json& body,
                    const daemon::CommandOrigin& origin) -> Result<json, daemon::ControlError> {
    auto r = station.command(cmd, body, origin);
    if (!r) return unexpected(daemon::ControlError{r.error().code, r.error().message});
    if (cmd == "status") {
      (*r)["web"] =
          view ? json{{"listen", view->address()},
                      {"clients", view->stats().clients},
                      {"token_file", token_path},
                      {"dropped", view->stats().dropped_slow + view->stats().dropped_stalled},
                      {"forbidden", view->stats().forbidden}}
               : json(nullptr);
    }
    return std::move(*r);
  };
  if (view) {
    // The page's commands take the socket's path: the same parser, handler and reply.
    view->set_handler([&handle](const json& request) {
      const json id = request.contains("id") ? request["id"] : json(nullptr);
      auto reply = daemon::reply_line(
          id, handle(request["cmd"].get<std::string>(), request, daemon::CommandOrigin{"web"}));
      if (!reply.empty() && reply.back() == '\n') reply.pop_back();
      return reply;
    });
  }

  daemon::ControlServerConfig cc;
  cc.socket_path = cfg.control.socket_path;
  cc.group = cfg.control.group;
  cc.mode = cfg.control.mode;
  cc.max_clients = cfg.control.max_clients;
  json hello{{"server", "flockd"},
             {"version", FLOCKD_VERSION},
             {"pid", ::getpid()},
             {"drones", cfg.drones.size()},
             {"simulated", all_mock(cfg)}};
  auto server = daemon::ControlServer::open(
      io, cc,
      [&handle](const daemon::ControlRequest& req) {
        return handle(req.cmd, req.body,
                      daemon::CommandOrigin{"uid " + std::to_string(req.peer.uid) + " pid " +
                                            std::to_string(req.peer.pid)});
      },
      hello);
  if (!server) {
    spdlog::error("ctl: {}", server.error());
    return kUnavailableExit;
  }
  // Both sockets are ours: only now the token, so that a daemon that could not start never
  // replaces a running one's.
  struct TokenFile {
    std::string path;
    ~TokenFile() {
      if (!path.empty()) ::unlink(path.c_str());
    }
  } token_file;
  if (view) {
    auto token = daemon::write_web_token(token_path, cfg.control.group, cfg.control.mode);
    if (!token) {
      spdlog::error("web: {}", token.error());
      return kUnavailableExit;
    }
    token_file.path = token_path;
    view->set_token(*token);
  }
  station.set_event_sink([&server, &view](const json& e) {
    (*server)->publish_event(e);
    if (view) view->publish_event(e);
  });

  auto notifier = daemon::ServiceNotifier::from_environment();
  daemon::MissionScript script(cfg.mission.script);
  daemon::LoopOptions lo;
  lo.exit_when_done = o.exit_when_done;
  Nanos last_status{0};
  Nanos last_frame{0};
  const auto frame_period =
      std::chrono::duration_cast<Nanos>(std::chrono::duration<double>(1.0 / cfg.web.rate_hz));
  const daemon::StationLoop* running = nullptr;
  lo.after_tick = [&notifier, &last_status, &view, &last_frame, frame_period, &running](
                      const daemon::Station& s, Nanos now) {
    if (s.healthy_tick()) notifier.watchdog_if_due(now);
    if (view && now - last_frame >= frame_period) {
      last_frame = now;
      view->publish_frame(s.view_frame(running ? running->missed_ticks() : 0));
    }
    if (now - last_status >= std::chrono::seconds(1)) {
      last_status = now;
      std::size_t ok = 0, n = s.mission().drones();
      for (std::size_t i = 0; i < n; ++i) ok += s.mission().link(i) == crtp::LinkHealth::ok;
      char buf[160];
      std::snprintf(
          buf, sizeof buf, "%s, %zu/%zu links ok, %zu in formation, tick p99 %.2f ms",
          std::string(daemon::to_string(s.mission().state())).c_str(), ok, n,
          s.mission().members().size(),
          std::chrono::duration<double, std::milli>(s.lateness().percentile(0.99)).count());
      notifier.status(buf);
    }
  };
  lo.on_stop_request = [&notifier](const std::string& why) {
    notifier.stopping(why + ": landing every flying drone, then exiting");
  };
  daemon::StationLoop loop(station, io, script.empty() ? nullptr : &script, lo);
  running = &loop;
  notifier.ready("connecting to " + std::to_string(cfg.drones.size()) + " drones");
  const int code = loop.run();
  // The station outlives the socket and the page: what it emits from here on (its
  // destructor's shutdown) must not reach them.
  station.set_event_sink(nullptr);
  notifier.stopping("stopped");
  if (!o.report_path.empty()) {
    const json report = station.report();
    daemon::print_report_table(std::cout, report);
    if (!write_json(o.report_path, report)) {
      std::cerr << "flockd: cannot write " << o.report_path << '\n';
      return kIoExit;
    }
  }
  return code;
}

// --scan: the station without its socket or mission; once its dongles are open (or 3 s
// have passed), one scan; its table (or JSON) on stdout. Exit 0 when every drone answered
// where its URI says, 3 otherwise (as flockctl scan).
constexpr int kScanNotAllFound = 3;
int scan_only(const Options& o, const config::FlightConfig& cfg, bool simulated_clock) {
  auto created = create_station(o, cfg, simulated_clock);
  if (!created) return kUnavailableExit;
  daemon::Station& station = *created;
  boost::asio::io_context io;
  daemon::LoopOptions lo;
  lo.max_simulated_s = 120.0;
  daemon::StationLoop* loop = nullptr;
  bool asked = false, failed = false;
  lo.after_tick = [&](const daemon::Station& s, Nanos) {
    if (!asked) {
      const json st = s.status();
      bool open = true;
      for (const auto& r : st.value("radios", json::array()))
        open = open && r.value("state", "") == "running";
      if (!open && st.value("t", 0.0) < 3.0) return;
      asked = true;
      auto r = station.command("scan", json::object(), daemon::CommandOrigin{"flockd --scan"});
      if (!r) {
        spdlog::error("flockd: scan: {}", r.error().message);
        failed = true;
        loop->request_stop("scan refused");
      }
      return;
    }
    if (!failed && !station.scanning() && !station.last_scan().is_null()) {
      loop->request_stop("scan done");
    }
  };
  daemon::StationLoop runner(station, io, nullptr, lo);
  loop = &runner;
  runner.run();
  const json& result = station.last_scan();
  if (result.is_null()) {
    std::cerr << "flockd: the scan did not finish\n";
    return kFailureExit;
  }
  if (o.json_output) {
    std::cout << result.dump() << '\n';
  } else {
    std::cout << daemon::scan_table(result);
  }
  const bool all = result.value("summary", json::object()).value("all_found", false);
  return all ? 0 : kScanNotAllFound;
}

// --check-config: the parameters each drone gets at connect, where each comes from, and
// what the setpoint kind implies for the controller.
std::string firmware_params_summary(const config::FlightConfig& cfg) {
  std::string out;
  for (std::size_t i = 0; i < cfg.drones.size(); ++i) {
    const auto params = config::effective_firmware_params(cfg, i);
    std::string line;
    for (const auto& p : params) {
      line += (line.empty() ? "" : ", ") + p.name + " = " + fmt::format("{:g}", p.value);
      if (p.source == config::ParamSource::full_state_default) {
        line += " (Mellinger: the default for full_state setpoints)";
      } else if (p.source == config::ParamSource::external_default) {
        line += " (the default for motion capture)";
      } else {
        line += " (" + std::string(config::to_string(p.source)) + ")";
      }
      if (p.name == config::kControllerParam && (p.value == 0.0 || p.value == 1.0) &&
          cfg.stream.setpoint == config::SetpointKind::full_state) {
        line += " [warning: full-state setpoints to the PID, which ignores their feed-forward]";
      }
    }
    if (!line.empty()) out += "  " + cfg.drones[i].name + ": " + line + "\n";
  }
  if (out.empty()) return "firmware_params: none\n";
  return "firmware_params, written and read back at connect:\n" + out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"flockd: flies a Crazyflie swarm as one formation around a virtual centroid"};
  Options o;
  app.add_option("-c,--config", o.config_path, "flight and station config (YAML)")->required();
  app.add_option("--set", o.sets, "override a config key: --set trajectory.max_speed=1.0")
      ->type_name("KEY=VALUE");
  app.add_flag("--check-config", o.check, "validate the config and exit (78 on errors)");
  app.add_flag("--print-config", o.print, "print the merged, defaulted config and exit");
  app.add_flag("--dry-run", o.dry_run, "plan the flight, print its figures, fly nothing");
  app.add_flag("--scan", o.scan,
               "open the dongles, find the drones (as flockctl scan), print them and exit: 0 when "
               "every drone answers where its URI says, 3 otherwise");
  app.add_flag("--json", o.json_output, "with --scan: the result as JSON");
  app.add_option("--out", o.out_path, "with --dry-run: write the references as CSV")
      ->type_name("FILE");
  app.add_flag(
      "--simulate", o.simulate,
      "plan (as --dry-run), then fly the plan on the mock radio and print the Reynolds metrics");
  app.add_option("--capture", o.capture_path,
                 "write every radio exchange as JSON lines (docs/capture.md)")
      ->type_name("FILE");
  app.add_flag("--exit-when-done", o.exit_when_done,
               "run mission.script, then exit: 0 when the flight completed");
  app.add_option("--report", o.report_path, "at the end, write the run's report as JSON")
      ->type_name("FILE");
  app.add_option("--runs", o.runs, "mock radio, simulated clock: fly the mission N times")
      ->check(CLI::Range(1, 1000));
  app.add_option("--seed", o.seed, "simulation seed of the first run (then seed+1, ...)");
  app.add_flag("-v,--verbose", o.verbosity, "debug logs");
  app.add_flag("-q,--quiet", o.quiet, "warnings and errors only");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kUsageExit;
  }

  std::vector<config::Override> overrides;
  for (const auto& s : o.sets) {
    auto ov = config::parse_override(s);
    if (!ov) {
      std::cerr << "flockd: --set " << s << ": " << ov.error() << '\n';
      return kUsageExit;
    }
    overrides.push_back(std::move(*ov));
  }
  auto loaded = config::load_config(o.config_path, overrides);
  if (!loaded) {
    std::cerr << config::to_string(loaded.error());
    std::cerr << "flockd: " << loaded.error().size() << " error"
              << (loaded.error().size() == 1 ? "" : "s") << " in " << o.config_path << '\n';
    return config::kConfigErrorExit;
  }
  config::FlightConfig cfg = *loaded;
  if (o.seed) cfg.simulation.seed = *o.seed;
  if (o.print) {
    std::cout << config::print_config(cfg);
    return 0;
  }
  if (o.check) {
    std::cout << o.config_path << ": ok (" << cfg.drones.size() << " drones)\n";
    std::cout << firmware_params_summary(cfg);
    std::cout << daemon::describe_arena(cfg.arena) << '\n';
    // The air each dongle is asked for; short even on a Crazyradio 2.0 (the faster kind, and
    // the config does not say which is plugged in): a warning with what would fit.
    const auto air = daemon::air_demand(cfg);
    std::cout << daemon::describe_air_budget(air);
    for (const auto& d : air) {
      if (auto w = daemon::describe_air_shortage(cfg, d, daemon::DongleKind::crazyradio2_inline)) {
        std::cerr << "flockd: warning: radio " << d.radio << ": " << *w << '\n';
      }
    }
    // The plan against the arena: a flight that leaves it is a config that cannot be flown.
    // (A plan that cannot be made at all is --dry-run's to explain.)
    auto flight = daemon::plan_flight(cfg);
    if (flight && flight->column_exposure) {
      std::cerr << "flockd: warning: a loss ahead may not be avoidable: "
                << daemon::describe_column_exposure(cfg, *flight->column_exposure) << '\n';
    }
    if (flight && flight->arena_violation) {
      std::cerr << "flockd: the plan leaves the arena: "
                << daemon::describe_arena_violation(cfg, *flight->arena_violation) << '\n';
      return kFailureExit;
    }
    return 0;
  }
  if (o.dry_run || o.simulate) {
    return plan_only(o, cfg);
  }

  const bool simulated_clock = all_mock(cfg) && !cfg.simulation.realtime;
  setup_logging(o, simulated_clock);
  if (o.scan) return scan_only(o, cfg, simulated_clock);
  if (o.exit_when_done && cfg.mission.script.empty()) {
    std::cerr << "flockd: --exit-when-done needs a mission.script in the config\n";
    return kUsageExit;
  }
  if (o.runs > 1 && !simulated_clock) {
    std::cerr << "flockd: --runs needs every radio on the mock driver and simulation.realtime: "
                 "false\n";
    return kUsageExit;
  }
  if (simulated_clock) {
    if (cfg.mission.script.empty() || !o.exit_when_done) {
      std::cerr << "flockd: with only mock radios and simulation.realtime: false the mission runs "
                   "on a simulated clock, faster than real time: it needs mission.script and "
                   "--exit-when-done (set simulation.realtime: true to drive it from the control "
                   "socket)\n";
      return kUsageExit;
    }
    return run_batch(o, cfg);
  }
  return run_station(o, cfg);
}
