// flockd: ground station for a Crazyflie swarm flown as one formation.

#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>

#include "config/config_loader.hpp"
#include "daemon/flight_planner.hpp"
#include "daemon/sim_flight.hpp"

namespace {

constexpr int kUsageExit = 64;  // sysexits.h EX_USAGE
constexpr int kInfeasibleExit = 1;
constexpr int kIoExit = 74;  // EX_IOERR

}  // namespace

int main(int argc, char** argv) {
  using namespace flockd;
  CLI::App app{"flockd: flies a Crazyflie swarm as one formation around a virtual centroid"};
  std::string config_path;
  std::vector<std::string> sets;
  bool check = false, print = false, dry_run = false, simulate = false;
  std::string out_path, capture_path;
  app.add_option("-c,--config", config_path, "flight and station config (YAML)")->required();
  app.add_option("--set", sets, "override a config key: --set trajectory.max_speed=1.0")
      ->type_name("KEY=VALUE");
  app.add_flag("--check-config", check, "validate the config and exit (78 on errors)");
  app.add_flag("--print-config", print, "print the merged, defaulted config and exit");
  app.add_flag("--dry-run", dry_run, "plan the flight, print its figures, fly nothing");
  app.add_option("--out", out_path, "with --dry-run: write the references as CSV")
      ->type_name("FILE");
  app.add_option("--capture", capture_path,
                 "with --simulate: write every radio exchange as JSON lines (docs/capture.md)")
      ->type_name("FILE");
  app.add_flag("--simulate", simulate,
               "plan, then fly the plan on the mock radio and print the Reynolds metrics");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kUsageExit;
  }

  std::vector<config::Override> overrides;
  for (const auto& s : sets) {
    auto o = config::parse_override(s);
    if (!o) {
      std::cerr << "flockd: --set " << s << ": " << o.error() << '\n';
      return kUsageExit;
    }
    overrides.push_back(std::move(*o));
  }

  auto loaded = config::load_config(config_path, overrides);
  if (!loaded) {
    std::cerr << config::to_string(loaded.error());
    std::cerr << "flockd: " << loaded.error().size() << " error"
              << (loaded.error().size() == 1 ? "" : "s") << " in " << config_path << '\n';
    return config::kConfigErrorExit;
  }
  const config::FlightConfig& cfg = *loaded;
  if (print) {
    std::cout << config::print_config(cfg);
    return 0;
  }
  if (check) {
    std::cout << config_path << ": ok (" << cfg.drones.size() << " drones)\n";
    return 0;
  }
  if (!dry_run && !simulate) {
    std::cerr << "flockd: the live station (streaming to the radios) is not built yet; "
                 "use --dry-run to plan the flight\n";
    return kUsageExit;
  }

  auto flight = daemon::plan_flight(cfg);
  if (!flight) {
    std::cerr << "flockd: no feasible plan: " << flight.error() << '\n';
    return kInfeasibleExit;
  }
  daemon::print_summary(std::cout, cfg, *flight);
  if (!out_path.empty()) {
    std::ofstream out(out_path);
    if (!out) {
      std::cerr << "flockd: cannot write " << out_path << '\n';
      return kIoExit;
    }
    const auto rows = daemon::write_csv(out, cfg, flight->plan);
    out.close();
    if (!out) {
      std::cerr << "flockd: error writing " << out_path << '\n';
      return kIoExit;
    }
    std::cout << "wrote " << rows << " rows to " << out_path << '\n';
  }
  if (simulate) {
    auto flown = daemon::fly_on_mock(cfg, flight->plan, capture_path);
    if (!flown) {
      std::cerr << "flockd: simulation failed: " << flown.error() << '\n';
      return kInfeasibleExit;
    }
    daemon::print_metrics_table(std::cout, cfg, *flown);
    if (!capture_path.empty()) {
      std::cout << "wrote " << flown->capture_lines << " radio exchanges to " << capture_path
                << " (flockd-capture prints them)\n";
    }
  } else if (!capture_path.empty()) {
    std::cerr << "flockd: --capture needs --simulate (the live station is not built yet)\n";
    return kUsageExit;
  }
  return flight->report.feasible ? 0 : kInfeasibleExit;
}
