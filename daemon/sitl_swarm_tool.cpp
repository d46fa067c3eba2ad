// flockd-sitl: CrazySim's side without Gazebo. For every udp:// drone of a flockd config, the
// real Crazyflie firmware (a cf2 process, docs/mock-radio.md) flown by flockd's physics at
// the drone's initial position, served to a ground station on the URI's port as CrazySim
// serves it (0xF3 connects, one CRTP packet per datagram). Then a flockd on the same config
// (or cflib, or anything that speaks CrazySim) flies them.
//   flockd-sitl --config F [--cf2 PATH]      (PATH default: simulation.sitl_binary, then
//                                             $FLOCKD_SITL_CF2)
// Prints "ready: N drones" once every firmware has calibrated; runs until SIGINT or SIGTERM.
// Exits 78 on a config error, 69 if a firmware does not start.

#include <csignal>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "config/config_loader.hpp"
#include "crtp/uri.hpp"
#include "daemon/mock_swarm.hpp"
#include "sim/sitl_firmware.hpp"

int main(int argc, char** argv) {
  using namespace flockd;
  constexpr int kUsageExit = 64;        // EX_USAGE
  constexpr int kUnavailableExit = 69;  // EX_UNAVAILABLE
  std::string config_path;
  std::string cf2;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) {
      config_path = argv[++i];
    } else if (a == "--cf2" && i + 1 < argc) {
      cf2 = argv[++i];
    } else {
      std::cerr << "usage: flockd-sitl --config FILE [--cf2 PATH]\n";
      return a == "--help" ? 0 : kUsageExit;
    }
  }
  if (config_path.empty()) {
    std::cerr << "usage: flockd-sitl --config FILE [--cf2 PATH]\n";
    return kUsageExit;
  }
  auto loaded = config::load_config(config_path);
  if (!loaded) {
    std::cerr << config::to_string(loaded.error());
    return config::kConfigErrorExit;
  }
  const config::FlightConfig& cfg = *loaded;
  if (cf2.empty()) cf2 = cfg.simulation.sitl_binary;
  if (cf2.empty()) {
    if (const char* env = std::getenv("FLOCKD_SITL_CF2")) cf2 = env;
  }
  if (cf2.empty()) {
    std::cerr << "flockd-sitl: no cf2: give --cf2, simulation.sitl_binary or $FLOCKD_SITL_CF2 "
                 "(scripts/sitl-firmware builds it)\n";
    return kUsageExit;
  }

  // Signals are taken synchronously: blocked here, so every thread inherits the mask.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  std::vector<std::unique_ptr<sim::SitlFirmware>> drones;
  std::vector<std::string> names;
  for (std::size_t i = 0; i < cfg.drones.size(); ++i) {
    auto uri = crtp::parse_uri(cfg.drones[i].uri);
    if (!uri || !uri->udp) continue;
    const sim::SimulatedCrazyflieConfig c = daemon::simulated_crazyflie_config(cfg, i, *uri);
    sim::SitlFirmwareConfig f = c.sitl.value_or(sim::SitlFirmwareConfig{});
    f.name = c.name;
    f.seed = c.seed;
    f.binary = cf2;
    f.pose_rate_hz = cfg.simulation.position_rate_hz;
    f.pose_noise_m = cfg.simulation.position_noise_m;
    f.pose_bias = c.dynamics.position_bias;
    if (!cfg.simulation.sitl_log_dir.empty()) {
      f.log_path = cfg.simulation.sitl_log_dir + "/" + c.name + ".log";
    }
    f.ground_station_port = uri->udp->port;
    try {
      drones.push_back(
          std::make_unique<sim::SitlFirmware>(f, c.dynamics, c.initial_position, c.initial_yaw));
    } catch (const std::exception& e) {
      std::cerr << "flockd-sitl: " << c.name << ": " << e.what() << '\n';
      return kUnavailableExit;
    }
    names.push_back(c.name);
  }
  if (drones.empty()) {
    std::cerr << "flockd-sitl: " << config_path << " has no udp:// drones\n";
    return kUsageExit;
  }
  for (std::size_t i = 0; i < drones.size(); ++i) {
    if (!drones[i]->wait_until_running(std::chrono::seconds(15))) {
      const auto s = drones[i]->status();
      std::cerr << "flockd-sitl: " << names[i] << ": firmware " << sim::to_string(s.state) << ": "
                << s.error << '\n';
      return kUnavailableExit;
    }
  }
  std::cout << "ready: " << drones.size() << " drones" << std::endl;
  int signo = 0;
  sigwait(&stop_signals, &signo);
  return 0;
}
