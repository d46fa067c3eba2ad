#include "sim/simulated_crazyflie.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/mem_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "sim/crtp_services.hpp"
#include "sim/estimator.hpp"
#include "sim/memory_subsystem.hpp"
#include "sim/power.hpp"
#include "sim/random.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

using namespace crtp;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
// stabilizer_types.h: RATE_HL_COMMANDER (100 Hz) of the 1 kHz stabilizer loop.
constexpr Nanos kHighLevelPeriod = std::chrono::milliseconds(10);

RadioChipConfig radio_chip_config(const SimulatedCrazyflieConfig& c) {
  return {c.radio_queue_depth, c.rssi_dbm, c.rssi_in_empty_ack};
}

PowerConfig power_config(const SimulatedCrazyflieConfig& c) {
  PowerConfig p;
  p.vbat_full = c.vbat_full;
  p.vbat_load_sag = c.vbat_load_sag;
  p.vbat_drain_per_s = c.vbat_drain_per_s;
  p.low_voltage = c.low_voltage;
  return p;
}

void validate(const SimulatedCrazyflieConfig& c) {
  auto fail = [&c](const std::string& what) {
    throw std::invalid_argument("simulated crazyflie " + c.name + ": " + what);
  };
  if (c.address > 0xFFFFFFFFFFull) fail("address above 40 bits");
  if (c.broadcast_address > 0xFFFFFFFFFFull) fail("broadcast address above 40 bits");
  if (c.channel < 0 || c.channel > kMaxRadioChannel) fail("channel outside 0..125");
  if (c.firmware_tick <= Nanos(0)) fail("firmware_tick must be > 0");
  if (c.reboot_duration < Nanos(0)) fail("reboot_duration must be >= 0");
  if (c.radio_queue_depth == 0 || c.firmware_queue_depth == 0) fail("queue depths must be >= 1");
  if (c.firmware_version.size() > kMaxVersionText || c.device_type.size() > kMaxVersionText) {
    fail("version texts are at most 29 characters");
  }
}

}  // namespace

struct SimulatedCrazyflie::Impl {
  Impl(SimulatedCrazyflieConfig c, Nanos t)
      : config(std::move(c)),
        rng(config.seed ^ 0xA5A5F00DCAFEull),
        dynamics(config.dynamics, config.seed),
        radio(radio_chip_config(config)),
        tx(config.firmware_queue_depth),
        supervisor(config.requires_arming),
        estimator(packed_id(config.address)),
        battery(power_config(config)),
        now(t),
        next_tick(t),
        uplink_loss(config.uplink_loss),
        downlink_loss(config.downlink_loss),
        extra_latency(config.extra_latency) {
    for (const auto& f : config.faults) schedule(f.at, f.fault);
    high_level.set_stored_angle_scale(stored_angle_scale_of(config.firmware_version));
    dynamics.reset(config.initial_position, config.initial_yaw);
    if (config.sitl) {
      SitlFirmwareConfig sc = *config.sitl;
      sc.name = config.name;
      sc.seed = config.seed;
      sitl = std::make_unique<SitlFirmware>(std::move(sc), config.dynamics, config.initial_position,
                                            config.initial_yaw);
    }
    boot(t);
  }

  // ---- Time ----

  void advance(Nanos t) {
    if (sitl) {
      // The firmware and the physics run on their own wall clock.
      apply_due_faults(t);
      if (rebooting && t >= reboot_end) rebooting = false;
      now = std::max(now, t);
      return;
    }
    const double dt = to_seconds(config.firmware_tick);
    while (next_tick <= t) {
      tick(next_tick);
      dynamics.step(dt);
      next_tick += config.firmware_tick;
    }
    now = std::max(now, t);
  }

  // ---- Faults ----

  void schedule(Nanos at, CrazyflieFault f) {
    auto pos = std::upper_bound(scheduled.begin(), scheduled.end(), at,
                                [](Nanos a, const ScheduledCrazyflieFault& s) { return a < s.at; });
    scheduled.insert(pos, ScheduledCrazyflieFault{at, std::move(f)});
  }

  void apply_due_faults(Nanos t) {
    while (!scheduled.empty() && scheduled.front().at <= t) {
      const CrazyflieFault f = scheduled.front().fault;
      scheduled.erase(scheduled.begin());
      apply(f, t);
    }
  }

