#include "sim/simulated_crazyflie.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "crtp/wire.hpp"
#include "sim/random.hpp"

namespace flockd::sim {

// The codecs, packet types and USB seam of the layer below, whose other end this simulates.
using namespace crtp;

std::string_view to_string(CommanderPriority p) {
  switch (p) {
    case CommanderPriority::disable:
      return "disable";
    case CommanderPriority::high_level:
      return "high_level";
    case CommanderPriority::crtp:
      return "crtp";
  }
  return "?";
}

std::string_view to_string(HighLevelState s) {
  switch (s) {
    case HighLevelState::disabled:
      return "disabled";
    case HighLevelState::active:
      return "active";
    case HighLevelState::stopped:
      return "stopped";
  }
  return "?";
}

std::string_view to_string(SimFlightState s) {
  switch (s) {
    case SimFlightState::not_armed:
      return "not_armed";
    case SimFlightState::ready:
      return "ready";
    case SimFlightState::flying:
      return "flying";
    case SimFlightState::warning_level_out:
      return "warning_level_out";
    case SimFlightState::locked:
      return "locked";
  }
  return "?";
}

namespace {

using namespace std::chrono_literals;

// errno values the firmware answers with (newlib numbering).
constexpr std::uint8_t kEnoent = 2;
constexpr std::uint8_t kE2big = 7;
constexpr std::uint8_t kEnoexec = 8;
constexpr std::uint8_t kEnomem = 12;
constexpr std::uint8_t kEacces = 13;
constexpr std::uint8_t kEbusy = 16;
constexpr std::uint8_t kEexist = 17;
constexpr std::uint8_t kEinval = 22;

// supervisor.c, updateAndPopulateConditions: the setpoint age that raises the commander
// watchdog's warning (-> WarningLevelOut) and timeout (-> ExceptFreeFall -> Locked).
constexpr Nanos kWatchdogLevelOut = 500ms;    // COMMANDER_WDT_TIMEOUT_STABILIZE
constexpr Nanos kWatchdogShutdown = 2000ms;   // COMMANDER_WDT_TIMEOUT_SHUTDOWN
constexpr Nanos kEmergencyWatchdog = 1000ms;  // DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT
constexpr Nanos kRadioActivity = 1000ms;      // radio.isConnected window
constexpr std::size_t kMaxLogBlocks = 16;
constexpr std::size_t kMaxLogOps = 128;
constexpr std::uint8_t kHlTrajectoryDefinitions = 10;  // NUM_TRAJECTORY_DEFINITIONS
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// ---- The tables of contents ----

enum class ParamId : std::uint16_t {
  estimator,
  controller,
  stop,
  en_high_level,
  vtoff,
  vland,
  group_mask,
  echo_delay,
  ext_pos_std_dev,
  revision0,
  count,
};

struct ParamDef {
  std::string_view group;
  std::string_view name;
  ParamType type;
  std::uint8_t flags;
  double initial;
};

constexpr std::array<ParamDef, static_cast<std::size_t>(ParamId::count)> kParams = {{
    {"stabilizer", "estimator", ParamType::uint8, 0, 2},   // 2 = EKF
    {"stabilizer", "controller", ParamType::uint8, 0, 1},  // 1 = PID
    {"stabilizer", "stop", ParamType::uint8, 0, 0},
    {"commander", "enHighLevel", ParamType::uint8, 0, 1},  // a no-op, kept for old clients
    {"hlCommander", "vtoff", ParamType::float32, kParamFlagCore, 0.5},
    {"hlCommander", "vland", ParamType::float32, kParamFlagCore, 0.5},
    {"hlCommander", "groupmask", ParamType::uint8, kParamFlagCore, 0},
    {"crtpsrv", "echoDelay", ParamType::uint16, 0, 0},
    {"locSrv", "extPosStdDev", ParamType::float32, 0, 0.01},
    {"firmware", "revision0", ParamType::uint32, kParamFlagReadOnly, 0x20260400},
}};

enum class LogVar : std::uint16_t {
  x,
  y,
  z,
  vx,
  vy,
  vz,
  yaw,
  vbat,
  pm_state,
  supervisor_info,
  rssi,
  is_connected,
  num_rx_bc,
  num_rx_uc,
  thrust,
  count,
};

struct LogDef {
  std::string_view group;
  std::string_view name;
  LogType type;
};

constexpr std::array<LogDef, static_cast<std::size_t>(LogVar::count)> kLogVars = {{
    {"stateEstimate", "x", LogType::float32},
    {"stateEstimate", "y", LogType::float32},
    {"stateEstimate", "z", LogType::float32},
    {"stateEstimate", "vx", LogType::float32},
    {"stateEstimate", "vy", LogType::float32},
    {"stateEstimate", "vz", LogType::float32},
    {"stateEstimate", "yaw", LogType::float32},  // degrees
    {"pm", "vbat", LogType::float32},
    {"pm", "state", LogType::int8},  // 0 battery, 3 low power
    {"supervisor", "info", LogType::uint16},
    {"radio", "rssi", LogType::uint8},
    {"radio", "isConnected", LogType::uint8},
    {"radio", "numRxBc", LogType::uint16},
    {"radio", "numRxUc", LogType::uint16},
    {"stabilizer", "thrust", LogType::float32},  // PWM units 0..65535
}};

// CRC-32 (IEEE) of the names and types: the TOC fingerprint clients cache by.
std::uint32_t crc32(std::string_view s) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (char c : s) {
    crc ^= static_cast<std::uint8_t>(c);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

std::uint8_t param_toc_type(const ParamDef& d) {
  return static_cast<std::uint8_t>(static_cast<std::uint8_t>(d.type) | d.flags);
}

std::uint32_t param_toc_crc() {
  std::string s;
  for (const auto& d : kParams) {
    s.append(d.group).append(".").append(d.name).push_back(static_cast<char>(param_toc_type(d)));
  }
  return crc32(s);
}

std::uint32_t log_toc_crc() {
  std::string s;
  for (const auto& d : kLogVars) {
    s.append(d.group).append(".").append(d.name).push_back(static_cast<char>(d.type));
  }
  return crc32(s);
}

ParamValue typed_param(ParamType t, double v) {
  switch (t) {
    case ParamType::int8:
      return static_cast<std::int8_t>(v);
    case ParamType::int16:
      return static_cast<std::int16_t>(v);
    case ParamType::int32:
      return static_cast<std::int32_t>(v);
    case ParamType::int64:
      return static_cast<std::int64_t>(v);
    case ParamType::uint8:
      return static_cast<std::uint8_t>(v);
    case ParamType::uint16:
      return static_cast<std::uint16_t>(v);
    case ParamType::uint32:
      return static_cast<std::uint32_t>(v);
    case ParamType::uint64:
      return static_cast<std::uint64_t>(v);
    case ParamType::float64:
      return v;
    case ParamType::fp16:
    case ParamType::float32:
      return static_cast<float>(v);
  }
  return static_cast<float>(v);
}

double as_double(const ParamValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

// IEEE 754 binary16, round half up; overflow to infinity.
std::uint16_t float_to_half(float f) {
  const std::uint32_t x = std::bit_cast<std::uint32_t>(f);
  const auto sign = static_cast<std::uint16_t>((x >> 16) & 0x8000u);
  const std::uint32_t exp8 = (x >> 23) & 0xFFu;
  std::uint32_t mant = x & 0x7FFFFFu;
  if (exp8 == 0xFF) return static_cast<std::uint16_t>(sign | 0x7C00u | (mant ? 0x200u : 0u));
  const int exp = static_cast<int>(exp8) - 127 + 15;
  if (exp >= 31) return static_cast<std::uint16_t>(sign | 0x7C00u);
  if (exp <= 0) {
    if (exp < -10) return sign;
    mant |= 0x800000u;
    const int shift = 14 - exp;
    std::uint32_t h = mant >> shift;
    if ((mant >> (shift - 1)) & 1u) ++h;
    return static_cast<std::uint16_t>(sign | h);
  }
  std::uint32_t h = (static_cast<std::uint32_t>(exp) << 10) | (mant >> 13);
  if (mant & 0x1000u) ++h;  // a carry into the exponent is the right rounding
  return static_cast<std::uint16_t>(sign | h);
}

// The firmware converts a float to the fetch type like an ARM VCVT: truncate, saturate.
void put_log_value(wire::PayloadWriter& w, LogType t, double v) {
  auto sat = [v](double lo, double hi) {
    if (!std::isfinite(v)) return 0.0;
    return std::clamp(std::trunc(v), lo, hi);
  };
  switch (t) {
    case LogType::uint8:
      w.u8(static_cast<std::uint8_t>(sat(0, 255)));
      return;
    case LogType::uint16:
      w.u16(static_cast<std::uint16_t>(sat(0, 65535)));
      return;
    case LogType::uint32:
      w.u32(static_cast<std::uint32_t>(sat(0, 4294967295.0)));
      return;
    case LogType::int8:
      w.i8(static_cast<std::int8_t>(sat(-128, 127)));
      return;
    case LogType::int16:
      w.i16(static_cast<std::int16_t>(sat(-32768, 32767)));
      return;
    case LogType::int32:
      w.i32(static_cast<std::int32_t>(sat(-2147483648.0, 2147483647.0)));
      return;
    case LogType::float32:
      w.f32(static_cast<float>(v));
      return;
    case LogType::fp16:
      w.u16(float_to_half(static_cast<float>(v)));
      return;
  }
}

RadioBytes radio_bytes(std::span<const std::uint8_t> s) {
  return *RadioBytes::from(s.first(std::min<std::size_t>(s.size(), RadioBytes::capacity())));
}

RadioBytes with_header(const RadioBytes& b, std::uint8_t header) {
  std::array<std::uint8_t, RadioBytes::capacity()> a{};
  std::copy(b.span().begin(), b.span().end(), a.begin());
  a[0] = header;
  return radio_bytes(std::span<const std::uint8_t>(a.data(), b.size()));
}

double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

Eigen::Vector3d vec(const Vec3f& v) {
  return {v.x, v.y, v.z};
}

// A straight move of the high-level setpoint: smooth (quintic, rest to rest) or linear.
struct HlPlan {
  Nanos t0{0};
  double duration = 1.0;  // s
  Eigen::Vector3d from = Eigen::Vector3d::Zero();
  Eigen::Vector3d to = Eigen::Vector3d::Zero();
  double yaw_from = 0.0;
  double yaw_to = 0.0;
  bool linear = false;
  bool landing = false;  // stops the motors when it ends
};

struct HlEval {
  Eigen::Vector3d pos, vel, acc;
  double yaw = 0.0;
  double yaw_rate = 0.0;
  bool finished = false;
};

HlEval evaluate(const HlPlan& p, Nanos t) {
  const double tau = std::clamp(to_seconds(t - p.t0) / p.duration, 0.0, 1.0);
  double s = tau, ds = 1.0 / p.duration, dds = 0.0;
  if (!p.linear) {
    const double t2 = tau * tau, t3 = t2 * tau;
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / p.duration;
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (p.duration * p.duration);
  }
  if (tau >= 1.0) ds = dds = 0.0;
  const Eigen::Vector3d d = p.to - p.from;
  const double dyaw = wrap_angle(p.yaw_to - p.yaw_from);
  return {p.from + s * d, ds * d,    dds * d, wrap_angle(p.yaw_from + s * dyaw),
          ds * dyaw,      tau >= 1.0};
}

struct LogBlock {
  std::uint8_t id = 0;
  std::vector<LogBlockEntry> entries;
  bool running = false;
  bool once = false;
  Nanos period{0};
  Nanos next{0};
  std::size_t value_bytes() const {
    std::size_t n = 0;
    for (const auto& e : entries) n += log_type_size(e.fetch_as);
    return n;
  }
};

enum class LastSent { empty_ack, service, queue };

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
        now(t),
        next_tick(t),
        uplink_loss(config.uplink_loss),
        downlink_loss(config.downlink_loss),
        extra_latency(config.extra_latency) {
    for (const auto& f : config.faults) schedule(f.at, f.fault);
    dynamics.reset(config.initial_position, config.initial_yaw);
    boot(t);
  }

  // ---- Time ----

  void advance(Nanos t) {
    const double dt = to_seconds(config.firmware_tick);
    while (next_tick <= t) {
      tick(next_tick);
      dynamics.step(dt);
      next_tick += config.firmware_tick;
    }
    now = std::max(now, t);
  }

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
      battery_sag = b->volts;
    }
  }

