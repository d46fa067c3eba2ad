#include "daemon/mock_swarm.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <thread>

#include <spdlog/spdlog.h>

#include "daemon/simulated_swarm.hpp"
#include "sim/mock_crazyradio.hpp"
#include "sim/mock_mocap.hpp"
#include "sim/radio_medium.hpp"
#include "sim/seeded_normal.hpp"

namespace flockd::daemon {

sim::SimulatedCrazyflieConfig simulated_crazyflie_config(const config::FlightConfig& config,
                                                         std::size_t index,
                                                         const crtp::RadioUri& uri) {
  const auto& d = config.drones[index];
  sim::SimulatedCrazyflieConfig c;
  c.name = d.name;
  c.address = uri.address;
  c.channel = uri.channel;
  c.rate = uri.rate;
  c.seed = config.simulation.seed * 1000 + index;
  c.initial_position = d.initial_position;
  c.initial_yaw = d.initial_yaw;
  const config::SimulationConfig& s = config.simulation;
  c.protocol_version = s.protocol_version;
  c.firmware_version = s.firmware_version;
  c.dynamics.positioning = config.positioning.source == config::PositioningSource::external
                               ? sim::SimDynamicsParams::Positioning::external
                               : sim::SimDynamicsParams::Positioning::onboard;
  c.dynamics.position_noise_std = s.position_noise_m;
  c.dynamics.positioning_rate = s.position_rate_hz;
  c.dynamics.wind = s.wind;
  c.dynamics.gust_std = s.gusts_m_s;
  c.dynamics.gust_time_constant = s.gust_time_s;
  // This drone's build, drawn from its own seed: the same seed, the same airframe. Clamped
  // at 3 sigma so that no draw makes a drone that cannot fly.
  std::mt19937_64 rng(c.seed ^ 0x5bd1e995u);
  const auto draw = [&] { return std::clamp(sim::normal_pair(rng).first, -3.0, 3.0); };
  c.dynamics.mass *= 1.0 + s.mass_spread * draw();
  for (double& g : c.dynamics.motor_gain) g = 1.0 + s.motor_spread * draw();
  constexpr double deg = 3.14159265358979323846 / 180.0;
  c.dynamics.thrust_tilt = s.tilt_spread_deg * deg * Eigen::Vector2d(draw(), draw());
  c.dynamics.position_bias = s.position_bias_m * Eigen::Vector3d(draw(), draw(), draw());
  if (s.firmware == config::SimFirmware::sitl) {
    sim::SitlFirmwareConfig f;
    f.binary = s.sitl_binary;
    if (!s.sitl_log_dir.empty()) f.log_path = s.sitl_log_dir + "/" + d.name + ".log";
    // The positioning system as CrazySim positions a SITL drone: poses over the radio path.
    f.pose_rate_hz =
        config.positioning.source == config::PositioningSource::external ? 0.0 : s.position_rate_hz;
    f.pose_noise_m = s.position_noise_m;
    f.pose_bias = c.dynamics.position_bias;
    c.sitl = f;
  }
  return c;
}

namespace {

class MockSwarm final : public SimulatedSwarm {
 public:
  MockSwarm(const config::FlightConfig& config, Clock& clock)
      : config_(config), clock_(clock), medium_(clock) {}

  crtp::UsbBackend& add_radio(int id, const std::string& serial, Clock& dongle_clock) override {
    std::uint16_t bcd = kMockCrazyradioBcd;
    for (const auto& r : config_.radios) {
      if (r.id == id) bcd = mock_dongle_bcd(r.mock_dongle);
    }
    auto dongle = std::make_shared<sim::MockCrazyradio>(bcd, serial, &medium_, dongle_clock);
    backend_.add(dongle);
    dongles_[id] = dongle;
    return backend_;
  }
  bool has_radio(int id) const override { return dongles_.count(id) != 0; }

  void add_drone(std::size_t index, const crtp::RadioUri& uri) override {
    crtp::RadioUri where = uri;
    for (const auto& [name, u] : config_.simulation.listen_at) {
      if (name != config_.drones[index].name) continue;
      where.channel = u.channel;
      where.rate = u.rate;
      where.address = u.address;
    }
    drones_[index] = &medium_.add(simulated_crazyflie_config(config_, index, where));
    if (!unconfigured_added_) add_unconfigured();
  }