  void apply(const CrazyflieFault& f, Nanos t) {
    if (const auto* d = std::get_if<CrazyflieDead>(&f)) {
      dead = d->dead;
    } else if (const auto* l = std::get_if<CrazyfliePacketLoss>(&f)) {
      uplink_loss = l->uplink;
      downlink_loss = l->downlink;
    } else if (const auto* e = std::get_if<CrazyflieExtraLatency>(&f)) {
      extra_latency = e->latency;
    } else if (std::holds_alternative<CrazyflieReboot>(f)) {
      start_reboot(t);
    } else if (const auto* b = std::get_if<CrazyflieBatterySag>(&f)) {
      battery.set_injected_sag(b->volts);
    } else if (const auto* g = std::get_if<CrazyflieSignal>(&f)) {
      rssi_dbm = g->dbm;
      radio.set_rssi(g->dbm);
    } else if (const auto* k = std::get_if<CrazyflieKnockedOver>(&f)) {
      if (sitl) {
        sitl->knock_over(k->roll);
      } else {
        dynamics.knock_over(k->roll);
      }
    }
  }

  // A failed ASSERT or a hard fault: assertFail stops the motors and resets the STM32
  // (cfassert.c, NVIC_SystemReset), which boots again after reboot_duration. The nRF51 is
  // not reset: it keeps acking meanwhile, and keeps its link state.
  void firmware_reset(Nanos t) {
    ++counters.firmware_resets;
    halted = true;
    halt_end = t + config.reboot_duration;
    dynamics.kill();
  }

  void start_reboot(Nanos t) {
    rebooting = true;
    reboot_end = t + config.reboot_duration;
    dynamics.kill();
    radio.reset();
    if (sitl) sitl->reboot();
  }

  // A fresh firmware at t; the vehicle stays where it is (on the floor after a reboot).
  void boot(Nanos t, bool radio_too = true) {
    if (rebooting || boots > 0) {
      const auto& s = dynamics.state();
      dynamics.reset(s.position, s.yaw);
    }
    rebooting = false;
    halted = false;
    ++boots;
    boot_time = t;
    battery.boot(t);
    if (radio_too) radio.reset();
    tx.clear();
    commander.reset(t);
    high_level.reset(t);
    next_high_level_run = t;
    supervisor.reset(t);
    params.reset();
    log.reset();
    estimator.reset();
  }

  // One firmware tick, in stabilizer.c's order: crtpCommanderBlock, the high-level
  // planner's setpoint into the commander, supervisorUpdate (25 Hz) on the commander's
  // setpoint, supervisorOverrideSetpoint, the controller; then the log blocks.
  void tick(Nanos t) {
    apply_due_faults(t);
    if (rebooting) {
      if (t < reboot_end) return;
      boot(t);
    }
    if (halted) {
      if (t < halt_end) return;
      boot(t, false);
    }
    const auto& s = dynamics.state();
    if (s.motors_on) battery.add_motor_time(to_seconds(config.firmware_tick));
    battery.update(t, s.motors_on);

    high_level.block(!supervisor.motors_allowed());
    // crtpCommanderHighLevelGetSetpoint runs at RATE_HL_COMMANDER, 100 Hz.
    if (t >= next_high_level_run) {
      high_level.run(t, commander, dynamics.estimate(), s.yaw);
      next_high_level_run = t + kHighLevelPeriod;
    }
    supervisor.update(t, supervisor_inputs(t));
    // updateStateEstimatorAndControllerTypes: the stabilizer loop reads the parameter.
    dynamics.set_controller_param(static_cast<std::uint8_t>(params.value(ParamId::controller)));
    // kalmanTask: the initial state is read at the init resetEstimation asks for, which
    // then clears the parameter.
    dynamics.set_estimator_initial(
        {params.value(ParamId::kalman_initial_x), params.value(ParamId::kalman_initial_y),
         params.value(ParamId::kalman_initial_z)},
        params.value(ParamId::kalman_initial_yaw));
    if (params.value(ParamId::kalman_reset) != 0.0) {
      dynamics.reset_estimation();
      params.write("kalman.resetEstimation", 0.0);
    }
    dynamics.command(commander.controller_setpoint(supervisor.setpoint_override(), s.position.z()));
    counters.log_packets += log.run(
        t, boot_time, [this](LogVar v) { return log_value(v); }, tx);
  }

  SupervisorInputs supervisor_inputs(Nanos t) const {
    const auto& s = dynamics.state();
    SupervisorInputs in;
    in.acc_g = accelerometer_g(s);
    in.thrust_over_idle = s.motors_on && s.thrust > 0.0;
    in.setpoint_age = commander.setpoint_age(t);
    in.stop_param = params.value(ParamId::stop) != 0.0;  // supervisor.c paramEmergencyStop
    in.high_level = high_level.state();
    in.high_level_finished = high_level.finished(t);
    return in;
  }

  // ---- Radio ----