  void start_reboot(Nanos t) {
    rebooting = true;
    reboot_end = t + config.reboot_duration;
    dynamics.kill();
    reset_radio_chip();
  }

  void reset_radio_chip() {
    safelink = false;
    curr_up = curr_down = 1;
    last_sent = LastSent::empty_ack;
    last_sent_bytes = RadioBytes();
    service_pending = false;
    radio_queue.clear();
    have_exchange = false;
  }

  // A fresh firmware at t; the vehicle stays where it is (on the floor after a reboot).
  void boot(Nanos t) {
    if (rebooting || boots > 0) {
      const auto& s = dynamics.state();
      dynamics.reset(s.position, s.yaw);
    }
    rebooting = false;
    halted = false;
    ++boots;
    boot_time = t;
    reset_radio_chip();
    fw_queue.clear();
    priority = CommanderPriority::disable;
    setpoint = SimSetpoint{};
    hover_height.reset();
    setpoint_time = t;
    level_out = false;
    level_height = 0.0;
    hl_state = HighLevelState::disabled;
    locked = false;
    emergency_stopped = false;
    estop_watchdog = false;
    armed = !config.requires_arming;
    params.clear();
    for (const auto& d : kParams) params.push_back(d.initial);
    log_blocks.clear();
    external_position.reset();
  }

