// The station's scan (docs/operations.md "Scan"): plans the sweeps (daemon/channel_scan),
// queues them on the radio schedulers, and turns their answers into the report that
// `flockctl scan` prints and the `scan` event carries.

#include <spdlog/spdlog.h>

#include <cstdio>

#include "daemon/station.hpp"

namespace flockd::daemon {

using nlohmann::json;

namespace {

std::string firmware_text(const crtp::RadioFirmware& f) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%d.%d", f.major, f.minor);
  return buf;
}

json place_json(int radio, const ScanPlace& p) {
  return {{"uri", place_uri(radio, p)},
          {"channel", p.channel},
          {"rate", crtp::to_string(p.rate)},
          {"address", crtp::address_text(p.address)}};
}

}  // namespace

Result<json, CommandError> Station::start_scan(double t) {
  if (scan_) {
    return unexpected(CommandError{"invalid_state", "scan " + std::to_string(scan_->number) +
                                                        " is running; its result comes as the "
                                                        "`scan` event"});
  }
  bool flying = is_airborne(mission_.state());
  for (std::size_t i = 0; i < mission_.drones(); ++i) {
    const DroneRole r = mission_.role(i);
    // Absent, refused, on the ground or e-stopped: not flown; the others have been.
    flying |= r == DroneRole::member || r == DroneRole::solo || r == DroneRole::lost ||
              r == DroneRole::stopping;
  }
  if (flying) {
    // A sweep holds its dongle for up to kMaxSweep_s: setpoints would wait that long.
    return unexpected(CommandError{"invalid_state",
                                   "drones are in the air: a scan holds the "
                                   "dongles from their setpoints; land first"});
  }
  ScanRun run;
  run.number = ++scans_started_;
  run.started_t = t;
  for (const auto& dl : links_) {
    run.drones.push_back({dl.name, dl.radio, dl.link->config().target});
  }
  // How long it may take, for the client's wait: the plan as if every dongle were open and
  // could send everything, twice its sweeping (the links' turns), and the connect phase.
  std::vector<ScanDongle> any;
  for (const auto& rc : config_.radios) any.push_back({rc.id, true, true, 125, true});
  const auto estimate =
      plan_scan(config_.scan, run.drones, any, config_.health.degraded_after_s / 2);
  double sweeping = 0.0;
  for (const auto& sw : estimate.sweeps) sweeping += sweep_seconds(sw.request);
  const double connecting =
      mission_.state() == MissionState::connecting ? config_.mission.connect_timeout_s : 0.0;
  const double eta =
      2.0 * sweeping / static_cast<double>(std::max<std::size_t>(1, any.size())) + connecting;
  scan_ = std::move(run);
  spdlog::info("scan {}: asked", scan_->number);
  // Planned at a later tick (after the connect phase, see poll_scan): the reply goes out
  // first, then the result as the `scan` event.
  return json{{"scan", scan_->number},
              {"eta_s", std::round(eta * 10.0) / 10.0},
              {"message", "scan " + std::to_string(scan_->number) +
                              " started; the result comes as the `scan` event"}};
}

// Plans the sweeps over the dongles as they are now and queues them.
void Station::plan_scan_sweeps(ScanRun& run) {
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const auto& dl = links_[i];
    run.drones[i].link_up = dl.connected && dl.link->health() != crtp::LinkHealth::lost;
  }
  for (const auto& rc : config_.radios) {
    const auto it = radios_.find(rc.id);
    if (it == radios_.end()) continue;
    ScanDongle d;
    d.radio = rc.id;
    d.has_air = rc.driver != config::RadioDriver::udp;
    const auto fw = it->second->firmware();
    d.running = it->second->state() == crtp::DongleState::running && fw.has_value();
    if (fw) {
      d.max_channel = fw->max_channel;
      d.rate_250k = fw->rate_250k;
    }
    run.dongles.push_back(d);
  }
  run.plan = plan_scan(config_.scan, run.drones, run.dongles, config_.health.degraded_after_s / 2);
  std::map<int, double> per_radio;
  for (std::size_t k = 0; k < run.plan.sweeps.size(); ++k) {
    const auto& sw = run.plan.sweeps[k];
    const auto id = radios_.at(sw.radio)->request_scan(sw.request);
    run.pending[{sw.radio, id}] = k;
    per_radio[sw.radio] += sweep_seconds(sw.request);
  }
  double most = 0.0;
  for (const auto& [radio, s] : per_radio) most = std::max(most, s);
  run.planned = true;
  run.planned_t = mission_time(clock_->now());
  spdlog::info("scan {}: {} sweeps on {} dongles, at most {:.1f} s of sweeping each", run.number,
               run.plan.sweeps.size(), per_radio.size(), most);
}