  UnicastReception unicast(std::uint64_t exchange_id, std::span<const std::uint8_t> packet,
                           Nanos t) {
    advance(t);
    if (dead || rebooting) return {};
    if (rng.chance(uplink_loss)) {
      ++counters.uplink_lost;
      return {};
    }
    ++counters.unicast_heard;
    const RadioBytes bytes = radio_bytes(packet);
    const RadioChipReception rx = radio.receive(exchange_id, bytes, t);
    if (rx.forward) {
      firmware_receive(bytes, t, false);
      release_one_downlink();
    }
    UnicastReception r;
    r.heard = true;
    if (rng.chance(downlink_loss)) {
      ++counters.downlink_lost;
      return r;
    }
    r.ack = rx.ack;
    return r;
  }

  bool broadcast(std::span<const std::uint8_t> packet, Nanos t) {
    advance(t);
    if (dead || rebooting) return false;
    if (rng.chance(uplink_loss)) {
      ++counters.uplink_lost;
      return false;
    }
    ++counters.broadcasts_heard;
    firmware_receive(radio_bytes(packet), t, true);
    return true;
  }

  // The STM32 hands the radio chip one downlink packet per packet it receives from it
  // (radiolinkSyslinkDispatch); a full nRF51 ring drops it (radio_chip.hpp).
  void release_one_downlink() {
    if (sitl) {
      if (auto b = sitl->pop_downlink()) radio.enqueue(*b);
      return;
    }
    if (halted || tx.empty()) return;
    radio.enqueue(radio_bytes(tx.front().to_wire().span()));
    tx.pop();
  }

  // ---- Firmware (STM32): packets by port ----

  void firmware_receive(const RadioBytes& raw, Nanos t, bool broadcast) {
    if (halted || raw.empty() || is_null_header(raw[0])) return;
    received_log.push_back(SimReceivedPacket{t, broadcast, raw});
    if (received_log.size() > kReceivedLogSize) received_log.pop_front();
    if (sitl) {
      sitl->send(raw.span());
      return;
    }
    auto decoded = decode_packet(raw.span());
    if (!decoded) return;
    if (route(*decoded, t) == Handling::unsupported) ++counters.unsupported;
  }

  Handling route(const CrtpPacket& p, Nanos t) {
    switch (p.port()) {
      case Port::setpoint_generic:
        if (p.channel() == kSetpointChannel) return on_setpoint(p, t);
        if (p.channel() == kMetaCommandChannel) return on_meta(p);
        break;
      case Port::setpoint_hl:
        if (p.channel() == kHighLevelChannel) {
          const auto mask = static_cast<std::uint8_t>(params.value(ParamId::group_mask));
          const Handling h = high_level.on_packet(p, t, mask, tx);
          if (high_level.take_fault()) firmware_reset(t);
          return h;
        }
        break;
      case Port::mem:
        switch (memory.on_packet(p, tx)) {
          case MemoryOutcome::handled:
            return Handling::handled;
          case MemoryOutcome::assert_failed:
            firmware_reset(t);
            return Handling::handled;
          case MemoryOutcome::unsupported:
            break;
        }
        break;
      case Port::supervisor:
        if (p.channel() == kSupervisorCommandChannel) return on_supervisor_request(p, t);
        if (p.channel() == kSupervisorInfoChannel) {
          return supervisor.on_info(p, tx);
        }
        break;
      case Port::localization:
        if (p.channel() == kLocalizationGenericChannel && decode_supervisor_request(p)) {
          return on_supervisor_request(p, t);
        }
        return estimator.on_localization(p, dynamics, params.value(ParamId::ext_pos_std_dev));
      case Port::platform:
        if (p.channel() == kPlatformCommandChannel && decode_supervisor_request(p)) {
          return on_supervisor_request(p, t);
        }
        if (p.channel() == kPlatformVersionChannel) {
          return on_platform_version(
              p, {config.protocol_version, config.firmware_version, config.device_type}, tx);
        }
        break;
      case Port::link:
        return on_link(p, tx);
      case Port::param:
        return params.on_packet(p, tx);
      case Port::log:
        return log.on_packet(p, t, tx);
      default:
        break;
    }
    return Handling::unsupported;
  }

  Handling on_setpoint(const CrtpPacket& p, Nanos t) {
    const DecodedSetpoint d = decode_generic_setpoint(p, dynamics.state());
    switch (d.outcome) {
      case DecodedSetpoint::Outcome::halt:
        firmware_reset(t);  // the decoder's ASSERT on the length
        return Handling::handled;
      case DecodedSetpoint::Outcome::unsupported:
        return Handling::unsupported;
      case DecodedSetpoint::Outcome::accepted:
        break;
    }
    ++counters.setpoints;
    // CRTP is above HIGHLEVEL: always taken, and commanderSetSetpoint then stops the planner
    // (crtpCommanderHighLevelStop: stopped, not disabled), which from now on offers the null
    // setpoint, refused at this priority.
    commander.set_crtp_setpoint(d.setpoint, t, d.hover_height);
    high_level.stop();
    return Handling::handled;
  }