  void tick(Nanos t) {
    apply_due_faults(t);
    if (rebooting) {
      if (t < reboot_end) return;
      boot(t);
    }
    if (halted) return;
    const auto& s = dynamics.state();
    if (s.motors_on) motor_seconds += to_seconds(config.firmware_tick);

    if (estop_watchdog && t - estop_watchdog_last > kEmergencyWatchdog) emergency_stop();

    if (!locked) {
      run_high_level(t);
      // The supervisor's commander watchdog, while flying (supervisor.c,
      // updateAndPopulateConditions, and the Flying / WarningLevelOut transitions of
      // supervisor_state_machine.c): older than 2 s, ExceptFreeFall then Locked, motors
      // off until reboot; older than 0.5 s, WarningLevelOut; fresh again, Flying.
      // The priority is left alone: commander.c's commanderGetSetpoint in this firmware
      // only reads the setpoint (older firmware dropped to disable here), so the last
      // setpoint's CRTP priority still shuts the high-level planner out.
      const Nanos age = t - setpoint_time;
      if (s.motors_on && age > kWatchdogShutdown) {
        lock();
      } else if (s.motors_on && age > kWatchdogLevelOut) {
        if (!level_out) level_height = level_out_height();
        level_out = true;
      } else if (age <= kWatchdogLevelOut) {
        level_out = false;
      }
    }
    if (!locked) {
      if (!can_fly() || param(ParamId::stop) != 0.0) {
        dynamics.command(SimSetpoint{SimSetpoint::Kind::stop});
      } else if (level_out) {
        // supervisor.c, supervisorOverrideSetpoint in WarningLevelOut: x and y disabled,
        // roll and pitch 0, yaw rate 0, z as the last setpoint had it. The controller's
        // level setpoint: levelled, height held, coasting horizontally on drag alone.
        SimSetpoint level;
        level.kind = SimSetpoint::Kind::level;
        level.position = setpoint.position;  // x and y unused, as in the firmware
        level.position.z() = level_height;
        dynamics.command(level);
      } else {
        dynamics.command(setpoint);
      }
    }
    run_log_blocks(t);
  }

  // ---- Commander and high-level commander ----

  bool can_fly() const { return !locked && !halted && armed; }

  // The height the level-out holds. supervisorOverrideSetpoint "keeps Z as it is": the
  // last setpoint's z mode and z value stay. Position, full-state (including the
  // high-level planner's) and hover setpoints are absolute in z (crtp_commander_generic.c:
  // modeAbs), so the z PIDs go on holding that height. Velocity-world setpoints are
  // modeVelocity in z: the firmware would keep flying their vz. The dynamics' level
  // setpoint only holds a height, so here the height at the start of the level-out is
  // held: the same as the firmware for vz = 0 (the usual case), while with vz != 0 a real
  // drone would go on climbing or sinking at vz until the 2 s lock.
  double level_out_height() const {
    switch (setpoint.kind) {
      case SimSetpoint::Kind::position:
      case SimSetpoint::Kind::full_state:
        return setpoint.position.z();
      default:
        return hover_height.value_or(dynamics.state().position.z());
    }
  }

  void lock() {
    locked = true;
    level_out = false;
    hl_state = HighLevelState::disabled;
    dynamics.kill();
  }

  void emergency_stop() {
    emergency_stopped = true;
    lock();
  }

  void accept_crtp_setpoint(const SimSetpoint& sp, Nanos t,
                            std::optional<double> hover_z = std::nullopt) {
    ++counters.setpoints;
    // CRTP is above HIGHLEVEL: always taken, and it disables the high-level planner.
    priority = CommanderPriority::crtp;
    hl_state = HighLevelState::disabled;
    setpoint = sp;
    hover_height = hover_z;
    setpoint_time = t;
    level_out = false;
  }

