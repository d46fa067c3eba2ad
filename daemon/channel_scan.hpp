#pragma once
// Finding the drones (flockctl scan, flockd --scan; docs/operations.md "Scan"): which
// firmware channel sweeps to ask of which dongle, and what their answers say of each
// configured drone. Pure: the station runs the sweeps on its radio schedulers.
//
// Every address worth a look (each drone's, scan.addresses, scan.address_range) is swept
// over scan.channels at every rate of scan.rates, and each drone's own place (channel,
// rate) is always covered, inside the range or not, unless its link is up (ScanDrone). A sweep is
// split where the dongles differ: channels 101..125 and 250K only on a Crazyradio PA. Each part
// goes to the least loaded dongle that can send it: the air is shared, so any dongle finds any
// drone.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "config/flight_config.hpp"
#include "crtp/crazyradio.hpp"
#include "crtp/radio_scheduler.hpp"

namespace flockd::daemon {

// One dongle as a scan can use it.
struct ScanDongle {
  int radio = 0;
  bool running = false;   // open now
  bool has_air = true;    // false: the udp:// virtual dongle (nothing to sweep)
  int max_channel = 125;  // 100 on a Crazyradio 2.0
  bool rate_250k = true;  // false on a Crazyradio 2.0
};

// Where a configured drone should answer.
struct ScanDrone {
  std::string name;
  int radio = 0;
  crtp::RadioTarget target;
  // Its link answers now. Then it is found by its link, and its channel and the two next to
  // it are not swept at its address and rate: a probe it hears would take its safelink bits
  // and the downlink packet waiting in its ack (radio_chip.cpp, the nRF51's esb.c), and a
  // 2M signal is 2 MHz wide.
  bool link_up = false;
};

struct ScanSweep {
  int radio = 0;
  crtp::ChannelScanRequest request;
};

struct ScanPlan {
  std::vector<ScanSweep> sweeps;
  // What no dongle could look at, and why ("250K: no running Crazyradio PA").
  std::vector<std::string> not_scanned;
};

// Sweeps are cut to hold a dongle at most `max_sweep_s` (by sweep_seconds), and never more
// than kMaxSweep_s: the broadcasts queued between them must go out (the e-stop watchdog's,
// every 0.25 s against the firmware's 1 s timeout, would lapse on a long 250K sweep at a
// high ARC), and the links must be served before they count as DEGRADED (the station
// passes half of health.degraded_after_s).
inline constexpr double kMaxSweep_s = 0.25;

ScanPlan plan_scan(const config::ScanConfig& config, std::span<const ScanDrone> drones,
                   std::span<const ScanDongle> dongles, double max_sweep_s = kMaxSweep_s);

// The dongle time a sweep costs at most: every channel's tries at about 1 ms (3 ms at 250K),
// what the driver's timeout allows; the estimate the station replies with.
double sweep_seconds(const crtp::ChannelScanRequest& r);

// Where something answered.
struct ScanPlace {
  int channel = 0;
  crtp::DataRate rate = crtp::DataRate::rate_2m;
  std::uint64_t address = 0;
  auto operator<=>(const ScanPlace&) const = default;
};
// radio://<radio>/<channel>/<rate>/<address>, as a drone's uri would be written.
std::string place_uri(int radio, const ScanPlace& p);

enum class ScanVerdict {
  found,        // it answers where its URI says
  elsewhere,    // not there, but its address answers on another channel or rate
  silent,       // not there, and its address answers nowhere scanned
  not_scanned,  // its place could not be swept (no dongle for it, or a sweep failed)
};
std::string_view to_string(ScanVerdict v);

struct DroneScanRow {
  std::string drone;
  int radio = 0;
  ScanPlace configured;
  ScanVerdict verdict = ScanVerdict::silent;
  // Where its address answered that is no configured drone's place.
  std::vector<ScanPlace> elsewhere;
  std::string detail;  // one line for the operator
};

struct ScanSweepOutcome {
  int radio = 0;
  crtp::ChannelScanResult result;
};

struct ScanReport {
  std::vector<DroneScanRow> drones;  // in config order
  // Answers from addresses no configured drone has, with the dongle that heard each.
  std::vector<std::pair<int, ScanPlace>> unconfigured;
  std::vector<std::string> not_scanned;
  std::vector<std::string> errors;  // sweeps that failed
  bool all_found() const;
};

ScanReport summarize_scan(std::span<const ScanDrone> drones, const ScanPlan& plan,
                          std::span<const ScanSweepOutcome> outcomes);

}  // namespace flockd::daemon
