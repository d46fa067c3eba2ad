#include "daemon/preflight.hpp"

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <cmath>

#include "crtp/supervisor_codec.hpp"
#include "daemon/air_budget.hpp"

namespace flockd::daemon {

std::string_view to_string(Verdict v) {
  switch (v) {
    case Verdict::go:
      return "go";
    case Verdict::no_go:
      return "no_go";
    case Verdict::unchecked:
      return "unchecked";
  }
  return "?";
}

bool DronePreflight::go() const {
  return std::none_of(checks.begin(), checks.end(),
                      [](const PreflightCheck& c) { return c.verdict == Verdict::no_go; });
}

std::string DronePreflight::reasons() const {
  std::string out;
  for (const auto& c : checks) {
    if (c.verdict != Verdict::no_go) continue;
    out += (out.empty() ? "" : "; ") + c.name + ": " + c.detail;
  }
  return out;
}

bool DronePreflight::misplaced_only() const {
  bool position = false;
  for (const auto& c : checks) {
    if (c.verdict != Verdict::no_go) continue;
    if (c.name != "position") return false;
    position = true;
  }
  return position;
}

namespace {

PreflightCheck unchecked(std::string name, std::string value, std::string why) {
  return {std::move(name), std::move(value), Verdict::unchecked, std::move(why)};
}

PreflightCheck link_check(const PreflightFacts& f, const config::PreflightConfig& l) {
  PreflightCheck c{"link", "", Verdict::go, ""};
  c.value = fmt::format("{}, {:.2f} acks, {:.2f} retries", crtp::to_string(f.health), f.ack_rate,
                        f.mean_retries);
  if (f.latency_ms) c.value += fmt::format(", {:.1f} ms", *f.latency_ms);
  if (f.rssi_dbm) {
    c.value += fmt::format(", {:.0f} dBm", *f.rssi_dbm);
  } else if (f.power_detector_rate) {
    c.value += fmt::format(", {:.2f} above -64 dBm", *f.power_detector_rate);
  }
  if (f.health == crtp::LinkHealth::lost) {
    c.verdict = Verdict::no_go;
    c.detail = "the link is lost";
  } else if (!(f.ack_rate >= l.min_ack_rate)) {
    c.verdict = Verdict::no_go;
    c.detail =
        fmt::format("{:.2f} of its packets acked, fewer than {:.2f}", f.ack_rate, l.min_ack_rate);
  } else if (!(f.mean_retries <= l.max_retries)) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format("{:.2f} retransmissions per acked packet, more than {:.2f}",
                           f.mean_retries, l.max_retries);
  } else if (f.latency_ms && *f.latency_ms > l.max_latency_ms) {
    c.verdict = Verdict::no_go;
    c.detail =
        fmt::format("median latency {:.1f} ms, above {:.1f} ms", *f.latency_ms, l.max_latency_ms);
  } else if (f.rssi_dbm && *f.rssi_dbm < l.min_rssi_dbm) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format("its acks arrive at {:.0f} dBm, weaker than {:.0f} dBm", *f.rssi_dbm,
                           l.min_rssi_dbm);
  }
  return c;
}

PreflightCheck params_check(const PreflightFacts& f) {
  PreflightCheck c{"params", f.params, Verdict::go, ""};
  if (f.params == "none" || f.params == "verified") return c;
  c.verdict = Verdict::no_go;
  c.detail = f.params == "refused" ? f.refusal : "not verified yet (" + f.params + ")";
  return c;
}

PreflightCheck telemetry_check(const PreflightFacts& f) {
  if (!f.has_telemetry) return unchecked("telemetry", "off", "telemetry.period_s is 0");
  PreflightCheck c{"telemetry", f.position ? "running" : "no position", Verdict::go, ""};
  if (!f.position) {
    c.verdict = Verdict::no_go;
    c.detail = "no position estimate from the drone";
  }
  return c;
}

PreflightCheck position_check(const PreflightFacts& f, double tolerance) {
  if (!f.position) return unchecked("position", "unknown", "no position estimate");
  PreflightCheck c{"position", "", Verdict::go, ""};
  const double off = (*f.position - f.start).norm();
  c.value = fmt::format("{:.2f} m from its start", off);
  if (!(off <= tolerance)) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format("{:.2f} m from ({:.2f}, {:.2f}, {:.2f}), more than {:.2f} m", off,
                           f.start.x(), f.start.y(), f.start.z(), tolerance);
  }
  return c;
}

PreflightCheck battery_check(const PreflightFacts& f) {
  if (!f.battery_watched) return unchecked("battery", "off", "battery.period_s is 0");
  if (!f.battery_v || f.battery_level == BatteryLevel::unmeasured) {
    return unchecked("battery", f.battery_v ? fmt::format("{:.2f} V", *f.battery_v) : "no reading",
                     !f.battery_log_error.empty() ? f.battery_log_error
                     : f.battery_v                ? "not a battery it flies on"
                                                  : "no reading yet");
  }
  PreflightCheck c{"battery", "", Verdict::go, ""};
  c.value = fmt::format("{:.2f} V at rest", *f.battery_v);
  if (*f.battery_v < f.takeoff_min_v) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format("{:.2f} V at rest, below {:.2f} V", *f.battery_v, f.takeoff_min_v);
  } else if (f.battery_level == BatteryLevel::critical) {
    c.verdict = Verdict::no_go;
    c.detail = "its battery went critical in an earlier flight";
  }
  return c;
}