  void run_high_level(Nanos t) {
    const auto& s = dynamics.state();
    if (hl_state != HighLevelState::active) {
      // Not flying a plan: its initial conditions follow the state estimate.
      hl_pos = dynamics.estimate();
      hl_yaw = s.yaw;
    }
    if (hl_state == HighLevelState::disabled || priority > CommanderPriority::high_level) return;
    if (hl_state == HighLevelState::active) {
      const HlEval ev = evaluate(hl_plan, t);
      hl_pos = ev.pos;
      hl_yaw = ev.yaw;
      if (hl_plan.landing && ev.finished) {
        hl_state = HighLevelState::stopped;
      } else {
        setpoint.kind = SimSetpoint::Kind::full_state;
        setpoint.position = ev.pos;
        setpoint.velocity = ev.vel;
        setpoint.acceleration = ev.acc;
        setpoint.yaw = ev.yaw;
        setpoint.yaw_rate = ev.yaw_rate;
      }
    }
    if (hl_state == HighLevelState::stopped) setpoint = SimSetpoint{SimSetpoint::Kind::stop};
    priority = CommanderPriority::high_level;
    setpoint_time = t;
  }

  bool in_group(std::uint8_t mask) const {
    const auto mine = static_cast<std::uint8_t>(param(ParamId::group_mask));
    return mask == kAllGroups || (mask & mine) != 0;
  }

  void start_plan(Nanos t, const Eigen::Vector3d& to, double yaw_to, double duration, bool linear,
                  bool landing) {
    Eigen::Vector3d from = hl_pos;
    double yaw_from = hl_yaw;
    if (hl_state == HighLevelState::active) {
      const HlEval ev = evaluate(hl_plan, t);
      from = ev.pos;
      yaw_from = ev.yaw;
    }
    hl_plan = HlPlan{t, std::max(duration, 1e-3), from, to, yaw_from, yaw_to, linear, landing};
    hl_state = HighLevelState::active;
  }

  Eigen::Vector3d plan_origin(Nanos t) const {
    return hl_state == HighLevelState::active ? evaluate(hl_plan, t).pos : hl_pos;
  }
  double plan_origin_yaw(Nanos t) const {
    return hl_state == HighLevelState::active ? evaluate(hl_plan, t).yaw : hl_yaw;
  }

  // ---- Supervisor ----

  std::uint16_t supervisor_bits() const {
    const auto& s = dynamics.state();
    const bool hl_finished = hl_state != HighLevelState::active || evaluate(hl_plan, now).finished;
    std::uint16_t b = 0;
    auto set = [&b](SupervisorInfo i, bool v) {
      if (v) b = static_cast<std::uint16_t>(b | (1u << (static_cast<unsigned>(i) - 1)));
    };
    set(SupervisorInfo::can_be_armed, !locked && !halted);
    set(SupervisorInfo::is_armed, armed);
    set(SupervisorInfo::is_auto_armed, !config.requires_arming);
    set(SupervisorInfo::can_fly, can_fly());
    set(SupervisorInfo::is_flying, s.motors_on);
    set(SupervisorInfo::is_locked, locked);
    set(SupervisorInfo::hl_control_active,
        hl_state == HighLevelState::active && priority <= CommanderPriority::high_level);
    set(SupervisorInfo::hl_traj_finished, hl_finished);
    set(SupervisorInfo::hl_control_disabled, hl_state == HighLevelState::disabled);
    return b;
  }

  SimFlightState flight_state() const {
    if (locked) return SimFlightState::locked;
    if (!armed) return SimFlightState::not_armed;
    if (!dynamics.state().motors_on) return SimFlightState::ready;
    return level_out ? SimFlightState::warning_level_out : SimFlightState::flying;
  }

  double vbat() const {
    double v = config.vbat_full - config.vbat_drain_per_s * motor_seconds - battery_sag;
    if (dynamics.state().motors_on) v -= config.vbat_load_sag;
    return v;
  }

  double param(ParamId id) const { return params[static_cast<std::size_t>(id)]; }

  // ---- Radio chip (nRF51) ----