  // notify-setpoints-stop (crtp_commander.c, notifySetpointsStopDecoder ->
  // commanderRelaxPriority): relax to the lowest priority and tell the planner where we
  // are. The planner was stopped by the CRTP setpoints, so at its next run its null setpoint
  // is taken and the motors stop, unless a high-level command (takeoff, go_to, land) has
  // started a plan first.
  Handling on_meta(const CrtpPacket& p) {
    if (!decode_meta_command(p)) return Handling::unsupported;
    commander.relax_priority();
    high_level.tell_state(dynamics.estimate(), dynamics.state().yaw);
    return Handling::handled;
  }

  Handling on_supervisor_request(const CrtpPacket& p, Nanos t) {
    return supervisor.on_request(p, t, tx);
  }

  // ---- Observation ----

  double log_value(LogVar v) const {
    const auto& s = dynamics.state();
    const StateEstimate e = estimator.estimate(dynamics);
    switch (v) {
      case LogVar::x:
        return e.position.x();
      case LogVar::y:
        return e.position.y();
      case LogVar::z:
        return e.position.z();
      case LogVar::vx:
        return e.velocity.x();
      case LogVar::vy:
        return e.velocity.y();
      case LogVar::vz:
        return e.velocity.z();
      case LogVar::yaw:
        return e.yaw / kDeg;
      case LogVar::vbat:
        return battery.vbat(s.motors_on);
      case LogVar::pm_state:
        return static_cast<double>(battery.state());
      case LogVar::supervisor_info:
        return supervisor.info_bits();
      case LogVar::rssi:
        return -rssi_dbm;
      case LogVar::is_connected:
        return radio.is_connected(now);
      case LogVar::num_rx_bc:
        return static_cast<double>(counters.broadcasts_heard & 0xFFFF);
      case LogVar::num_rx_uc:
        return static_cast<double>(radio.counters().forwarded & 0xFFFF);
      case LogVar::thrust:  // stabilizer.thrust: the controller's control.thrust
        return std::clamp(s.thrust_command, 0.0, 65535.0);
      case LogVar::count:
        break;
    }
    return 0.0;
  }

  SimCrazyflieCounters all_counters() const {
    SimCrazyflieCounters c = counters;
    const RadioChipCounters& r = radio.counters();
    c.esb_retransmissions = r.esb_retransmissions;
    c.duplicates_dropped = r.duplicates_dropped;
    c.downlink_retransmitted = r.downlink_retransmitted;
    c.forwarded = r.forwarded;
    c.downlink_dropped = tx.dropped();
    c.radio_queue_dropped = r.queue_full_dropped;
    c.trajectory_writes = memory.counters().writes;
    c.trajectory_reads = memory.counters().reads;
    return c;
  }

  SimCrazyflieSnapshot snapshot() const {
    if (sitl) {
      // Only what the radio chip and the physics know: the firmware's state is in cf2.
      SimCrazyflieSnapshot s;
      s.time = now;
      s.uptime = now - boot_time;
      s.boots = boots;
      s.vehicle = sitl->vehicle();
      s.rebooting = rebooting;
      s.dead = dead;
      s.safelink = radio.safelink();
      s.radio_queue = radio.queued();
      s.firmware_queue = sitl->downlink_queued();
      s.counters = all_counters();
      s.sitl = sitl->status();
      return s;
    }
    const bool motors_on = dynamics.state().motors_on;
    SimCrazyflieSnapshot s;
    s.time = now;
    s.uptime = now - boot_time;
    s.boots = boots;
    s.vehicle = dynamics.state();
    const StateEstimate e = estimator.estimate(dynamics);
    s.estimate = e.position;
    s.estimate_velocity = e.velocity;
    s.estimator_resets = dynamics.estimator_resets();
    s.attitude_error = dynamics.attitude_estimate_error();
    s.setpoint = dynamics.setpoint();
    s.controller = dynamics.controller_type();
    s.supervisor_state = supervisor.state();
    s.priority = commander.priority();
    s.high_level = high_level.state();
    s.high_level_plan = high_level.plan_type();
    s.setpoint_age = commander.setpoint_age(now);
    s.armed = supervisor.armed();
    s.crashed = supervisor.crashed();
    s.tumbled = supervisor.conditions().is_tumbled;
    s.emergency_stopped = supervisor.emergency_stopped();
    s.emergency_watchdog_running = supervisor.watchdog_running();
    s.halted = halted;
    s.rebooting = rebooting;
    s.dead = dead;
    s.safelink = radio.safelink();
    s.vbat = battery.vbat(motors_on);
    s.external_position = estimator.external_position();
    s.radio_queue = radio.queued();
    s.firmware_queue = tx.size();
    s.log_blocks_running = log.running();
    s.counters = all_counters();
    return s;
  }

