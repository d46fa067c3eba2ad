#pragma once
// Preflight: one row per drone, each check's value and verdict, before a take-off
// (`flockctl preflight`, and on every takeoff with preflight.on_takeoff). The checks, from
// what the station already knows of each drone:
//   link       health not lost, ack rate over the last second >= min_ack_rate, radio
//              retransmissions per acked packet <= max_retries, median latency <=
//              max_latency_ms (Crazyswarm2 warns at 0.9 acks and 10 ms), the acks' mean
//              RSSI >= min_rssi_dbm where the dongle measures it (a Crazyradio 2.0 from
//              5.3); elsewhere the share of acks above the power detector's -64 dBm is
//              shown, not judged (a weak but clean link flies);
//   params     its firmware_params verified (or none to write);
//   telemetry  a position estimate is coming;
//   position   the estimate within mission.start_tolerance_m of where it should start
//              (a no-go here refuses the whole take-off: two drones swapped endanger both);
//   battery    at rest (motors off), pm.vbat >= takeoff_min_v; a drone whose battery is
//              not read (no pm log variables, as the SITL firmware) is `unchecked`;
//   firmware   the CRTP protocol version (platform 13:1) >= min_protocol; no answer is
//              `unchecked` (the link check says whether the drone is heard);
//   supervisor supervisor.info (supervisor.c updateLogData): can fly, and not locked (an
//              emergency stop latches until a reboot), tumbled or crashed; a firmware
//              without the variable (before 2024) is `unchecked`;
//   mocap      with positioning.source: external only: the motion capture tracks it, sees
//              it within mission.start_tolerance_m of its start, and its estimate agrees
//              with the mocap's pose as closely (a filter that has not converged, or a
//              body named for another drone, is a no-go);
//   air        the share of its dongle's air time the config asks for (daemon/air_budget),
//              for the kind of dongle that is open: above 1 it cannot be streamed at all,
//              a no-go; above kAirHeadroom a go, said in the value; dongle not open:
//              `unchecked`.
// A no-go keeps that drone on the ground; `unchecked` does not.
//
// Pure: the station gathers the facts, this decides.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/flight_config.hpp"
#include "crtp/link_health.hpp"
#include "daemon/battery_monitor.hpp"

namespace flockd::daemon {

enum class Verdict { go, no_go, unchecked };
std::string_view to_string(Verdict v);

struct PreflightCheck {
  // link, params, telemetry, position, battery, firmware, supervisor, mocap (external
  // positioning only), air
  std::string name;
  std::string value;  // what was measured, as text ("0.97 acks, 1.2 ms", "4.15 V")
  Verdict verdict = Verdict::go;
  std::string detail;  // why, for a no-go or unchecked
};

// What the station knows of one drone when preflight runs.
struct PreflightFacts {
  std::string name;
  crtp::LinkHealth health = crtp::LinkHealth::ok;
  double ack_rate = 1.0;                      // over the link's window
  double mean_retries = 0.0;                  // retransmissions per acked packet, same window
  std::optional<double> latency_ms;           // median; nullopt: no sample yet
  std::optional<double> power_detector_rate;  // acks above -64 dBm; nullopt: none acked
  std::optional<double> rssi_dbm;             // the acks' mean; nullopt: not measured
  std::string params;                         // none, verified, refused, or a state in between
  std::string refusal;                        // why it was refused at connect
  bool has_telemetry = true;                  // telemetry.period_s > 0
  std::optional<formation::Vec3> position;    // its estimate
  formation::Vec3 start = formation::Vec3::Zero();  // where it should be
  bool battery_watched = false;                     // battery.period_s > 0
  std::optional<double> battery_v;                  // the last pm.vbat, at rest
  BatteryLevel battery_level = BatteryLevel::unknown;
  std::string battery_log_error;                 // why the battery log block failed, if it did
  double takeoff_min_v = 3.8;                    // its type's or the top-level one
  bool supervisor_watched = false;               // its supervisor.info log block is asked for
  std::optional<std::uint16_t> supervisor_info;  // bit n-1: query n (crtp/supervisor_codec)
  std::string supervisor_log_error;
  std::optional<int> protocol_version;  // the platform service's answer
  std::optional<std::string> firmware_version;
  std::string version_error;  // why it did not answer, if it did not
  int min_protocol = 7;
  bool mocap_used = false;                        // positioning.source: external
  std::optional<formation::Vec3> mocap_position;  // its fresh tracked pose
  std::string mocap_state;                        // the tracking state, when not tracked
  int radio = 0;
  std::optional<double> air_share;  // its dongle's, for the kind open; nullopt: not open
  std::string dongle_kind;          // "Crazyradio 2.0 (inline)", "Crazyradio PA"
};

struct DronePreflight {
  std::string drone;
  std::vector<PreflightCheck> checks;
  bool go() const;
  // The no-go checks, "battery: 3.61 V at rest, below 3.80 V; link: ...".
  std::string reasons() const;
  // Only the position check is a no-go.
  bool misplaced_only() const;
};

DronePreflight run_preflight(const PreflightFacts& facts, const config::PreflightConfig& limits,
                             double start_tolerance_m);

}  // namespace flockd::daemon