  UnicastReception unicast(std::uint64_t exchange_id, std::span<const std::uint8_t> packet,
                           Nanos t) {
    advance(t);
    if (dead || rebooting) return {};
    if (rng.chance(uplink_loss)) {
      ++counters.uplink_lost;
      return {};
    }
    ++counters.unicast_heard;
    RadioBytes ack;
    if (have_exchange && exchange_id == last_exchange) {
      // Same packet id and CRC: the ack went missing; send the same one again.
      ++counters.esb_retransmissions;
      ack = last_sent_bytes;
    } else {
      have_exchange = true;
      last_exchange = exchange_id;
      ack = radio_receive(radio_bytes(packet), t);
    }
    UnicastReception r;
    r.heard = true;
    if (rng.chance(downlink_loss)) {
      ++counters.downlink_lost;
      return r;
    }
    r.ack = ack;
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

  // The nRF51's reception of a new packet on its own address: the ack is chosen before the
  // STM32 sees the packet, so a reply can only ride on a later ack.
  RadioBytes radio_receive(const RadioBytes& b, Nanos t) {
    if (b.size() == 3 && (b[0] & 0xF3) == 0xF3 && b[1] == kSafelinkCommand) {
      safelink = b[2] != 0;
      service = b;
      service_pending = true;
      const RadioBytes a = setup_tx(false);
      curr_up = curr_down = 1;
      return a;
    }
    if (b.empty()) return setup_tx(true);  // no header to look at
    const bool forward = !safelink || ((b[0] & 0x08) != (curr_up << 3));
    if (forward) {
      curr_up ^= 1;
    } else {
      ++counters.duplicates_dropped;
    }
    RadioBytes a;
    if (!safelink || ((b[0] & 0x04) != (curr_down << 2))) {
      curr_down ^= 1;
      a = setup_tx(false);
    } else {
      ++counters.downlink_retransmitted;
      a = setup_tx(true);
    }
    if (forward) {
      ++counters.forwarded;
      last_unicast = t;
      heard_unicast = true;
      firmware_receive(b, t, false);
      release_one_downlink();
    }
    return a;
  }

  // What goes into the next ack. Mirrors the nRF51 firmware, including that anything but an
  // empty ack counts as delivered when the host moves on (also the safelink echo, which then
  // takes a queued packet with it).
  RadioBytes setup_tx(bool retry) {
    if (retry) return last_sent_bytes;
    if (last_sent != LastSent::empty_ack && !radio_queue.empty()) radio_queue.pop_front();
    if (last_sent == LastSent::service) service_pending = false;
    if (service_pending) {
      last_sent = LastSent::service;
      last_sent_bytes = service;
    } else if (!radio_queue.empty()) {
      if (safelink) {
        radio_queue.front() = with_header(
            radio_queue.front(),
            static_cast<std::uint8_t>((radio_queue.front()[0] & 0xF3) | (curr_down << 2)));
      }
      last_sent = LastSent::queue;
      last_sent_bytes = radio_queue.front();
    } else {
      std::array<std::uint8_t, 3> empty{static_cast<std::uint8_t>(0xF3 | (curr_down << 2)), 0x01,
                                        static_cast<std::uint8_t>(-config.rssi_dbm)};
      last_sent = LastSent::empty_ack;
      last_sent_bytes = radio_bytes(
          std::span<const std::uint8_t>(empty.data(), config.rssi_in_empty_ack ? empty.size() : 1));
    }
    return last_sent_bytes;
  }

  // The STM32 hands the radio chip one downlink packet per packet it receives from it.
  void release_one_downlink() {
    if (halted || fw_queue.empty() || radio_queue.size() >= config.radio_queue_depth) return;
    radio_queue.push_back(radio_bytes(fw_queue.front().to_wire().span()));
    fw_queue.pop_front();
  }

  // ---- Firmware (STM32) ----

  void send(const CrtpPacket& p) {
    if (fw_queue.size() >= config.firmware_queue_depth) {
      ++counters.downlink_dropped;
      return;
    }
    fw_queue.push_back(p);
  }
  void send(const Result<CrtpPacket>& p) {
    if (p) send(*p);
  }

  void firmware_receive(const RadioBytes& raw, Nanos t, bool broadcast) {
    if (halted || raw.empty() || is_null_header(raw[0])) return;
    received_log.push_back(SimReceivedPacket{t, broadcast, raw});
    if (received_log.size() > kReceivedLogSize) received_log.pop_front();
    auto decoded = decode_packet(raw.span());
    if (!decoded) return;
    const CrtpPacket& p = *decoded;
    switch (p.port()) {
      case Port::setpoint_generic:
        if (p.channel() == kSetpointChannel) return on_setpoint(p, t);
        if (p.channel() == kMetaCommandChannel) return on_meta(p);
        break;
      case Port::setpoint_hl:
        if (p.channel() == kHighLevelChannel) return on_high_level(p, t);
        break;
      case Port::supervisor:
        if (p.channel() == kSupervisorCommandChannel) return on_supervisor_request(p, t);
        if (p.channel() == kSupervisorInfoChannel) return on_supervisor_info(p);
        break;
      case Port::localization:
        if (p.channel() == kLocalizationGenericChannel && decode_supervisor_request(p)) {
          return on_supervisor_request(p, t);
        }
        return on_localization(p);
      case Port::platform:
        if (p.channel() == kPlatformCommandChannel && decode_supervisor_request(p)) {
          return on_supervisor_request(p, t);
        }
        if (p.channel() == kPlatformVersionChannel) return on_version(p);
        break;
      case Port::link:
        if (p.channel() == kLinkEchoChannel) return send(p);
        if (p.channel() == kLinkSourceChannel) return send(encode_source_reply(kSourceMagic));
        if (p.channel() == kLinkSinkChannel) return;
        break;
      case Port::param:
        return on_param(p);
      case Port::log:
        return on_log(p, t);
      default:
        break;
    }
    ++counters.unsupported;
  }

  void on_setpoint(const CrtpPacket& p, Nanos t) {
    auto sp = decode_generic_setpoint(p);
    if (!sp) {
      const std::uint8_t type = p.size() > 0 ? p.payload()[0] : 0;
      switch (type) {
        case 0:
        case 1:
        case 5:
        case 6:
        case 7:
        case 8:
        case 10:
          // A known type of the wrong length: the firmware ASSERTs and halts.
          halted = true;
          dynamics.kill();
          return;
        case 2:
        case 3:
        case 4:
        case 9:
        case 11:
          ++counters.unsupported;  // attitude-level setpoints: not modelled
          return;
        default:
          // The firmware zero-fills, and an unknown type decodes to the stop setpoint.
          return accept_crtp_setpoint(SimSetpoint{SimSetpoint::Kind::stop}, t);
      }
    }
    SimSetpoint out;
    const auto& s = dynamics.state();
    if (std::holds_alternative<StopSetpoint>(*sp)) {
      out.kind = SimSetpoint::Kind::stop;
    } else if (const auto* pos = std::get_if<PositionSetpoint>(&*sp)) {
      out.kind = SimSetpoint::Kind::position;
      out.position = vec(pos->position);
      out.yaw = pos->yaw_deg * kDeg;
    } else if (const auto* v = std::get_if<VelocityWorldSetpoint>(&*sp)) {
      out.kind = SimSetpoint::Kind::velocity;
      out.velocity = vec(v->velocity);
      out.yaw_rate = v->yaw_rate_deg_s * kDeg;
    } else if (const auto* h = std::get_if<HoverSetpoint>(&*sp)) {
      // Body-frame velocity and an absolute height; the height is held by a proportional
      // vertical velocity (the controller takes no mixed setpoint).
      out.kind = SimSetpoint::Kind::velocity;
      const double c = std::cos(s.yaw), sn = std::sin(s.yaw);
      out.velocity = {c * h->vx - sn * h->vy, sn * h->vx + c * h->vy,
                      std::clamp(2.0 * (h->z_distance - s.position.z()), -1.0, 1.0)};
      out.yaw_rate = h->yaw_rate_deg_s * kDeg;
      return accept_crtp_setpoint(out, t, static_cast<double>(h->z_distance));
    } else if (const auto* f = std::get_if<FullStateSetpoint>(&*sp)) {
      out.kind = SimSetpoint::Kind::full_state;
      out.position = vec(f->position);
      out.velocity = vec(f->velocity);
      out.acceleration = vec(f->acceleration);
      const auto& q = f->attitude;
      out.yaw = std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
      out.yaw_rate = f->angular_rate.z;
    }
    accept_crtp_setpoint(out, t);
  }

  void on_meta(const CrtpPacket& p) {
    if (!decode_meta_command(p)) {
      ++counters.unsupported;
      return;
    }
    // Relax to the lowest priority and tell the planner where we are; the planner stays
    // disabled until a high-level command, so the last setpoint keeps ageing.
    priority = CommanderPriority::high_level;
    hl_pos = dynamics.estimate();
    hl_yaw = dynamics.state().yaw;
  }

  void on_high_level(const CrtpPacket& p, Nanos t) {
    const auto pl = p.payload();
    HlReply reply{pl.empty() ? std::uint8_t{0} : pl[0], pl.size() > 1 ? pl[1] : std::uint8_t{0},
                  pl.size() > 2 ? pl[2] : std::uint8_t{0}, 0};
    reply.result = high_level_command(p, t);
    send(encode_hl_reply(reply));
  }

  std::uint8_t high_level_command(const CrtpPacket& p, Nanos t) {
    auto cmd = decode_hl_command(p);
    if (!cmd) return kEnoexec;  // also the deprecated forms: not modelled
    if (const auto* takeoff = std::get_if<HlTakeoff>(&*cmd)) {
      if (locked) return kEbusy;
      if (!in_group(takeoff->group_mask)) return 0;
      const Eigen::Vector3d o = plan_origin(t);
      const double yaw = takeoff->use_current_yaw ? plan_origin_yaw(t) : takeoff->yaw_rad;
      start_plan(t, {o.x(), o.y(), takeoff->height_m}, yaw, takeoff->duration_s, false, false);
    } else if (const auto* land = std::get_if<HlLand>(&*cmd)) {
      if (locked) return kEbusy;
      if (!in_group(land->group_mask)) return 0;
      const Eigen::Vector3d o = plan_origin(t);
      const double yaw = land->use_current_yaw ? plan_origin_yaw(t) : land->yaw_rad;
      start_plan(t, {o.x(), o.y(), land->height_m}, yaw, land->duration_s, false, true);
    } else if (const auto* stop = std::get_if<HlStop>(&*cmd)) {
      if (in_group(stop->group_mask)) hl_state = HighLevelState::stopped;
    } else if (const auto* go = std::get_if<HlGoTo>(&*cmd)) {
      if (locked) return kEbusy;
      if (!in_group(go->group_mask)) return 0;
      Eigen::Vector3d to{go->x, go->y, go->z};
      double yaw = go->yaw_rad;
      if (go->relative) {
        to += plan_origin(t);
        yaw += plan_origin_yaw(t);
      }
      start_plan(t, to, yaw, go->duration_s, go->linear, false);
    } else if (std::holds_alternative<HlStartTrajectory>(*cmd)) {
      if (locked) return kEbusy;
      ++counters.unsupported;  // no trajectory memory: accepted, nothing flown
    } else if (const auto* define = std::get_if<HlDefineTrajectory>(&*cmd)) {
      if (define->trajectory_id >= kHlTrajectoryDefinitions) return kEnoexec;
    }
    return 0;
  }

  void on_supervisor_request(const CrtpPacket& p, Nanos t) {
    auto req = decode_supervisor_request(p);
    if (!req) {
      ++counters.unsupported;
      return;
    }
    const int version = req->legacy ? kProtocolSupervisorPort - 1 : kProtocolSupervisorPort;
    switch (req->command) {
      case SupervisorCommand::arm: {
        const bool ok = !locked && !halted;
        if (ok) armed = req->arm;
        send(encode_arm_reply({ok, armed}, version));
        return;
      }
      case SupervisorCommand::crash_recovery:
        send(encode_crash_recovery_reply({!locked, !locked}, version));
        return;
      case SupervisorCommand::emergency_stop:
        emergency_stop();
        return;
      case SupervisorCommand::emergency_stop_watchdog:
        estop_watchdog = true;
        estop_watchdog_last = t;
        return;
    }
  }

  void on_supervisor_info(const CrtpPacket& p) {
    auto q = decode_supervisor_info_request(p);
    if (!q) {
      ++counters.unsupported;
      return;
    }
    const std::uint16_t bits = supervisor_bits();
    const std::uint16_t value =
        *q == SupervisorInfo::state_bitfield ? bits : (supervisor_state_bit(bits, *q) ? 1 : 0);
    send(encode_supervisor_info_reply({*q, value}));
  }

  void on_localization(const CrtpPacket& p) {
    auto m = decode_localization(p);
    if (!m) {
      ++counters.unsupported;
      return;
    }
    const std::uint8_t me = packed_id(config.address);
    if (const auto* position = std::get_if<ExtPosition>(&*m)) {
      external_position = vec(position->position);
    } else if (const auto* pose = std::get_if<ExtPose>(&*m)) {
      external_position = vec(pose->position);
    } else if (const auto* positions = std::get_if<std::vector<PackedPosition>>(&*m)) {
      for (const auto& i : *positions) {
        if (i.id == me) external_position = vec(i.position);
      }
    } else if (const auto* poses = std::get_if<std::vector<PackedPose>>(&*m)) {
      for (const auto& i : *poses) {
        if (i.id == me) external_position = vec(i.position);
      }
    }
  }

  void on_version(const CrtpPacket& p) {
    auto which = decode_version_request(p);
    if (!which) {
      ++counters.unsupported;
      return;
    }
    switch (*which) {
      case VersionCommand::protocol_version:
        send(encode_protocol_version_reply(config.protocol_version));
        return;
      case VersionCommand::firmware_version:
        send(encode_version_text_reply({*which, config.firmware_version}));
        return;
      case VersionCommand::device_type:
        send(encode_version_text_reply({*which, config.device_type}));
        return;
    }
  }

  void on_param(const CrtpPacket& p) {
    const std::size_t count = kParams.size();
    switch (p.channel()) {
      case kTocChannel: {
        auto req = decode_toc_request(TocKind::param, p);
        if (!req) break;
        if (req->command == TocCommand::get_info_v2) {
          static const std::uint32_t crc = param_toc_crc();
          return send(encode_toc_info_reply(TocKind::param,
                                            {static_cast<std::uint16_t>(count), crc, 0, 0}));
        }
        if (req->id >= count) return send(encode_toc_item_end_reply(TocKind::param));
        const auto& d = kParams[req->id];
        return send(encode_toc_item_reply(
            TocKind::param,
            {req->id, param_toc_type(d), std::string(d.group), std::string(d.name)}));
      }
      case kParamReadChannel: {
        auto id = decode_param_read_request(p);
        if (!id) break;
        if (*id >= count) return send(encode_param_read_reply({*id, kEnoent, {}}));
        return send(encode_param_read_reply(
            {*id, 0, encode_param_value(typed_param(kParams[*id].type, params[*id]))}));
      }
      case kParamWriteChannel: {
        auto w = decode_param_write(p);
        if (!w) break;
        if (w->id >= count) {
          const std::array<std::uint8_t, 1> not_found{kEnoent};
          return send(encode_param_write_raw(w->id, not_found));
        }
        const auto& d = kParams[w->id];
        if (d.flags & kParamFlagReadOnly) return;  // no answer
        auto v = decode_param_value(d.type, w->value.span());
        if (!v) break;
        params[w->id] = as_double(*v);
        return send(encode_param_write_raw(w->id, w->value.span()));
      }
      case kParamMiscChannel: {
        auto s = decode_param_set_by_name(p);
        if (!s) break;
        return send(encode_param_set_by_name_reply({s->group, s->name, set_by_name(*s)}));
      }
      default:
        break;
    }
    ++counters.unsupported;
  }

  std::uint8_t set_by_name(const ParamSetByName& s) {
    for (std::size_t i = 0; i < kParams.size(); ++i) {
      const auto& d = kParams[i];
      if (d.group != s.group || d.name != s.name) continue;
      if (d.flags & kParamFlagReadOnly) return kEacces;
      if (d.type != s.type) return kEinval;
      auto v = decode_param_value(d.type, s.value.span());
      if (!v) return kEinval;
      params[i] = as_double(*v);
      return 0;
    }
    return kEnoent;
  }

  void on_log(const CrtpPacket& p, Nanos t) {
    if (p.channel() == kTocChannel) {
      auto req = decode_toc_request(TocKind::log, p);
      if (!req) {
        ++counters.unsupported;
        return;
      }
      if (req->command == TocCommand::get_info_v2) {
        static const std::uint32_t crc = log_toc_crc();
        return send(encode_toc_info_reply(
            TocKind::log,
            {static_cast<std::uint16_t>(kLogVars.size()), crc,
             static_cast<std::uint8_t>(kMaxLogBlocks), static_cast<std::uint8_t>(kMaxLogOps)}));
      }
      if (req->id >= kLogVars.size()) return send(encode_toc_item_end_reply(TocKind::log));
      const auto& d = kLogVars[req->id];
      return send(encode_toc_item_reply(TocKind::log, {req->id, static_cast<std::uint8_t>(d.type),
                                                       std::string(d.group), std::string(d.name)}));
    }
    if (p.channel() != kLogControlChannel) {
      ++counters.unsupported;
      return;
    }
    auto req = decode_log_control_request(p);
    if (!req) {
      ++counters.unsupported;
      return;
    }
    send(encode_log_control_reply({req->command, req->block_id, log_control(*req, t)}));
  }

  std::size_t log_ops() const {
    std::size_t n = 0;
    for (const auto& b : log_blocks) n += b.entries.size();
    return n;
  }

  LogBlock* find_block(std::uint8_t id) {
    for (auto& b : log_blocks) {
      if (b.id == id) return &b;
    }
    return nullptr;
  }

  std::uint8_t add_entries(LogBlock& b, const std::vector<LogBlockEntry>& entries) {
    for (const auto& e : entries) {
      if (e.var_id >= kLogVars.size()) return kEnoent;
    }
    if (log_ops() + entries.size() > kMaxLogOps) return kEnomem;
    std::size_t bytes = b.value_bytes();
    for (const auto& e : entries) bytes += log_type_size(e.fetch_as);
    if (bytes > kMaxLogValueBytes) return kE2big;
    b.entries.insert(b.entries.end(), entries.begin(), entries.end());
    return 0;
  }

  std::uint8_t log_control(const LogControlRequest& r, Nanos t) {
    LogBlock* b = find_block(r.block_id);
    switch (r.command) {
      case LogControlCommand::create_block: {
        if (b) return kEexist;
        if (log_blocks.size() >= kMaxLogBlocks) return kEnomem;
        LogBlock fresh;
        fresh.id = r.block_id;
        if (const std::uint8_t e = add_entries(fresh, r.entries); e != 0) return e;
        log_blocks.push_back(std::move(fresh));
        return 0;
      }
      case LogControlCommand::append_block:
        if (!b) return kEnoent;
        return add_entries(*b, r.entries);
      case LogControlCommand::delete_block:
        if (!b) return kEnoent;
        log_blocks.erase(log_blocks.begin() + (b - log_blocks.data()));
        return 0;
      case LogControlCommand::start_block:
      case LogControlCommand::start_block_v2:
        if (!b) return kEnoent;
        b->running = true;
        b->once = r.period_ms == 0;
        b->period = std::chrono::milliseconds(r.period_ms);
        b->next = t + b->period;
        return 0;
      case LogControlCommand::stop_block:
        if (!b) return kEnoent;
        b->running = false;
        return 0;
      case LogControlCommand::reset:
        log_blocks.clear();
        return 0;
      case LogControlCommand::create_block_v1:
      case LogControlCommand::append_block_v1:
        return kEnoexec;
    }
    return kEnoexec;
  }

  double log_value(LogVar v) const {
    const auto& s = dynamics.state();
    const Eigen::Vector3d e = dynamics.estimate();
    switch (v) {
      case LogVar::x:
        return e.x();
      case LogVar::y:
        return e.y();
      case LogVar::z:
        return e.z();
      case LogVar::vx:
        return s.velocity.x();
      case LogVar::vy:
        return s.velocity.y();
      case LogVar::vz:
        return s.velocity.z();
      case LogVar::yaw:
        return s.yaw / kDeg;
      case LogVar::vbat:
        return vbat();
      case LogVar::pm_state:
        return vbat() < config.low_voltage ? 3.0 : 0.0;
      case LogVar::supervisor_info:
        return supervisor_bits();
      case LogVar::rssi:
        return -config.rssi_dbm;
      case LogVar::is_connected:
        return heard_unicast && now - last_unicast < kRadioActivity;
      case LogVar::num_rx_bc:
        return static_cast<double>(counters.broadcasts_heard & 0xFFFF);
      case LogVar::num_rx_uc:
        return static_cast<double>(counters.forwarded & 0xFFFF);
      case LogVar::thrust: {
        const auto& d = config.dynamics;
        const double max_n = d.max_thrust_to_weight * d.mass * SimDynamicsParams::gravity;
        return std::clamp(s.thrust / max_n, 0.0, 1.0) * 65535.0;
      }
      case LogVar::count:
        break;
    }
    return 0.0;
  }

  void run_log_blocks(Nanos t) {
    for (auto& b : log_blocks) {
      if (!b.running || b.next > t) continue;
      wire::PayloadWriter w;
      for (const auto& e : b.entries) {
        put_log_value(w, e.fetch_as, log_value(static_cast<LogVar>(e.var_id)));
      }
      const auto uptime_ms = std::chrono::duration_cast<std::chrono::milliseconds>(t - boot_time);
      LogData d;
      d.block_id = b.id;
      d.timestamp_ms = static_cast<std::uint32_t>(uptime_ms.count()) & 0xFFFFFFu;
      d.values = *SmallBytes<kMaxLogValueBytes>::from(w.view());
      ++counters.log_packets;
      send(encode_log_data(d));
      if (b.once) {
        b.running = false;
      } else {
        b.next += b.period;
        if (b.next <= t) b.next = t + b.period;  // late: no burst, like a timer
      }
    }
  }

  SimCrazyflieSnapshot snapshot() const {
    SimCrazyflieSnapshot s;
    s.time = now;
    s.uptime = now - boot_time;
    s.boots = boots;
    s.vehicle = dynamics.state();
    s.estimate = dynamics.estimate();
    s.setpoint = dynamics.setpoint();
    s.flight_state = flight_state();
    s.priority = priority;
    s.high_level = hl_state;
    s.setpoint_age = now - setpoint_time;
    s.armed = armed;
    s.emergency_stopped = emergency_stopped;
    s.emergency_watchdog_running = estop_watchdog;
    s.halted = halted;
    s.rebooting = rebooting;
    s.dead = dead;
    s.safelink = safelink;
    s.vbat = vbat();
    s.external_position = external_position;
    s.radio_queue = radio_queue.size();
    s.firmware_queue = fw_queue.size();
    s.log_blocks_running = static_cast<std::size_t>(std::count_if(
        log_blocks.begin(), log_blocks.end(), [](const LogBlock& b) { return b.running; }));
    s.counters = counters;
    return s;
  }

  const SimulatedCrazyflieConfig config;
  mutable std::mutex mutex;
  SimRng rng;
  SimulatedDynamics dynamics;

  Nanos now{0};
  Nanos next_tick{0};
  Nanos boot_time{0};
  std::uint32_t boots = 0;
  std::vector<ScheduledCrazyflieFault> scheduled;

  // Faults.
  bool dead = false;
  double uplink_loss = 0.0;
  double downlink_loss = 0.0;
  Nanos extra_latency{0};
  double battery_sag = 0.0;
  bool rebooting = false;
  Nanos reboot_end{0};
  bool halted = false;

  // Radio chip.
  bool safelink = false;
  int curr_up = 1;
  int curr_down = 1;
  LastSent last_sent = LastSent::empty_ack;
  RadioBytes last_sent_bytes;
  RadioBytes service;
  bool service_pending = false;
  std::deque<RadioBytes> radio_queue;
  bool have_exchange = false;
  std::uint64_t last_exchange = 0;
  Nanos last_unicast{0};
  bool heard_unicast = false;

  // Firmware.
  std::deque<CrtpPacket> fw_queue;
  CommanderPriority priority = CommanderPriority::disable;
  SimSetpoint setpoint;
  std::optional<double> hover_height;  // z_distance when the last CRTP setpoint was a hover
  Nanos setpoint_time{0};
  bool level_out = false;
  double level_height = 0.0;  // m, held during the level-out
  HighLevelState hl_state = HighLevelState::disabled;
  HlPlan hl_plan;
  Eigen::Vector3d hl_pos = Eigen::Vector3d::Zero();
  double hl_yaw = 0.0;
  bool armed = true;
  bool locked = false;
  bool emergency_stopped = false;
  bool estop_watchdog = false;
  Nanos estop_watchdog_last{0};
  std::vector<double> params;
  std::vector<LogBlock> log_blocks;
  std::optional<Eigen::Vector3d> external_position;
  double motor_seconds = 0.0;

  SimCrazyflieCounters counters;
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
  return impl_->config.rssi_dbm;
}

void SimulatedCrazyflie::apply_fault(const CrazyflieFault& fault) {
  std::lock_guard lock(impl_->mutex);
  impl_->apply(fault, impl_->now);
}

void SimulatedCrazyflie::schedule_fault(Nanos at, CrazyflieFault fault) {
  std::lock_guard lock(impl_->mutex);
  impl_->schedule(at, std::move(fault));
}

SimCrazyflieSnapshot SimulatedCrazyflie::snapshot() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->snapshot();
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