PreflightCheck firmware_check(const PreflightFacts& f) {
  if (!f.protocol_version) {
    return unchecked(
        "firmware", "no answer",
        f.version_error.empty() ? "no answer to the version request yet" : f.version_error);
  }
  PreflightCheck c{"firmware", fmt::format("protocol {}", *f.protocol_version), Verdict::go, ""};
  if (f.firmware_version) c.value += ", " + *f.firmware_version;
  if (*f.protocol_version < f.min_protocol) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format(
        "CRTP protocol {}, older than {} (preflight.min_protocol): update its "
        "firmware",
        *f.protocol_version, f.min_protocol);
  }
  return c;
}

PreflightCheck supervisor_check(const PreflightFacts& f) {
  using crtp::SupervisorInfo;
  if (!f.supervisor_watched) return unchecked("supervisor", "off", "no telemetry");
  if (!f.supervisor_info) {
    return unchecked("supervisor", "no reading",
                     f.supervisor_log_error.empty() ? "no reading yet" : f.supervisor_log_error);
  }
  PreflightCheck c{"supervisor", "", Verdict::go, ""};
  const std::uint16_t b = *f.supervisor_info;
  const auto has = [b](SupervisorInfo i) { return crtp::supervisor_state_bit(b, i); };
  std::vector<std::string> bad;
  if (has(SupervisorInfo::is_locked)) bad.push_back("locked (an emergency stop: reboot it)");
  if (has(SupervisorInfo::is_tumbled)) bad.push_back("tumbled");
  if (has(SupervisorInfo::is_crashed)) bad.push_back("crashed");
  if (!has(SupervisorInfo::can_fly) && bad.empty()) {
    bad.push_back(has(SupervisorInfo::is_armed) ? "cannot fly" : "cannot fly: not armed");
  }
  c.value = bad.empty() ? "can fly" : bad.front();
  if (!bad.empty()) {
    c.verdict = Verdict::no_go;
    for (const auto& x : bad) c.detail += (c.detail.empty() ? "" : ", ") + x;
    c.detail = "the supervisor says " + c.detail;
  }
  return c;
}

PreflightCheck mocap_check(const PreflightFacts& f, double tolerance) {
  if (!f.mocap_position) {
    PreflightCheck c{"mocap", f.mocap_state.empty() ? "not tracked" : f.mocap_state, Verdict::no_go,
                     ""};
    c.detail = "the motion capture does not track it (" + c.value + ")";
    return c;
  }
  const double from_start = (*f.mocap_position - f.start).norm();
  PreflightCheck c{"mocap", fmt::format("{:.2f} m from its start", from_start), Verdict::go, ""};
  std::vector<std::string> bad;
  if (from_start > tolerance) {
    bad.push_back(fmt::format("the mocap sees it {:.2f} m from its start, more than {:.2f}",
                              from_start, tolerance));
  }
  if (f.position) {
    const double off = (*f.position - *f.mocap_position).norm();
    c.value += fmt::format(", estimate {:.2f} m off", off);
    if (off > tolerance) {
      bad.push_back(fmt::format(
          "its estimate is {:.2f} m from the mocap's pose: its filter has not converged, or "
          "its body is another drone's",
          off));
    }
  }
  if (!bad.empty()) {
    c.verdict = Verdict::no_go;
    for (const auto& b : bad) c.detail += (c.detail.empty() ? "" : "; ") + b;
  }
  return c;
}

PreflightCheck air_check(const PreflightFacts& f) {
  if (!f.air_share) return unchecked("air", "unknown", "its dongle is not open");
  PreflightCheck c{
      "air",
      fmt::format("radio {}: {:.2f} s a second on a {}", f.radio, *f.air_share, f.dongle_kind),
      Verdict::go, ""};
  if (*f.air_share > 1.0) {
    c.verdict = Verdict::no_go;
    c.detail = fmt::format(
        "radio {} is asked for {:.2f} s of air a second: it cannot stream this (flockd "
        "--check-config says what fits)",
        f.radio, *f.air_share);
  } else if (*f.air_share > kAirHeadroom) {
    c.value += ", no room for retransmissions";
  }
  return c;
}

}  // namespace

DronePreflight run_preflight(const PreflightFacts& f, const config::PreflightConfig& limits,
                             double start_tolerance_m) {
  DronePreflight d;
  d.drone = f.name;
  d.checks.push_back(link_check(f, limits));
  d.checks.push_back(params_check(f));
  d.checks.push_back(telemetry_check(f));
  d.checks.push_back(position_check(f, start_tolerance_m));
  d.checks.push_back(battery_check(f));
  d.checks.push_back(firmware_check(f));
  d.checks.push_back(supervisor_check(f));
  if (f.mocap_used) d.checks.push_back(mocap_check(f, start_tolerance_m));
  d.checks.push_back(air_check(f));
  return d;
}

}  // namespace flockd::daemon
