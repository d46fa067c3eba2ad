#pragma once
// The simulated Crazyflie's CRTP services: the parameter and log tables of contents and
// their values, log blocks, the platform version queries, and the link port's echo and
// source. Models src/modules/src/param_logic.c (paramTOCProcess, paramReadProcess,
// paramWriteProcess, paramSetByName), src/modules/src/log.c (logTOCProcess,
// logControlProcess, logRunBlock), src/modules/src/platformservice.c
// (versionCommandProcess) and src/modules/src/crtpservice.c (crtpSrvTask: linkEcho,
// linkSource, linkSink).
//
// Simplified: a small fixed TOC (the variables a ground station reads and the parameters
// flockd's tests write, with the firmware's group.name, type, flags and defaults; v2
// protocol only, no extended types, persistence or default-value queries); parameter
// values are kept as doubles and converted to their type on the wire; a written
// stabilizer.controller or stabilizer.estimator is resolved at once as the stabilizer loop
// resolves it a tick later (updateStateEstimatorAndControllerTypes in stabilizer.c); the
// controller's is flown (sim/dynamics.hpp reads it each tick), the estimator's only stored;
// log blocks run at the firmware
// tick instead of their own timers; the echo has no echoDelay.

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "crtp/param_log_codec.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// The parameters in the TOC, in TOC order.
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
  ext_quat_std_dev,
  mellinger_kp_xy,
  mellinger_mass,
  kalman_reset,  // kalman.resetEstimation
  kalman_initial_x,
  kalman_initial_y,
  kalman_initial_z,
  kalman_initial_yaw,
  count,
};
std::string_view to_string(ParamId id);  // its name in the TOC (without the group)

// The log variables in the TOC, in TOC order.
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
std::string_view to_string(LogVar v);  // its name in the TOC (without the group)

// The parameter values, set back to their defaults at boot.
class ParamService {
 public:
  ParamService() { reset(); }
  void reset();
  double value(ParamId id) const { return values_[static_cast<std::size_t>(id)]; }
  // A packet on the param port; replies go to `out`.
  Handling on_packet(const crtp::CrtpPacket& p, TransmitQueue& out);
  // A write by "group.name", as a ground station's write through the TOC stores it; false
  // if no such writable parameter.
  bool write(std::string_view full_name, double value);

 private:
  std::uint8_t set_by_name(const crtp::ParamSetByName& s);
  // A written value, as the firmware keeps it.
  void store(ParamId id, double v);
  std::vector<double> values_;
};

// The log blocks, cleared at boot.
class LogService {
 public:
  // The value of a variable now.
  using Values = std::function<double(LogVar)>;

  void reset() { blocks_.clear(); }
  // A packet on the log port; replies go to `out`.
  Handling on_packet(const crtp::CrtpPacket& p, Nanos t, TransmitQueue& out);
  // At a firmware tick: the data of every block that is due, into `out`; the number of
  // log packets sent. `boot_time`: the timestamps count from it.
  std::uint64_t run(Nanos t, Nanos boot_time, const Values& values, TransmitQueue& out);
  std::size_t running() const;

 private:
  struct Block {
    std::uint8_t id = 0;
    std::vector<crtp::LogBlockEntry> entries;
    bool running = false;
    bool once = false;
    Nanos period{0};
    Nanos next{0};
    std::size_t value_bytes() const;
  };
  std::size_t ops() const;
  Block* find(std::uint8_t id);
  std::uint8_t add_entries(Block& b, const std::vector<crtp::LogBlockEntry>& entries);
  std::uint8_t control(const crtp::LogControlRequest& r, Nanos t);

  std::vector<Block> blocks_;
};

// What the platform port reports (13:1).
struct PlatformIdentity {
  int protocol_version = 12;
  std::string firmware_version;
  std::string device_type;
};
Handling on_platform_version(const crtp::CrtpPacket& p, const PlatformIdentity& identity,
                             TransmitQueue& out);

// The link port: echo, source (a fixed text), sink.
Handling on_link(const crtp::CrtpPacket& p, TransmitQueue& out);

}  // namespace flockd::sim