void Station::poll_scan(double t) {
  if (!scan_) return;
  ScanRun& run = *scan_;
  if (!run.planned) {
    // At start-up, the connect phase first: a drone whose link is up is found by it, and its
    // place is not swept (ScanDrone::link_up); a sweep there would disturb its handshake.
    if (mission_.state() == MissionState::connecting) return;
    plan_scan_sweeps(run);
  }
  for (auto& [id, radio] : radios_) {
    for (auto& r : radio->take_scan_results()) {
      const auto it = run.pending.find({id, r.id});
      if (it == run.pending.end()) continue;
      run.pending.erase(it);
      run.outcomes.push_back({id, std::move(r)});
    }
  }
  if (!run.pending.empty()) return;

  const ScanReport report = summarize_scan(run.drones, run.plan, run.outcomes);
  std::map<int, double> held;
  for (const auto& o : run.outcomes) held[o.radio] += to_seconds(o.result.took);
  json dongles = json::array();
  for (const auto& d : run.dongles) {
    const auto& r = *radios_.at(d.radio);
    const auto st = r.stats();
    const auto driver =
        std::find_if(config_.radios.begin(), config_.radios.end(),
                     [&](const config::RadioConfig& rc) { return rc.id == d.radio; });
    dongles.push_back(
        {{"radio", d.radio},
         {"driver", config::to_string(driver->driver)},
         {"serial", st.serial},
         {"state", crtp::to_string(st.state)},
         {"kind", st.firmware ? json(std::string(crtp::to_string(st.firmware->model))) : json()},
         {"firmware", st.firmware ? json(firmware_text(*st.firmware)) : json()},
         {"inline", st.inline_mode},
         {"swept_s", std::round(held[d.radio] * 1000.0) / 1000.0}});
  }
  json drones = json::array();
  std::map<std::string, int> counts;
  for (const auto& row : report.drones) {
    ++counts[std::string(to_string(row.verdict))];
    json elsewhere = json::array();
    for (const auto& p : row.elsewhere) elsewhere.push_back(place_json(row.radio, p));
    drones.push_back({{"drone", row.drone},
                      {"radio", row.radio},
                      {"uri", place_uri(row.radio, row.configured)},
                      {"verdict", to_string(row.verdict)},
                      {"elsewhere", std::move(elsewhere)},
                      {"detail", row.detail}});
    if (row.verdict != ScanVerdict::found) spdlog::warn("{}: scan: {}", row.drone, row.detail);
  }
  json unconfigured = json::array();
  for (const auto& [radio, p] : report.unconfigured) {
    unconfigured.push_back(place_json(radio, p));
    spdlog::warn("scan: a Crazyflie that is no drone of the config answers at {}",
                 place_uri(radio, p));
  }
  for (const auto& e : report.errors) spdlog::warn("scan: {}", e);
  const double took = t - run.planned_t;  // sweeping, after the connect phase
  json summary = {{"found", counts["found"]},
                  {"elsewhere", counts["elsewhere"]},
                  {"silent", counts["silent"]},
                  {"not_scanned", counts["not_scanned"]},
                  {"unconfigured", report.unconfigured.size()},
                  {"all_found", report.all_found()}};
  last_scan_ = {{"scan", run.number},
                {"t", t},
                {"took_s", std::round(took * 1000.0) / 1000.0},
                {"sweeps", run.plan.sweeps.size()},
                {"dongles", std::move(dongles)},
                {"drones", std::move(drones)},
                {"unconfigured", std::move(unconfigured)},
                {"not_scanned", report.not_scanned},
                {"errors", report.errors},
                {"summary", summary}};
  spdlog::info(
      "scan {}: {} found, {} elsewhere, {} silent, {} not scanned; {} unconfigured; "
      "{} sweeps in {:.2f} s",
      run.number, counts["found"], counts["elsewhere"], counts["silent"], counts["not_scanned"],
      report.unconfigured.size(), run.plan.sweeps.size(), took);
  emit({{"t", t}, {"kind", "scan"}, {"scan", run.number}, {"result", last_scan_}});
  scan_.reset();
}

}  // namespace flockd::daemon