  const SimulatedCrazyflieConfig config;
  mutable std::mutex mutex;
  int rssi_dbm = config.rssi_dbm;  // the signal now (the signal fault changes it)
  SimRng rng;                      // the injected packet loss
  SimulatedDynamics dynamics;

  // The firmware's modules.
  RadioChip radio;
  TransmitQueue tx;
  Commander commander;
  HighLevelCommander high_level;
  MemorySubsystem memory{high_level.memory()};
  Supervisor supervisor;
  Estimator estimator;
  Battery battery;
  ParamService params;
  LogService log;

  Nanos now{0};
  Nanos next_tick{0};
  Nanos next_high_level_run{0};  // the planner's next 100 Hz run
  Nanos boot_time{0};
  std::uint32_t boots = 0;
  std::vector<ScheduledCrazyflieFault> scheduled;

  // Faults.
  bool dead = false;
  double uplink_loss = 0.0;
  double downlink_loss = 0.0;
  Nanos extra_latency{0};
  bool rebooting = false;
  Nanos reboot_end{0};
  bool halted = false;  // the STM32 resetting after a failed ASSERT or a hard fault
  Nanos halt_end{0};

  std::unique_ptr<SitlFirmware> sitl;  // the real firmware, when config.sitl

  SimCrazyflieCounters counters;  // those of this composition; all_counters() adds the modules'
  std::deque<SimReceivedPacket> received_log;
};

SimulatedCrazyflie::SimulatedCrazyflie(SimulatedCrazyflieConfig config, Nanos now) {
  validate(config);
  impl_ = std::make_unique<Impl>(std::move(config), now);
}

SimulatedCrazyflie::~SimulatedCrazyflie() = default;

const SimulatedCrazyflieConfig& SimulatedCrazyflie::config() const {
  return impl_->config;
}

bool SimulatedCrazyflie::listens(int channel, DataRate rate) const {
  return impl_->config.channel == channel && impl_->config.rate == rate;
}

void SimulatedCrazyflie::advance_to(Nanos t) {
  std::lock_guard lock(impl_->mutex);
  impl_->advance(t);
}

UnicastReception SimulatedCrazyflie::receive_unicast(std::uint64_t exchange_id,
                                                     std::span<const std::uint8_t> packet,
                                                     Nanos t) {
  std::lock_guard lock(impl_->mutex);
  return impl_->unicast(exchange_id, packet, t);
}

bool SimulatedCrazyflie::receive_broadcast(std::span<const std::uint8_t> packet, Nanos t) {
  std::lock_guard lock(impl_->mutex);
  return impl_->broadcast(packet, t);
}

Nanos SimulatedCrazyflie::extra_latency() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->extra_latency;
}

int SimulatedCrazyflie::rssi_dbm() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->rssi_dbm;
}

void SimulatedCrazyflie::apply_fault(const CrazyflieFault& fault) {
  std::lock_guard lock(impl_->mutex);
  impl_->apply(fault, impl_->now);
}

void SimulatedCrazyflie::schedule_fault(Nanos at, CrazyflieFault fault) {
  std::lock_guard lock(impl_->mutex);
  impl_->schedule(at, std::move(fault));
}

bool SimulatedCrazyflie::write_param(std::string_view full_name, double value) {
  std::lock_guard lock(impl_->mutex);
  return impl_->params.write(full_name, value);
}

SimCrazyflieSnapshot SimulatedCrazyflie::snapshot() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->snapshot();
}

TrajectoryMemory SimulatedCrazyflie::trajectory_memory() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->high_level.memory();
}

HighLevelEval SimulatedCrazyflie::high_level_eval(Nanos t) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->high_level.evaluate_at(t);
}

std::vector<SimReceivedPacket> SimulatedCrazyflie::received() const {
  std::lock_guard lock(impl_->mutex);
  return {impl_->received_log.begin(), impl_->received_log.end()};
}

void SimulatedCrazyflie::clear_received() {
  std::lock_guard lock(impl_->mutex);
  impl_->received_log.clear();
}

}  // namespace flockd::sim