  void wait_booted(Nanos timeout) override {
    // Only the real firmware takes time to boot; the modelled one is ready at once.
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    bool booting = true;
    while (booting && std::chrono::steady_clock::now() < deadline) {
      booting = false;
      for (const auto& [index, cf] : drones_) {
        const auto s = cf->snapshot().sitl;
        booting = booting ||
                  (s && s->state != sim::SitlState::running && s->state != sim::SitlState::failed);
      }
      if (booting) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    bool any_sitl = false;
    for (const auto& [index, cf] : drones_) {
      const auto s = cf->snapshot().sitl;
      if (!s) continue;
      any_sitl = true;
      if (s->state != sim::SitlState::running) {
        spdlog::error("{}: sitl firmware {}: {}", cf->config().name, sim::to_string(s->state),
                      s->error.empty() ? "not calibrated in time" : s->error);
      }
    }
    // The Kalman filter starts fusing the poses once the sensors are calibrated; give it the
    // time a powered-on drone has before anyone connects.
    if (any_sitl) std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }

  SimulatedTruth truth(std::size_t index) const override {
    // As of now, not as of its last radio exchange (up to a round, ~8 ms, earlier): a
    // metric sampled on a stale state measures the schedule, not the flight.
    sim::SimulatedCrazyflie* cf = drones_.at(index);
    cf->advance_to(clock_.now());
    const auto snap = cf->snapshot();
    return {snap.vehicle.position, snap.vehicle.velocity, snap.vehicle.attitude};
  }

  void set_mocap_target(std::uint16_t port) override {
    if (!mocap_) start_mocap(sim::MockMocapWire::plain);
    if (mocap_) mocap_->set_target_port(port);
  }
  std::optional<std::uint16_t> start_mock_server(sim::MockMocapWire wire) override {
    if (!mocap_) start_mocap(wire);
    if (!mocap_ || mocap_->config().wire != wire) return std::nullopt;
    return mocap_->server_port();
  }
  void start_mocap(sim::MockMocapWire wire) {
    const config::SimulationConfig& s = config_.simulation;
    sim::MockMocapConfig mc;
    mc.rate_hz = s.mocap_rate_hz;
    mc.noise_m = s.mocap_noise_m;
    mc.latency = from_seconds(s.mocap_latency_ms / 1000.0);
    mc.attitude = true;  // a rigid body; what goes on the air is positioning.mocap.send's
    mc.seed = s.seed;
    mc.wire = wire;
    mc.single_marker = config_.positioning.mocap &&
                       config_.positioning.mocap->tracking == config::MocapTracking::single_marker;
    std::vector<std::string> bodies;
    mocap_drones_.clear();
    for (const auto& [index, cf] : drones_) {
      const auto& d = config_.drones[index];
      bodies.push_back(d.mocap_name.empty() ? d.name : d.mocap_name);
      mocap_drones_.push_back(index);
    }
    auto m = sim::MockMocap::open(mc, std::move(bodies), clock_.now());
    if (!m) {
      spdlog::error("mocap: {}", m.error());
      return;
    }
    mocap_ = std::move(*m);
  }
  std::optional<Nanos> next_mocap_event() const override {
    if (!mocap_) return std::nullopt;
    return mocap_->next_event();
  }
  void step_mocap() override {
    if (!mocap_) return;
    mocap_->step(clock_.now(), [this](std::size_t body) {
      const SimulatedTruth t = truth(mocap_drones_[body]);
      return sim::MockBodyTruth{t.position, t.attitude};
    });
  }
  void set_occluded(std::size_t index, Nanos until) override {
    if (!mocap_) return;
    const auto it = std::find(mocap_drones_.begin(), mocap_drones_.end(), index);
    if (it != mocap_drones_.end()) {
      mocap_->set_occluded(static_cast<std::size_t>(it - mocap_drones_.begin()), until);
    }
  }
  void set_mocap_down(Nanos until) override {
    if (mocap_) mocap_->set_down(until);
  }
  bool has_mocap() const override { return mocap_ != nullptr; }

  void unplug_radio(int id) override { backend_.unplug(dongles_.at(id)->info().serial); }
  void replug_radio(int id) override { backend_.replug(dongles_.at(id)->info().serial); }
  void set_radio_stalled(int id, bool stalled) override { dongles_.at(id)->set_stalled(stalled); }

  void set_dead(std::size_t index, bool dead) override { drones_.at(index)->set_dead(dead); }
  void set_packet_loss(std::size_t index, double uplink, double downlink) override {
    drones_.at(index)->set_packet_loss(uplink, downlink);
  }
  void set_extra_latency(std::size_t index, Nanos latency) override {
    drones_.at(index)->set_extra_latency(latency);
  }
  void reboot(std::size_t index) override { drones_.at(index)->reboot(); }
  void set_signal(std::size_t index, int dbm) override { drones_.at(index)->set_signal(dbm); }
  bool set_battery_sag(std::size_t index, double volts) override {
    if (config_.simulation.firmware == config::SimFirmware::sitl) return false;
    drones_.at(index)->set_battery_sag(volts);
    return true;
  }

 private:
  const config::FlightConfig& config_;  // the station's, which outlives its swarm
  Clock& clock_;
  sim::RadioMedium medium_;
  sim::MockUsbBackend backend_;
  std::map<int, std::shared_ptr<sim::MockCrazyradio>> dongles_;  // radio id -> dongle
  // simulation.unconfigured: in the room, on the modelled firmware (a SITL process each
  // would cost seconds for drones nobody flies), on a shelf far off every pad.
  void add_unconfigured() {
    unconfigured_added_ = true;
    const auto& list = config_.simulation.unconfigured;
    for (std::size_t k = 0; k < list.size(); ++k) {
      auto c = simulated_crazyflie_config(config_, 0, list[k]);
      c.name = "unconfigured" + std::to_string(k);
      c.seed = config_.simulation.seed * 1000 + 900 + k;
      c.initial_position = formation::Vec3(-100.0 - static_cast<double>(k), -100.0, 0.0);
      c.initial_yaw = 0.0;
      c.sitl.reset();
      medium_.add(c);
    }
  }
  bool unconfigured_added_ = false;
  std::map<std::size_t, sim::SimulatedCrazyflie*> drones_;  // drone index -> on the air
  std::unique_ptr<sim::MockMocap> mocap_;
  std::vector<std::size_t> mocap_drones_;  // body k of the mock mocap is this drone
};

}  // namespace

std::unique_ptr<SimulatedSwarm> make_mock_swarm(const config::FlightConfig& config, Clock& clock) {
  return std::make_unique<MockSwarm>(config, clock);
}

}  // namespace flockd::daemon
