#include "daemon/station.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "config/config_loader.hpp"
#include "crtp/libusb_backend.hpp"
#include "crtp/param_session.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "crtp/telemetry.hpp"
#include "crtp/udp_radio.hpp"
#include "crtp/uri.hpp"
#include "daemon/reference_setpoint.hpp"
#include "daemon/simulated_swarm.hpp"

namespace flockd::daemon {

using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// Metrics start this long after the flight phase begins, as the paper prunes transients.
constexpr double kSettle_s = 1.0;
constexpr std::size_t kMaxReportEvents = 10000;
// Both forms of the emergency stop: protocol >= 12 (supervisor) and older (localization).
constexpr int kModernProtocol = 12;
constexpr int kLegacyProtocol = 11;
constexpr double kEstopWatchdogPeriod_s = 0.25;
// Onboard mode: a restart after a reshape is not worth an upload for less flight than this.
constexpr double kMinReentry_s = 3.0;
// supervisor.info, for preflight: a state that changes on the ground only by events.
constexpr Nanos kSupervisorLogPeriod = std::chrono::milliseconds(500);
// Late ticks are logged at most this often (with their count and the worst).
constexpr double kLateReportInterval_s = 10.0;

// A log block beside telemetry's (block 1): it must not reset the others, and three periods
// without a sample mean the block was lost (a reboot, telemetry's reset).
crtp::TelemetryConfig side_block(std::vector<std::string> variables, Nanos period,
                                 std::uint8_t block_id) {
  crtp::TelemetryConfig c;
  c.variables = std::move(variables);
  c.period = period;
  c.block_id = block_id;
  c.reset_all_blocks = false;
  c.sample_timeout = std::max(c.sample_timeout, 3 * period);
  return c;
}

double ms(Nanos n) {
  return std::chrono::duration<double, std::milli>(n).count();
}
double round4(double x) {
  return std::round(x * 1e4) / 1e4;
}
json rvec(const formation::Vec3& v) {
  return json::array({round4(v.x()), round4(v.y()), round4(v.z())});
}

json stat_json(const formation::RunningStat& s) {
  if (s.count() == 0) return nullptr;
  return {{"mean", s.mean()}, {"std", s.stddev()}, {"n", s.count()}};
}

CommandError bad_request(std::string m) {
  return {"bad_request", std::move(m)};
}

}  // namespace

Station::Station(const config::FlightConfig& config, StationOptions options)
    : config_(config),
      options_(std::move(options)),
      mission_(config),
      steady_(config.drones.size(), {}),
      airborne_(config.drones.size(), {}) {
  if (options_.simulated_clock) {
    clock_ = std::make_unique<SimulatedClock>();
  } else {
    clock_ = std::make_unique<SteadyClock>();
  }
  outputs_.resize(config.drones.size());
  samples_.resize(config.drones.size());
  airborne_samples_.resize(config.drones.size());
}

Station::~Station() {
  shutdown();
}

Clock& Station::clock() {
  return *clock_;
}

Result<std::unique_ptr<Station>> Station::create(const config::FlightConfig& config,
                                                 StationOptions options) {
  std::unique_ptr<Station> s(new Station(config, std::move(options)));
  auto built = s->build();
  if (!built) return unexpected(built.error());
  return s;
}

Result<void> Station::build() {
  if (!options_.capture_path.empty()) {
    auto opened = crtp::CaptureWriter::open(options_.capture_path, clock_->now());
    if (!opened) return unexpected("capture: " + opened.error());
    capture_ = std::move(*opened);
  }
  const std::string recording =
      options_.recording_path.empty() ? config_.recording.path : options_.recording_path;
  if (!recording.empty()) {
    auto r = Recorder::open(recording, std::min(config_.recording.flush_interval_s, 1.0));
    if (!r) return unexpected("recording: " + r.error());
    recorder_ = std::move(*r);
  }
  // Every drone's link, parsed once (the config has checked them).
  std::vector<crtp::RadioUri> uris;
  for (const auto& d : config_.drones) {
    auto uri = crtp::parse_uri(d.uri);
    if (!uri) return unexpected(d.name + ": " + uri.error());
    uris.push_back(std::move(*uri));
  }
  for (const auto& rc : config_.radios) {
    crtp::UsbBackend* backend = nullptr;
    crtp::RadioSchedulerConfig sc;
    sc.radio_index = rc.id;
    Clock* radio_clock = clock_.get();
    if (rc.driver == config::RadioDriver::mock) {
      if (!sim_) sim_ = make_mock_swarm(config_, *clock_);
      sc.serial = rc.serial.empty() ? "MOCK" + std::to_string(rc.id) : rc.serial;
      if (options_.simulated_clock) {
        // Its own lane: simulated dongles work side by side, as real ones do.
        lanes_.push_back(std::make_unique<LaneClock>(static_cast<SimulatedClock&>(*clock_)));
        radio_clock = lanes_.back().get();
      }
      backend = &sim_->add_radio(rc.id, sc.serial, *radio_clock);
    } else if (rc.driver == config::RadioDriver::udp) {
      std::vector<crtp::UdpEndpoint> endpoints;
      for (const auto& u : uris) {
        if (u.udp) endpoints.push_back(*u.udp);
      }
      auto created = crtp::UdpRadioBackend::create(std::move(endpoints));
      if (!created) return unexpected("radio " + std::to_string(rc.id) + ": " + created.error());
      udp_ = std::move(*created);
      sc.serial = rc.serial;
      backend = udp_.get();
    } else {
      if (!usb_) {
        auto created = crtp::LibusbBackend::create();
        if (!created) {
          return unexpected("libusb: " + std::string(crtp::to_string(created.error())));
        }
        usb_ = std::move(*created);
      }
      sc.serial = rc.serial;
      backend = usb_.get();
    }
    radios_[rc.id] =
        std::make_unique<crtp::RadioScheduler>(*backend, *radio_clock, sc, capture_.get());
    radio_list_.push_back(radios_[rc.id].get());
  }
  for (const AirDemand& d : air_demand(config_)) air_[d.radio].demand = d;
  onboard_mode_ = config_.stream.mode == config::StreamMode::onboard;
  if (config_.stream.mode == config::StreamMode::auto_select) {
    for (const auto& [id, a] : air_) {
      if (a.demand.share(DongleKind::crazyradio2_inline) > kAirHeadroom) onboard_mode_ = true;
    }
    spdlog::info("stream.mode auto: {}", onboard_mode_ ? "onboard (streaming does not fit the air)"
                                                       : "streaming (it fits the air)");
  }
  onboard_ = std::make_unique<OnboardFlight>(config_.stream, config_.drones.size());
  toc_cache_ = std::make_unique<crtp::TocCache>();
  param_toc_cache_ = std::make_unique<crtp::TocCache>();
  std::vector<int> drone_radios;
  for (std::size_t i = 0; i < config_.drones.size(); ++i) {
    const auto& d = config_.drones[i];
    const crtp::RadioUri& uri = uris[i];
    int radio = -1;
    if (const int* index = std::get_if<int>(&uri.dongle)) {
      radio = *index;
    } else {
      const auto& serial = std::get<std::string>(uri.dongle);
      for (const auto& rc : config_.radios) {
        if (rc.serial == serial) radio = rc.id;
      }
    }
    if (radios_.count(radio) == 0) return unexpected(d.name + ": no radio for " + d.uri);
    drone_radios.push_back(radio);
    if (sim_ && sim_->has_radio(radio)) sim_->add_drone(i, uri);
  }
  // The simulated drones are powered on before the links exist: a link's health counts
  // from its creation.
  // Long enough for an instance's every start (sim/sitl_firmware.hpp: 5 of about 3.5 s).
  if (sim_) sim_->wait_booted(std::chrono::seconds(20));
  for (std::size_t i = 0; i < config_.drones.size(); ++i) {
    const auto& d = config_.drones[i];
    const crtp::RadioUri& uri = uris[i];
    const int radio = drone_radios[i];
    DroneLink dl;
    dl.name = d.name;
    dl.radio = radio;
    dl.simulated = sim_ && sim_->has_radio(radio);
    auto lc = crtp::link_config_from_uri(uri, d.name);
    lc.health.degraded = from_seconds(config_.health.degraded_after_s);
    lc.health.lost = from_seconds(config_.health.lost_after_s);
    auto link = radios_[radio]->add_link(lc);
    if (!link) return unexpected(d.name + ": " + link.error());
    dl.link = *link;
    if (config_.telemetry.period_s > 0.0) {
      crtp::TelemetryConfig tc;
      tc.period = from_seconds(config_.telemetry.period_s);
      dl.telemetry = std::make_unique<crtp::TelemetrySession>(dl.link, tc, *toc_cache_);
    }
    if (config_.battery.period_s > 0.0) {
      dl.power = std::make_unique<crtp::TelemetrySession>(
          dl.link, side_block({"pm.vbat", "pm.state"}, from_seconds(config_.battery.period_s), 2),
          *toc_cache_);
      dl.battery.emplace(config::battery_levels(config_, i), config_.battery.hold_s);
    }
    if (dl.telemetry) {
      dl.supervisor = std::make_unique<crtp::TelemetrySession>(
          dl.link, side_block({"supervisor.info"}, kSupervisorLogPeriod, 3), *toc_cache_);
    }
    dl.wanted_params = config::effective_firmware_params(config_, i);
    if (!dl.wanted_params.empty()) {
      crtp::ParamSessionConfig pc;
      for (const auto& p : dl.wanted_params) pc.settings.push_back({p.name, p.value});
      dl.params = std::make_unique<crtp::ParamSession>(dl.link, pc, *param_toc_cache_);
    }
    links_.push_back(std::move(dl));
  }
  if (config_.positioning.source == config::PositioningSource::external &&
      config_.positioning.mocap) {
    std::vector<PoseTarget> targets;
    for (std::size_t i = 0; i < config_.drones.size(); ++i) {
      const auto& d = config_.drones[i];
      targets.push_back({d.name, d.mocap_name.empty() ? d.name : d.mocap_name, drone_radios[i],
                         crtp::packed_id(uris[i].address), links_[i].link.get()});
    }
    const auto& mc = *config_.positioning.mocap;
    if (mc.tracking == config::MocapTracking::single_marker) {
      std::vector<std::string> bodies;
      std::vector<Eigen::Vector3d> pads;
      for (const auto& t : targets) bodies.push_back(t.body);
      for (const auto& d : config_.drones) pads.push_back(d.initial_position);
      MarkerTrackerConfig tc;
      tc.max_speed_m_s = mc.max_speed_m_s;
      tracker_ = std::make_unique<MarkerTracker>(std::move(bodies), std::move(pads), tc);
    }
    poses_ = std::make_unique<PoseForwarder>(std::move(targets), mc);
    tracking_.assign(config_.drones.size(), mocap::TrackingState::never);
    for (const auto& [id, r] : radios_) radio_by_id_[id] = r.get();
  }
  return {};
}

void Station::open_reshape_record(double t, const std::string& drone, std::string_view why) {
  close_settles(drone + std::string(why), false);  // a loss during a reshape: the next one
  ReshapeRecord rec;
  rec.drone = drone;
  rec.detected_t = t;
  const auto f = fault_t_.find(drone);
  rec.fault_t = f == fault_t_.end() ? -1.0 : f->second;
  reshapes_.push_back(rec);
}

json Station::mocap_json() const {
  json j = poses_->json(clock_->now());
  j["tracking"] = std::string(to_string(config_.positioning.mocap->tracking));
  if (tracker_) {
    const auto& t = tracker_->stats();
    j["markers"] = {
        {"frames", t.frames}, {"assigned", t.assigned}, {"missed", t.missed}, {"stray", t.stray}};
  }
  if (pose_source_) {
    const auto& s = pose_source_->stats();
    json kinds = json::object();
    for (std::size_t k = 0; k < s.malformed_by_kind.size(); ++k) {
      if (s.malformed_by_kind[k] > 0) {
        kinds[std::string(mocap::to_string(static_cast<mocap::PlainError>(k)))] =
            s.malformed_by_kind[k];
      }
    }
    j["source"] = {{"protocol", std::string(pose_source_->protocol())},
                   {"endpoint", pose_source_->endpoint()},
                   {"datagrams", s.datagrams},
                   {"malformed", s.malformed},
                   {"malformed_by_kind", kinds},
                   {"receive_errors", s.receive_errors},
                   {"last_error", s.last_error}};
  }
  return j;
}

void Station::on_pose_frame(const mocap::PoseFrame& frame, Nanos received) {
  if (!poses_) return;
  if (!tracker_) return poses_->on_frame(frame, received, radio_by_id_);
  named_ = frame;
  tracker_->name(named_, received - std::chrono::microseconds(frame.latency_us));
  poses_->on_frame(named_, received, radio_by_id_);
}

void Station::set_mock_mocap_target(std::uint16_t port) {
  if (sim_ && poses_) sim_->set_mocap_target(port);
}

std::optional<std::uint16_t> Station::start_mock_server(sim::MockMocapWire wire) {
  if (!sim_ || !poses_) return std::nullopt;
  return sim_->start_mock_server(wire);
}

std::optional<Nanos> Station::next_sim_event() const {
  if (!sim_ || !options_.simulated_clock) return std::nullopt;
  return sim_->next_mocap_event();
}

// Tracking health: a drone without a valid pose for lost_after cannot trust its estimate;
// in the air it is treated like a drone whose link was lost, while its link still lets it
// be told to land.
void Station::check_tracking(double t, Nanos now) {
  if (!poses_) return;
  if (pose_source_ && t - malformed_reported_t_ >= kMalformedReport_s) {
    // Dropped input, aggregated: one line per interval however much arrives.
    const auto& s = pose_source_->stats();
    if (s.malformed > malformed_reported_) {
      spdlog::warn("mocap: {} malformed datagrams dropped in the last {:.0f} s (last: {})",
                   s.malformed - malformed_reported_, kMalformedReport_s, s.last_error);
      malformed_reported_ = s.malformed;
    }
    malformed_reported_t_ = t;
  }
  for (std::size_t i = 0; i < tracking_.size(); ++i) {
    const mocap::TrackingState s = poses_->state(i, now);
    const mocap::TrackingState before = tracking_[i];
    if (s == before) continue;
    tracking_[i] = s;
    if (s == mocap::TrackingState::stale) continue;  // not an event: it may come back at once
    if (s == mocap::TrackingState::lost) {
      spdlog::warn("{}: mocap tracking lost (no valid pose for {:.0f} ms)", links_[i].name,
                   config_.positioning.mocap->lost_after_ms);
    } else if (s == mocap::TrackingState::tracked && before == mocap::TrackingState::lost) {
      spdlog::info("{}: mocap tracking back", links_[i].name);
    } else if (before == mocap::TrackingState::never || before == mocap::TrackingState::stale) {
      continue;  // first poses, or a short gap: nothing to say
    }
    emit({{"t", t}, {"kind", "tracking"}, {"drone", links_[i].name}, {"to", to_string(s)}});
    if (s != mocap::TrackingState::lost) continue;
    if (is_airborne(mission_.state()) && mission_.role(i) == DroneRole::member) {
      // The formation reshapes around it as around a lost link: its settle times count.
      open_reshape_record(t, links_[i].name, " untracked");
    }
    mission_.on_tracking_lost(t, i);
  }
}

void Station::start() {
  if (started_) return;
  started_ = true;
  epoch_ = clock_->now();
  mission_.begin_connecting(0.0);
  connect_deadline_ = config_.mission.connect_timeout_s;
  if (!options_.simulated_clock) {
    for (auto* r : radio_list_) r->start();
    planner_ = std::make_unique<ReshapeWorker>();
    mission_.set_plans_off_tick(true);
  }
  for (auto& dl : links_) {
    if (dl.params) dl.params->start(clock_->now());
    if (dl.telemetry) dl.telemetry->start(clock_->now());
    dl.side_blocks_pending = true;
    ask_versions(dl);
  }
  handle_mission_events();
}

void Station::advance_to(Nanos t) {
  if (!options_.simulated_clock) return;
  crtp::run_until(radio_list_, t);
  if (sim_) sim_->step_mocap();
}

void Station::shutdown() {
  if (!started_) return;
  started_ = false;
  if (late_unreported_ > 0) report_late_ticks();
  final_stop_ = put_motors_off();
  for (auto& dl : links_) dl.link->clear_setpoint();
  for (auto* r : radio_list_) r->stop();
  if (recorder_) recorder_->flush();
  if (capture_) capture_->flush();
}

FinalStop Station::put_motors_off() {
  // A drone that last heard a setpoint flies on it: 0.5 s on its setpoint, then levelled
  // and drifting until its watchdog stops the motors at 2 s (supervisor.c). So no exit
  // leaves that to the watchdog: each drone that answered gets the stop setpoint (or the
  // e-stop after an emergency) as a command, sent again until its radio acks it.
  FinalStop fs;
  const bool emergency = mission_.state() == MissionState::emergency;
  fs.kind = emergency ? "estop" : "stop";
  if (emergency) {
    crtp::BroadcastOptions bo;
    bo.repeats = 5;
    for (auto* radio : radio_list_) {
      radio->emergency_broadcast(crtp::encode_emergency_stop(kModernProtocol), bo);
      radio->emergency_broadcast(crtp::encode_emergency_stop(kLegacyProtocol), bo);
    }
  }
  crtp::RequestOptions ro;
  ro.timeout = std::chrono::milliseconds(100);
  ro.attempts = 3;
  std::vector<std::pair<std::size_t, crtp::RequestId>> waiting;
  for (std::size_t i = 0; i < links_.size(); ++i) {
    auto& dl = links_[i];
    if (!dl.connected) continue;
    dl.link->clear_setpoint();
    dl.link->take_results();  // what telemetry asked for is of no use now
    if (emergency || mission_.role(i) == DroneRole::estopped) {
      dl.link->command(crtp::encode_emergency_stop(kModernProtocol), ro);
      waiting.emplace_back(i, dl.link->command(crtp::encode_emergency_stop(kLegacyProtocol), ro));
    } else {
      if (is_airborne(mission_.state()) && mission_.role(i) != DroneRole::ground &&
          mission_.role(i) != DroneRole::absent) {
        spdlog::warn("{}: motors off in the air: flockd exits while it flies", dl.name);
      }
      waiting.emplace_back(i, dl.link->command(crtp::encode_stop_setpoint(), ro));
    }
  }
  const Nanos start = clock_->now();
  const Nanos bound = from_seconds(kFinalStopWait_s);
  const Nanos step = std::chrono::milliseconds(2);
  while (!waiting.empty() && clock_->now() - start < bound) {
    if (options_.simulated_clock) {
      advance_to(clock_->now() + step);
    } else {
      std::this_thread::sleep_for(step);
    }
    std::erase_if(waiting, [&](const auto& w) {
      for (const auto& r : links_[w.first].link->take_results()) {
        if (r.id != w.second) continue;
        (r.outcome ? fs.acked : fs.not_acked).push_back(links_[w.first].name);
        return true;
      }
      return false;
    });
  }
  for (const auto& w : waiting) fs.not_acked.push_back(links_[w.first].name);
  fs.waited_s = to_seconds(clock_->now() - start);
  if (!fs.not_acked.empty()) {
    std::string names;
    for (const auto& n : fs.not_acked) names += (names.empty() ? "" : ", ") + n;
    spdlog::warn("flockd: no ack for the final {} from {} within {:.1f} s", fs.kind, names,
                 kFinalStopWait_s);
  } else {
    spdlog::info("flockd: final {} acked by {} drone{} in {:.3f} s", fs.kind, fs.acked.size(),
                 fs.acked.size() == 1 ? "" : "s", fs.waited_s);
  }
  return fs;
}

void Station::emit(json e) {
  if (events_.size() < kMaxReportEvents) {
    events_.push_back(e);
  } else {
    ++events_dropped_;
  }
  if (sink_) sink_(e);
}

double Station::position_uncertainty(std::size_t i, double t) const {
  const auto& dl = links_[i];
  if (dl.simulated || !dl.telemetry) return 0.0;
  const auto s = dl.telemetry->latest();
  if (!s || mission_.link(i) != crtp::LinkHealth::lost) return 0.0;
  // Not heard since: it may have moved on at the speed it was last seen at.
  const double since = std::max(0.0, t - mission_time(s->received));
  const double speed = s->velocity.allFinite() ? s->velocity.norm() : 0.0;
  return since * speed;
}

std::optional<formation::Vec3> Station::simulated_position(std::size_t i) const {
  if (!sim_ || i >= links_.size() || !links_[i].simulated) return std::nullopt;
  return sim_->truth(i).position;
}

std::optional<double> Station::simulated_yaw(std::size_t i) const {
  if (!sim_ || i >= links_.size() || !links_[i].simulated) return std::nullopt;
  const formation::Vec3 x = sim_->truth(i).attitude * formation::Vec3::UnitX();
  return std::atan2(x.y(), x.x());
}

std::optional<formation::Vec3> Station::known_position(std::size_t i) const {
  const auto& dl = links_[i];
  if (dl.telemetry) {
    if (auto s = dl.telemetry->latest()) return s->position;
  }
  return std::nullopt;
}

void Station::poll_radios(double t) {
  for (auto& [id, radio] : radios_) {
    if (auto a = air_.find(id); a != air_.end() && t - a->second.sampled_t >= 1.0) {
      RadioAir& air = a->second;
      const auto st = radio->stats();
      if (air.sampled_t >= 0.0) {
        air.used = to_seconds(st.busy - air.sampled_busy) / (t - air.sampled_t);
      }
      air.sampled_t = t;
      air.sampled_busy = st.busy;
      if (!air.warned && st.state == crtp::DongleState::running && st.firmware) {
        air.warned = true;
        const DongleKind kind = dongle_kind(st.inline_mode);
        if (auto w = describe_air_shortage(config_, air.demand, kind)) {
          spdlog::warn("radio[{}]: {}", id, *w);
        }
      }
    }
    for (auto& e : radio->take_dongle_events()) {
      if (e.to == crtp::DongleState::recovering) {
        spdlog::warn("radio[{}]: {} -> {}: {}", id, crtp::to_string(e.from), crtp::to_string(e.to),
                     e.reason);
      } else {
        spdlog::info("radio[{}]: {} -> {}: {}", id, crtp::to_string(e.from), crtp::to_string(e.to),
                     e.reason);
      }
      emit({{"t", t},
            {"kind", "radio"},
            {"radio", id},
            {"serial", e.serial},
            {"from", crtp::to_string(e.from)},
            {"to", crtp::to_string(e.to)},
            {"reason", e.reason}});
    }
    for (auto& e : radio->take_link_events()) {
      // Link ids are per dongle: the drone is the one on this radio with this id.
      const auto it = std::find_if(links_.begin(), links_.end(), [&](const DroneLink& d) {
        return d.radio == e.radio && d.link->id() == e.link;
      });
      if (it == links_.end()) {
        spdlog::error("radio[{}]: link event for unknown link {} ({})", id, e.link, e.link_name);
        continue;
      }
      const auto i = static_cast<std::size_t>(it - links_.begin());
      if (e.to == crtp::LinkHealth::lost) {
        spdlog::warn("{}: link {} -> {}: {}", it->name, crtp::to_string(e.from),
                     crtp::to_string(e.to), e.reason);
      } else {
        spdlog::info("{}: link {} -> {}: {}", it->name, crtp::to_string(e.from),
                     crtp::to_string(e.to), e.reason);
      }
      emit({{"t", t},
            {"kind", "link"},
            {"drone", it->name},
            {"radio", it->radio},
            {"from", link_health_name(e.from)},
            {"to", link_health_name(e.to)},
            {"reason", e.reason}});
      if (e.to == crtp::LinkHealth::lost && is_airborne(mission_.state()) &&
          mission_.role(i) == DroneRole::member) {
        open_reshape_record(t, it->name, " lost");
        lost_seen_ = true;
      }
      if (e.from == crtp::LinkHealth::lost && it->telemetry) {
        it->telemetry->start(clock_->now());  // the drone may have rebooted
        it->side_blocks_pending = true;
        ask_versions(*it);
      }
      mission_.on_link(t, i, e.to, known_position(i));
    }
  }
  const Nanos now = clock_->now();
  for (std::size_t i = 0; i < links_.size(); ++i) {
    auto& dl = links_[i];
    if (!dl.connected && dl.link->stats().counters.acked > 0) dl.connected = true;
    for (const auto& r : dl.link->take_results()) {
      if (on_version_result(dl, r)) continue;
      if (onboard_->on_result(i, r, t, now)) continue;
      if (dl.params && dl.params->on_result(r, now)) continue;
      if (dl.telemetry && dl.telemetry->on_result(r, now)) continue;
      if (dl.power && dl.power->on_result(r, now)) continue;
      if (dl.supervisor) dl.supervisor->on_result(r, now);
    }
    if (dl.params) {
      dl.params->tick(now);
      if (dl.params->done() && !dl.params_settled) settle_params(t, dl);
    }
    for (const auto& p : dl.link->take_downlink()) {
      if (dl.telemetry && dl.telemetry->on_downlink(p)) continue;
      if (dl.power && dl.power->on_downlink(p)) continue;
      if (dl.supervisor) dl.supervisor->on_downlink(p);
    }
    if (dl.telemetry) {
      dl.telemetry->tick(now);
      if (auto s = dl.telemetry->latest()) mission_.on_position(i, s->position, s->velocity);
    }
    // The other blocks start once telemetry's reset of every block is done.
    if (dl.side_blocks_pending &&
        (!dl.telemetry || dl.telemetry->state() == crtp::TelemetryState::running)) {
      dl.side_blocks_pending = false;
      if (dl.power) dl.power->start(now);
      if (dl.supervisor) dl.supervisor->start(now);
    }
    if (dl.supervisor) dl.supervisor->tick(now);
    if (dl.power) {
      dl.power->tick(now);
      watch_battery(t, i);
    }
  }
}

void Station::ask_versions(DroneLink& dl) {
  using crtp::VersionCommand;
  const auto p = crtp::encode_version_request(VersionCommand::protocol_version);
  const auto f = crtp::encode_version_request(VersionCommand::firmware_version);
  dl.protocol_request = dl.link->request(p, crtp::ExpectedReply::echoing(p, 1));
  dl.firmware_request = dl.link->request(f, crtp::ExpectedReply::echoing(f, 1));
  dl.versions_asked = clock_->now();
  dl.version_error.clear();  // a failure before the drone came back says nothing now
}

bool Station::on_version_result(DroneLink& dl, const crtp::RequestResult& r) {
  const bool protocol = r.id == dl.protocol_request && r.id != 0;
  const bool firmware = r.id == dl.firmware_request && r.id != 0;
  if (!protocol && !firmware) return false;
  (protocol ? dl.protocol_request : dl.firmware_request) = 0;
  if (!r.outcome || !*r.outcome) {
    dl.version_error =
        "no reply to the version request: " + crtp::why_no_reply(dl.versions_asked, r);
    return true;
  }
  const crtp::CrtpPacket& reply = **r.outcome;
  if (protocol) {
    if (auto v = crtp::decode_protocol_version_reply(reply)) {
      dl.protocol_version = *v;
    } else {
      dl.version_error = "protocol version: " + v.error();
    }
  } else if (auto v = crtp::decode_version_text_reply(reply)) {
    dl.firmware_version = v->text;
  } else {
    dl.version_error = "firmware version: " + v.error();
  }
  return true;
}

std::vector<DronePreflight> Station::preflight() const {
  std::vector<DronePreflight> rows;
  for (std::size_t i = 0; i < links_.size(); ++i) {
    if (!mission_.present(i) || mission_.role(i) != DroneRole::ground) continue;
    const auto& dl = links_[i];
    const auto st = dl.link->stats();
    PreflightFacts f;
    f.name = dl.name;
    f.health = st.health;
    f.ack_rate = st.window.ack_rate;
    f.mean_retries = st.window.mean_retries;
    f.power_detector_rate = st.window.power_detector_rate;
    f.rssi_dbm = st.window.rssi_dbm;
    if (st.latency.samples) f.latency_ms = ms(st.latency.p50);
    f.params = dl.params ? std::string(crtp::to_string(dl.params->state())) : "none";
    f.refusal = dl.refusal;
    f.has_telemetry = dl.telemetry != nullptr;
    f.position = known_position(i);
    f.start = mission_.start_of(i);
    f.battery_watched = dl.battery.has_value();
    if (dl.battery) {
      f.battery_v = dl.battery->volts();
      f.battery_level = dl.battery->level();
      f.battery_log_error = dl.power->last_error();
      f.takeoff_min_v = dl.battery->levels().takeoff_min_v;
    }
    f.protocol_version = dl.protocol_version;
    f.firmware_version = dl.firmware_version;
    f.version_error = dl.version_error;
    f.min_protocol = config_.preflight.min_protocol;
    f.supervisor_watched = dl.supervisor != nullptr;
    if (dl.supervisor) {
      if (const auto s = dl.supervisor->latest(); s && !s->values.empty()) {
        f.supervisor_info = static_cast<std::uint16_t>(s->values[0]);
      }
      f.supervisor_log_error = dl.supervisor->last_error();
    }
    if (poses_) {
      f.mocap_used = true;
      const Nanos now = clock_->now();
      if (const auto pose = poses_->table().fresh(i, now)) {
        f.mocap_position = pose->position;
      } else {
        f.mocap_state = std::string(mocap::to_string(poses_->state(i, now)));
      }
    }
    f.radio = dl.radio;
    if (const auto a = air_.find(dl.radio); a != air_.end()) {
      const auto rs = radios_.at(dl.radio)->stats();
      if (rs.state == crtp::DongleState::running && rs.firmware) {
        const DongleKind kind = dongle_kind(rs.inline_mode);
        f.air_share = a->second.demand.share(kind);
        f.dongle_kind = std::string(to_string(kind));
      }
    }
    rows.push_back(run_preflight(f, config_.preflight, config_.mission.start_tolerance_m));
  }
  return rows;
}

json Station::preflight_json(const std::vector<DronePreflight>& rows) const {
  json drones = json::array();
  std::size_t go = 0;
  for (const auto& r : rows) {
    json checks = json::array();
    for (const auto& c : r.checks) {
      json cj{
          {"check", c.name}, {"value", c.value}, {"verdict", std::string(to_string(c.verdict))}};
      if (!c.detail.empty()) cj["detail"] = c.detail;
      checks.push_back(std::move(cj));
    }
    go += r.go();
    drones.push_back({{"drone", r.drone}, {"go", r.go()}, {"checks", std::move(checks)}});
  }
  return json{{"drones", std::move(drones)},
              {"go", go},
              {"no_go", rows.size() - go},
              {"min_drones", config_.mission.min_drones}};
}

Result<std::string, CommandError> Station::gate_takeoff(double t) {
  if (!config_.preflight.on_takeoff) return std::string();
  auto rows = preflight();
  // Only the drones that would fly: one the operator detached, or whose link is lost,
  // stays out anyway (the mission leaves it out, and counts min_drones without it).
  std::erase_if(rows, [this](const DronePreflight& r) {
    const auto i = mission_.find(r.drone);
    return !i || !mission_.attached(*i) || mission_.link(*i) == crtp::LinkHealth::lost;
  });
  const std::size_t before = rows.size();
  // Off its start only: the mission refuses the whole take-off (two drones swapped).
  std::erase_if(rows, [](const DronePreflight& r) { return r.go() || r.misplaced_only(); });
  if (rows.empty()) return std::string();
  const std::size_t go = before - rows.size();
  std::string refused;
  for (const auto& r : rows) {
    refused += (refused.empty() ? "" : "; ") + r.drone + " (" + r.reasons() + ")";
  }
  if (static_cast<int>(go) < config_.mission.min_drones) {
    return unexpected(CommandError{"preflight", std::to_string(go) + " drones pass preflight, " +
                                                    "mission.min_drones is " +
                                                    std::to_string(config_.mission.min_drones) +
                                                    ": " + refused + "; not taking off"});
  }
  for (const auto& r : rows) {
    spdlog::warn("{}: preflight no-go, stays on the ground: {}", r.drone, r.reasons());
    emit({{"t", t}, {"kind", "preflight"}, {"drone", r.drone}, {"detail", r.reasons()}});
    (void)mission_.detach(t, r.drone, "preflight: " + r.reasons());
  }
  return "preflight keeps on the ground: " + refused;
}

void Station::watch_battery(double t, std::size_t i) {
  auto& dl = links_[i];
  // Each tick: look at the counter, copy the sample only when a new one came.
  const std::uint64_t samples = dl.power->stats().samples;
  if (samples == dl.power_samples_seen) return;
  dl.power_samples_seen = samples;
  const auto s = dl.power->latest();
  if (!s || s->values.size() < 2) return;
  const double volts = s->values[0];
  dl.pm_state = static_cast<int>(s->values[1]);
  const auto level = dl.battery->sample(mission_time(s->received), volts);
  if (!level) return;
  const std::string v = std::isfinite(volts) ? fmt::format("{:.2f} V", volts) : "no reading";
  const auto& lv = dl.battery->levels();
  switch (*level) {
    case BatteryLevel::ok:
      if (dl.battery->volts() && dl.power->stats().samples > 1) {
        spdlog::info("{}: battery back above {:.2f} V ({})", dl.name, lv.warning_v, v);
      }
      break;
    case BatteryLevel::unmeasured:
      spdlog::warn("{}: battery reads {}: not a battery it flies on; not watched", dl.name, v);
      break;
    case BatteryLevel::warning:
      spdlog::warn("{}: battery low: {} (warning below {:.2f} V)", dl.name, v, lv.warning_v);
      break;
    case BatteryLevel::critical:
      spdlog::error("{}: battery critical: {} (below {:.2f} V for {:.1f} s)", dl.name, v,
                    lv.critical_v, config_.battery.hold_s);
      break;
    case BatteryLevel::unknown:
      break;
  }
  // The first reading of a good battery is no news.
  if (*level == BatteryLevel::ok && dl.power->stats().samples <= 1) return;
  emit({{"t", t},
        {"kind", "battery"},
        {"drone", dl.name},
        {"to", std::string(to_string(*level))},
        {"volts", std::isfinite(volts) ? json(round4(volts)) : json(nullptr)}});
  if (*level != BatteryLevel::critical || !is_airborne(mission_.state())) return;
  if (mission_.role(i) == DroneRole::member) {
    open_reshape_record(t, dl.name, " battery");
  }
  mission_.on_battery_critical(t, i, v);
}

void Station::settle_params(double t, DroneLink& dl) {
  dl.params_settled = true;
  if (dl.params->state() == crtp::ParamSessionState::refused) {
    dl.refusal = "firmware_params: " + dl.params->error();
    spdlog::error("{}: refused: {}", dl.name, dl.refusal);
    return;
  }
  std::string list;
  for (const auto& c : dl.params->checks()) {
    list += (list.empty() ? "" : ", ") + c.name + " = " + crtp::format_param_value(*c.read_back);
  }
  spdlog::info("{}: firmware params written and read back: {}", dl.name, list);
  if (config_.stream.setpoint != config::SetpointKind::full_state) return;
  for (const auto& c : dl.params->checks()) {
    if (c.name != config::kControllerParam) continue;
    const double controller = crtp::to_double(*c.read_back);
    if (controller != 0.0 && controller != 1.0) continue;
    // The stock PID overwrites the setpoint's velocity with its position loop's output and
    // never reads its acceleration (position_controller_pid.c): the feed-forward is lost.
    const std::string w = "full-state setpoints to the PID controller (stabilizer.controller = " +
                          crtp::format_param_value(*c.read_back) +
                          "): it ignores their velocity and acceleration; 2 (Mellinger) flies them";
    spdlog::warn("{}: {}", dl.name, w);
    dl.warnings.push_back(w);
    emit({{"t", t}, {"kind", "controller_warning"}, {"drone", dl.name}, {"detail", w}});
  }
}

void Station::finish_connecting(double t) {
  // Ready means ready to fly: answering, its parameters verified and, with telemetry, its
  // position known (take-off checks it against its pad, Mission::check_start_positions).
  const auto positioned = [](const DroneLink& dl) {
    return !dl.telemetry || dl.telemetry->latest().has_value();
  };
  bool all = true;
  for (const auto& dl : links_) {
    all = all && dl.connected && (!dl.params || dl.params->done()) && positioned(dl);
  }
  if (!all && t < connect_deadline_) return;
  std::vector<bool> present;
  std::vector<std::string> refusals;
  for (auto& dl : links_) {
    present.push_back(dl.connected);
    if (dl.connected && dl.params && !dl.params->done()) {
      // It answers, but its parameters could not be set in time: flying it on whatever its
      // firmware has would be flying another controller than the config says.
      const std::string& last = dl.params->error();
      dl.refusal = "firmware_params: not verified within mission.connect_timeout_s (" +
                   fmt::format("{:g}", config_.mission.connect_timeout_s) + " s), " +
                   std::string(crtp::to_string(dl.params->state())) +
                   (last.empty() ? "" : ": " + last);
      spdlog::error("{}: refused: {}", dl.name, dl.refusal);
    } else if (dl.connected && dl.refusal.empty() && !positioned(dl)) {
      // Flown without knowing where it is, nothing could check its take-off or keep it in
      // the arena.
      dl.refusal = "telemetry: no position within mission.connect_timeout_s (" +
                   fmt::format("{:g}", config_.mission.connect_timeout_s) + " s)";
      spdlog::error("{}: refused: {}", dl.name, dl.refusal);
    }
    refusals.push_back(dl.refusal);
  }
  mission_.connected(t, present, refusals);
}

void Station::handle_mission_events() {
  for (auto& e : mission_.take_events()) {
    json j{{"t", e.t}, {"kind", e.kind}};
    if (!e.drone.empty()) j["drone"] = e.drone;
    if (!e.from.empty()) j["from"] = e.from;
    if (!e.to.empty()) j["to"] = e.to;
    if (!e.detail.empty()) j["detail"] = e.detail;
    if (e.kind == "reshape_started" || e.kind == "reshape_completed") j["duration"] = e.value;
    if (e.kind == "reshape_evasive") j["value"] = e.value;
    if (e.kind == "state") {
      spdlog::info("mission: {} -> {}{}{}", e.from, e.to, e.detail.empty() ? "" : ": ", e.detail);
      if (e.to == "flying" && flying_since_ < 0.0) flying_since_ = e.t;
      if (e.to == "emergency") emergency_seen_ = true;
      if (e.to == "landing" || e.to == "emergency") close_settles(e.to + " began", true);
    } else if (e.kind == "reshape_failed" || e.kind == "lost" || e.kind == "refused") {
      spdlog::warn("mission: {} {}: {}", e.kind, e.drone, e.detail);
    } else {
      spdlog::info("mission: {} {}{}{}", e.kind, e.drone, e.detail.empty() ? "" : ": ", e.detail);
    }
    if (e.kind == "reshape_started") {
      for (auto& r : reshapes_) {
        if (r.completed_t < 0.0) {
          r.planned_s = e.value;  // the plan that runs now
          // Its slots are this plan's (a replan starts again), unless its window closed (a
          // later loss: this is that loss's reshape).
          if (!r.settle.loose.closed()) {
            r.settle = ReshapeSettle{};
            r.settle.tracking = true;
          }
        } else if (r.settle.tracking && !r.settle.loose.closed()) {
          r.settle.loose.close();
          r.settle.tight.close();
          r.settle.closed_by = "the next reshape began";
        }
      }
    }
    if (e.kind == "reshape_completed") {
      for (auto& r : reshapes_) {
        if (r.completed_t < 0.0) r.completed_t = e.t;
      }
      if (onboard_mode_ && mission_.state() == MissionState::flying) reentry_wanted_ = true;
    }
    emit(std::move(j));
  }
}

void Station::report_late_ticks() {
  spdlog::warn("stream: {} tick{} later than one period ({:.1f} ms at worst){}", late_unreported_,
               late_unreported_ == 1 ? "" : "s", to_seconds(worst_unreported_) * 1e3,
               last_late_report_ < 0.0 ? "" : " since the last report");
  late_unreported_ = 0;
  worst_unreported_ = Nanos(0);
}

void Station::exchange_reshape_jobs(double t) {
  if (!planner_) return;
  while (auto outcome = planner_->poll()) mission_.reshape_planned(t, std::move(*outcome));
  if (auto job = mission_.take_reshape_job()) planner_->submit(std::move(*job));
}

void Station::tick(Nanos deadline, Nanos now) {
  const auto wall_start = std::chrono::steady_clock::now();
  const double t = mission_time(deadline);
  const Nanos late = now - deadline;
  lateness_.add(late);
  ++ticks_;
  const Nanos period = from_seconds(period_s());
  if (late > period) {
    ++late_ticks_;
    ++late_unreported_;
    worst_unreported_ = std::max(worst_unreported_, late);
  }
  if (late_unreported_ > 0 &&
      (last_late_report_ < 0.0 || t - last_late_report_ >= kLateReportInterval_s)) {
    // The first at once, then at most one line per interval: a stalled machine must not
    // flood the journal.
    report_late_ticks();
    last_late_report_ = t;
  }
  healthy_ = late < 2 * period;

  poll_radios(t);
  poll_scan(t);
  if (sim_ && !options_.simulated_clock) sim_->step_mocap();  // real time: at the tick
  check_tracking(t, now);
  if (mission_.state() == MissionState::connecting) finish_connecting(t);
  // Onboard, a drone that stops hearing the station flies on along its trajectory: only the
  // watchdog stops it, so onboard mode always feeds it.
  if ((config_.health.estop_watchdog || onboard_mode_) && t >= next_estop_watchdog_ &&
      mission_.state() != MissionState::emergency) {
    // The firmware stops the motors of a drone that has not heard this for a second
    // (flockd crashed, or its radio went away): fed four times a second, on every dongle.
    next_estop_watchdog_ = t + kEstopWatchdogPeriod_s;
    crtp::BroadcastOptions bo;
    bo.repeats = 2;
    for (auto* radio : radio_list_) {
      radio->broadcast(crtp::encode_emergency_stop_watchdog(kModernProtocol), bo);
      radio->broadcast(crtp::encode_emergency_stop_watchdog(kLegacyProtocol), bo);
    }
  }
  exchange_reshape_jobs(t);
  tick_onboard(t, now);
  mission_.tick(t, outputs_);
  onboard_->check(t, mission_);
  stream(now);
  handle_mission_events();
  sample_metrics(t);
  tick_cost_.add(std::chrono::steady_clock::now() - wall_start);
}

void Station::stream(Nanos now) {
  for (std::size_t i = 0; i < links_.size(); ++i) {
    auto& dl = links_[i];
    const DroneOutput& o = outputs_[i];
    if (o.kind == DroneOutput::Kind::setpoint && !onboard_->streamed(i)) {
      // Its planner flies it: nothing is streamed (the start emptied its mailbox).
      dl.mailbox_cleared = true;
      continue;
    }
    switch (o.kind) {
      case DroneOutput::Kind::setpoint: {
        dl.mailbox_cleared = false;
        auto packet = encode_streamed(o.reference, config_.stream);
        if (packet) dl.link->post_setpoint(*packet, now);
        break;
      }
      case DroneOutput::Kind::stop:
        dl.mailbox_cleared = false;
        dl.link->post_setpoint(crtp::encode_stop_setpoint(), now);
        break;
      case DroneOutput::Kind::estop:
        if (!dl.estop_sent) {
          dl.estop_sent = true;
          dl.link->clear_setpoint();
          dl.link->command(crtp::encode_emergency_stop(kModernProtocol));
          dl.link->command(crtp::encode_emergency_stop(kLegacyProtocol));
          spdlog::warn("{}: emergency stop", dl.name);
        }
        dl.link->post_setpoint(crtp::encode_stop_setpoint(), now);
        break;
      case DroneOutput::Kind::none:
        // Nothing to stream: whatever still waits in the mailbox is withdrawn, once.
        if (!dl.mailbox_cleared) {
          dl.mailbox_cleared = true;
          dl.link->clear_setpoint();
        }
        break;
    }
  }
}

void Station::sample_metrics(double t) {
  const MissionState st = mission_.state();
  const formation::VcState vc = mission_.vc(t);
  bool any_airborne = false;
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const auto& dl = links_[i];
    formation::DroneSample& s = samples_[i];
    const DroneRole role = mission_.role(i);
    s.attached = role == DroneRole::member;
    any_airborne = any_airborne || role == DroneRole::member || role == DroneRole::solo;
    if (dl.simulated) {
      // The simulator's truth, as the paper's Gazebo runs measured it.
      const SimulatedTruth truth = sim_->truth(i);
      s.position = truth.position;
      s.velocity = truth.velocity;
    } else if (auto p = known_position(i)) {
      s.position = *p;
      s.velocity = dl.telemetry->latest()->velocity;
    } else {
      s.attached = false;
    }
    s.ref_position = outputs_[i].reference.position;
    if (s.attached && st != MissionState::taking_off) {
      max_reference_error_ = std::max(max_reference_error_, (s.position - s.ref_position).norm());
    }
  }
  if (any_airborne) {
    // The closest approach counts every drone whose position is known, in the air or on
    // the ground, whatever its role: a member passing a lost drone, or a drone landing on
    // another, is the collision this figure is for. In simulation the truth; on hardware
    // the last estimate, whose uncertainty for a drone not heard is reported beside it.
    airborne_samples_ = samples_;
    for (std::size_t i = 0; i < links_.size(); ++i) {
      airborne_samples_[i].attached = links_[i].simulated || known_position(i).has_value();
    }
    airborne_.add(t, vc, airborne_samples_);
    const auto& a = airborne_.summary();
    if (a.min_pair_i >= 0 && a.min_separation_t == t) {
      min_separation_uncertainty_ =
          position_uncertainty(static_cast<std::size_t>(a.min_pair_i), t) +
          position_uncertainty(static_cast<std::size_t>(a.min_pair_j), t);
    }
  }
  const bool steady = st == MissionState::flying && flying_since_ >= 0.0 &&
                      t >= flying_since_ + kSettle_s && !mission_.reshaping(t);
  if (steady) {
    steady_.add(t, vc, samples_);
    if (steady_from_ < 0.0) steady_from_ = t;
    steady_to_ = t;
  }
  if (recorder_) {
    recorder_->vc(t, to_string(st), vc);
    for (std::size_t i = 0; i < links_.size(); ++i) {
      std::optional<formation::Vec3> p, v;
      if (links_[i].simulated) {
        p = samples_[i].position;
        v = samples_[i].velocity;
      } else if (auto kp = known_position(i)) {
        p = kp;
        v = links_[i].telemetry->latest()->velocity;
      }
      const std::optional<double> vbat =
          links_[i].battery ? links_[i].battery->volts() : std::nullopt;
      recorder_->drone(t, links_[i].name, to_string(mission_.role(i)),
                       link_health_name(mission_.link(i)), outputs_[i].reference, p, v, vbat);
    }
    recorder_->end_tick(t);
  }
  track_settles(t);
}

void Station::track_settles(double t) {
  for (auto& rs : reshapes_) {
    ReshapeSettle& st = rs.settle;
    if (!st.tracking || st.loose.closed()) continue;
    // The farthest member from the slot it heads for: the truth in simulation, else the
    // estimate (a member with neither cannot be said to be there).
    double farthest = 0.0;
    st.farthest_drone.clear();
    const auto& members = mission_.members();
    for (std::size_t k = 0; k < members.size(); ++k) {
      const std::size_t i = members[k];
      const auto target = mission_.slot_target(k, t);
      std::optional<formation::Vec3> p;
      if (links_[i].simulated) {
        p = samples_[i].position;
      } else {
        p = known_position(i);
      }
      const double dist = p && target ? (*p - *target).norm() : INFINITY;
      if (dist >= farthest) {
        farthest = dist;
        st.farthest_drone = links_[i].name;
      }
    }
    const auto step = [&](SettleTracker& tr, bool& announced) {
      tr.add(t, farthest);
      if (!tr.within_since()) {
        announced = false;  // a member left: announced again when they settle again
        return;
      }
      if (announced || tr.within_for() < kSettleConfirm_s - 1e-9) return;
      announced = true;
      const double since = *tr.within_since() - rs.origin_t();
      emit({{"t", t},
            {"kind", "reshape_settled"},
            {"drone", rs.drone},
            {"tolerance", tr.tolerance()},
            {"settled_t", *tr.within_since()},
            {"value", since},
            {"detail",
             fmt::format("every member within {:.2f} m of its slot {:.2f} s after the "
                         "{} of {}",
                         tr.tolerance(), since, rs.fault_t >= 0.0 ? "fault" : "loss", rs.drone)}});
    };
    step(st.loose, st.announced_loose);
    step(st.tight, st.announced_tight);
  }
}

void Station::close_settles(std::string_view why, bool all) {
  for (auto& rs : reshapes_) {
    ReshapeSettle& st = rs.settle;
    if (st.loose.closed() || (!all && !st.tracking)) continue;
    st.loose.close();
    st.tight.close();
    st.closed_by = why;
  }
}

json Station::settle_json(const ReshapeRecord& rs, bool live) const {
  const ReshapeSettle& st = rs.settle;
  json out{{"position_source", position_source()}};
  std::string reason;
  const auto value = [&](const SettleTracker& tr, const char* key) {
    const bool shown =
        tr.within_since() && (tr.closed() || !live || tr.within_for() >= kSettleConfirm_s - 1e-9);
    if (shown) {
      out[key] = *tr.within_since() - rs.origin_t();
      return;
    }
    out[key] = nullptr;
    if (!reason.empty()) return;  // the loose tolerance's reason comes first
    const std::string within = fmt::format("within {:.2f} m of its slot", tr.tolerance());
    if (!st.tracking) {
      reason = "no reshape began" + (st.closed_by.empty() ? "" : " before " + st.closed_by);
      return;
    }
    const std::string where =
        tr.sampled() && !st.farthest_drone.empty()
            ? fmt::format(" ({} {:.2f} m from it)", st.farthest_drone, tr.farthest())
            : std::string();
    if (tr.closed()) {
      reason = st.closed_by + " before every member stayed " + within + where;
    } else if (live) {
      reason = tr.within_since() ? "every member " + within + ", not yet for " +
                                       fmt::format("{:g}", kSettleConfirm_s) + " s"
                                 : "not every member " + within + " yet" + where;
    } else {
      reason = "the run ended before every member was " + within + where;
    }
  };
  value(st.loose, "settled_0_10_s");
  value(st.tight, "settled_0_05_s");
  out["settled_reason"] = reason.empty() ? json(nullptr) : json(reason);
  out["settle_final"] = st.loose.closed();
  return out;
}

bool Station::flight_completed() const {
  return mission_.state() == MissionState::landed && !emergency_seen_;
}

// ---- Commands ----

Result<formation::ShapeSpec, CommandError> Station::parse_shape(const json& shape) const {
  // {"type": "line", "spacing": 1.0} is the config's formation section with `shape` for
  // `type`; it goes through the config loader so a socket command is checked exactly as the
  // file is. The limits (d_min, d_max) are the flight's and do not change in flight.
  if (!shape.is_object()) return unexpected(bad_request("shape must be an object"));
  if (!shape.contains("type") || !shape["type"].is_string()) {
    return unexpected(bad_request("shape.type: a shape name is required (polygon, line, ...)"));
  }
  json section = json::object();
  for (const auto& [k, v] : shape.items()) {
    if (k == "d_min" || k == "d_max") {
      return unexpected(bad_request("shape." + k + ": the limits do not change in flight"));
    }
    section[k == "type" ? "shape" : k] = v;
  }
  section["d_min"] = config_.formation.limits.d_min;
  if (config_.formation.limits.d_max) section["d_max"] = *config_.formation.limits.d_max;
  // Checked for the drones that fly now (or would take off), not the configured number.
  json drones = json::array();
  const auto& members = mission_.members();
  for (std::size_t i = 0; i < config_.drones.size(); ++i) {
    const bool counts = members.empty()
                            ? mission_.attached(i) && mission_.role(i) != DroneRole::absent
                            : std::find(members.begin(), members.end(), i) != members.end();
    if (!counts) continue;
    const auto& d = config_.drones[i];
    drones.push_back({{"name", d.name},
                      {"uri", d.uri},
                      {"initial_position",
                       {d.initial_position.x(), d.initial_position.y(), d.initial_position.z()}}});
  }
  if (drones.empty()) return unexpected(CommandError{"invalid_state", "no drone to form"});
  auto loaded = config::load_config_from_string(
      config::print_config(config_), "<formation>",
      {config::Override{"drones", drones.dump()}, config::Override{"mission.min_drones", "1"},
       config::Override{"mission.script", "[]"}, config::Override{"formation", section.dump()}});
  if (!loaded) {
    std::string m;
    for (const auto& d : loaded.error()) m += (m.empty() ? "" : "; ") + d.key + ": " + d.reason;
    return unexpected(CommandError{"bad_request", m});
  }
  return loaded->formation.shape;
}

Result<formation::VcTrajectory, CommandError> Station::parse_trajectory(const json& traj,
                                                                        double t) const {
  if (!traj.is_object()) return unexpected(bad_request("trajectory must be an object"));
  auto loaded = config::load_config_from_string(config::print_config(config_), "<trajectory>",
                                                {config::Override{"trajectory", traj.dump()}});
  if (!loaded) {
    std::string m;
    for (const auto& d : loaded.error()) m += (m.empty() ? "" : "; ") + d.key + ": " + d.reason;
    return unexpected(CommandError{"bad_request", m});
  }
  // A new trajectory starts where the VC is.
  formation::TrajectorySpec spec = loaded->trajectory;
  const formation::VcState vc = mission_.vc(t);
  spec.start = vc.position;
  spec.start_yaw = vc.yaw;
  auto built = formation::VcTrajectory::build(spec);
  if (!built) return unexpected(CommandError{"bad_request", "trajectory: " + built.error()});
  return std::move(*built);
}

Result<json, CommandError> Station::sim_fault(const json& body, double t) {
  if (!sim_) return unexpected(CommandError{"invalid_state", "sim.fault needs the mock radio"});
  if (!body.contains("fault") || !body["fault"].is_string()) {
    return unexpected(bad_request("fault: a string is required"));
  }
  const std::string fault = body["fault"];
  double value = 0.0;
  if (body.contains("value")) {
    if (!body["value"].is_number()) return unexpected(bad_request("value must be a number"));
    value = body["value"];
  }
  if (fault == "mocap_down") {
    if (!sim_->has_mocap()) {
      return unexpected(CommandError{
          "invalid_state", "mocap_down needs the mock mocap (positioning.source: external)"});
    }
    if (!(value > 0.0) || value > 3600.0) {
      return unexpected(bad_request("mocap_down: value in (0, 3600] s"));
    }
    sim_->set_mocap_down(clock_->now() + from_seconds(value));
    spdlog::warn("mocap: simulated fault mocap_down for {:.1f} s", value);
    emit({{"t", t}, {"kind", "fault"}, {"fault", fault}, {"value", value}});
    return json{{"fault", fault}, {"value", value}};
  }
  if (body.contains("radio")) {
    if (!body["radio"].is_number_integer()) return unexpected(bad_request("radio: an integer id"));
    const int id = body["radio"];
    if (!sim_->has_radio(id)) {
      return unexpected(CommandError{"not_found", "no mock radio " + std::to_string(id)});
    }
    if (fault == "unplug") {
      sim_->unplug_radio(id);
    } else if (fault == "replug") {
      sim_->replug_radio(id);
    } else if (fault == "stall") {
      sim_->set_radio_stalled(id, value == 0.0 || value > 0.0);
    } else if (fault == "unstall") {
      sim_->set_radio_stalled(id, false);
    } else {
      return unexpected(bad_request("dongle faults: unplug, replug, stall, unstall; got " + fault));
    }
    for (const auto& dl : links_) {
      if (dl.radio == id && !fault_t_.count(dl.name)) fault_t_[dl.name] = t;
    }
    spdlog::warn("radio[{}]: simulated fault {}", id, fault);
    emit({{"t", t}, {"kind", "fault"}, {"radio", id}, {"fault", fault}});
    return json{{"radio", id}, {"fault", fault}};
  }
  if (!body.contains("drone") || !body["drone"].is_string()) {
    return unexpected(bad_request("drone (a name) or radio (an id) is required"));
  }
  const std::string name = body["drone"];
  const auto i = mission_.find(name);
  if (!i) return unexpected(CommandError{"not_found", "no drone " + name});
  if (!links_[*i].simulated) {
    return unexpected(CommandError{"invalid_state", name + " is not on a mock radio"});
  }
  if (fault == "dead") {
    sim_->set_dead(*i, true);
  } else if (fault == "alive") {
    sim_->set_dead(*i, false);
  } else if (fault == "loss") {
    if (value < 0.0 || value > 1.0) return unexpected(bad_request("loss: value in [0, 1]"));
    sim_->set_packet_loss(*i, value, value);
  } else if (fault == "latency") {
    if (value < 0.0 || value > 1.0) return unexpected(bad_request("latency: value in [0, 1] s"));
    sim_->set_extra_latency(*i, from_seconds(value));
  } else if (fault == "reboot") {
    sim_->reboot(*i);
  } else if (fault == "battery") {
    if (value < 0.0 || value > 4.0) return unexpected(bad_request("battery: value in [0, 4] V"));
    if (!sim_->set_battery_sag(*i, value)) {
      return unexpected(CommandError{"invalid_state",
                                     "battery: the SITL firmware's power management is its own"});
    }
  } else if (fault == "signal") {
    if (!(value >= -127.0 && value <= 0.0)) {
      return unexpected(bad_request("signal: value in [-127, 0] dBm"));
    }
    sim_->set_signal(*i, static_cast<int>(std::lround(value)));
  } else if (fault == "occluded") {
    if (!sim_->has_mocap()) {
      return unexpected(CommandError{
          "invalid_state", "occluded needs the mock mocap (positioning.source: external)"});
    }
    if (!(value > 0.0) || value > 3600.0) {
      return unexpected(bad_request("occluded: value in (0, 3600] s"));
    }
    sim_->set_occluded(*i, clock_->now() + from_seconds(value));
  } else {
    return unexpected(bad_request(
        "drone faults: dead, alive, loss, latency, reboot, battery, signal, occluded; got " +
        fault));
  }
  // A fault that takes a drone out (not a weaker signal, not the cure) starts the clock the
  // report measures its reshape by.
  if (fault != "alive" && fault != "signal") fault_t_[name] = t;
  spdlog::warn("{}: simulated fault {}", name, fault);
  emit({{"t", t}, {"kind", "fault"}, {"drone", name}, {"fault", fault}, {"value", value}});
  return json{{"drone", name}, {"fault", fault}};
}

Result<json, CommandError> Station::command(const std::string& cmd, const json& body,
                                            const CommandOrigin& origin) {
  const double t = mission_time(clock_->now());
  auto drone_arg = [&]() -> Result<std::optional<std::string>, CommandError> {
    if (!body.contains("drone") || body["drone"].is_null()) return std::optional<std::string>{};
    if (!body["drone"].is_string()) return unexpected(bad_request("drone must be a name"));
    return std::optional<std::string>(body["drone"].get<std::string>());
  };
  auto done = [&](CommandResult r) -> Result<json, CommandError> {
    handle_mission_events();
    if (!r) return unexpected(r.error());
    spdlog::info("ctl: {} by {}: {}", cmd, origin.who, *r);
    return json{{"message", *r}, {"state", to_string(mission_.state())}};
  };
  if (cmd == "status") return status();
  if (cmd == "metrics") return metrics();
  if (cmd == "preflight") return preflight_json(preflight());
  if (cmd == "scan") return start_scan(t);
  if (cmd == "scan_result") {
    if (scan_) return json{{"running", true}, {"scan", scan_->number}};
    if (last_scan_.is_null()) return unexpected(CommandError{"not_found", "no scan has run yet"});
    return last_scan_;
  }
  if ((pending_go_ && cmd != "go") || pending_reentry_) {
    static const std::vector<std::string> kMoving = {
        "takeoff", "assemble", "pause", "resume", "formation", "attach", "detach", "land", "estop"};
    if (std::find(kMoving.begin(), kMoving.end(), cmd) != kMoving.end()) {
      onboard_->cancel(t, cmd + " before the onboard start");
      pending_go_.reset();
      pending_reentry_.reset();
      reentry_wanted_ = false;
      for (auto& e : onboard_->take_events()) emit(std::move(e));
    }
  }
  if (cmd == "takeoff") {
    if (scan_) {
      return unexpected(CommandError{"invalid_state",
                                     "a scan holds the dongles; take off when "
                                     "its `scan` event has come"});
    }
    if (poses_) {
      // Without poses an external-positioning drone's estimate is wherever its filter
      // started: taking off would fly it on nothing.
      std::string untracked;
      const Nanos now = clock_->now();
      for (std::size_t i = 0; i < links_.size(); ++i) {
        if (!mission_.attached(i) || mission_.role(i) != DroneRole::ground) continue;
        if (poses_->state(i, now) == mocap::TrackingState::tracked) continue;
        untracked += (untracked.empty() ? "" : ", ") + links_[i].name + " (body \"" +
                     poses_->table().name(i) +
                     "\": " + std::string(to_string(poses_->state(i, now))) + ")";
      }
      if (!untracked.empty()) {
        return unexpected(CommandError{
            "untracked", "no fresh pose from the mocap for " + untracked + "; not taking off"});
      }
    }
    auto gate = gate_takeoff(t);
    if (!gate) return unexpected(gate.error());
    auto r = mission_.takeoff(t);
    if (r && !gate->empty()) r = *r + "; " + *gate;
    return done(std::move(r));
  }
  if (cmd == "assemble") return done(mission_.assemble(t));
  if (cmd == "pause") return done(mission_.pause(t));
  if (cmd == "resume") return done(mission_.resume(t));
  if (cmd == "go") {
    std::optional<formation::VcTrajectory> traj;
    if (body.contains("trajectory")) {
      auto parsed = parse_trajectory(body["trajectory"], t);
      if (!parsed) return unexpected(parsed.error());
      traj = std::move(*parsed);
    }
    if (onboard_mode_ && mission_.state() == MissionState::holding && !mission_.reshaping(t)) {
      return onboard_go(t, std::move(traj), origin);
    }
    return done(traj ? mission_.go(t, std::move(*traj)) : mission_.go(t));
  }
  if (cmd == "formation") {
    if (!body.contains("shape")) return unexpected(bad_request("shape is required"));
    auto shape = parse_shape(body["shape"]);
    if (!shape) return unexpected(shape.error());
    return done(mission_.change_formation(t, *shape));
  }
  if (cmd == "attach" || cmd == "detach") {
    auto d = drone_arg();
    if (!d) return unexpected(d.error());
    if (!*d) return unexpected(bad_request("drone is required"));
    return done(cmd == "attach" ? mission_.attach(t, **d) : mission_.detach(t, **d));
  }
  if (cmd == "land" || cmd == "estop") {
    auto d = drone_arg();
    if (!d) return unexpected(d.error());
    std::optional<std::string_view> name;
    if (*d) name = **d;
    if (cmd == "estop") {
      auto r = mission_.estop(t, name);
      if (r && !name) {
        // Every dongle's emergency lane, before anything else goes on air.
        for (auto* radio : radio_list_) {
          crtp::BroadcastOptions bo;
          bo.repeats = 5;
          radio->emergency_broadcast(crtp::encode_emergency_stop(kModernProtocol), bo);
          radio->emergency_broadcast(crtp::encode_emergency_stop(kLegacyProtocol), bo);
        }
      }
      mission_.tick(t, outputs_);
      stream(clock_->now());
      return done(std::move(r));
    }
    return done(mission_.land(t, name));
  }
  if (cmd == "sim.fault") {
    auto r = sim_fault(body, t);
    handle_mission_events();
    return r;
  }
  return unexpected(CommandError{"unknown_command", "unknown command: " + cmd});
}

Result<json, CommandError> Station::change_formation_to(const formation::ShapeSpec& shape,
                                                        const CommandOrigin& origin) {
  const double t = mission_time(clock_->now());
  auto r = mission_.change_formation(t, shape);
  handle_mission_events();
  if (!r) return unexpected(r.error());
  spdlog::info("ctl: formation by {}: {}", origin.who, *r);
  return json{{"message", *r}, {"state", to_string(mission_.state())}};
}

// ---- Status, metrics, report ----

std::vector<OnboardMember> Station::onboard_members(const std::vector<std::size_t>& ms) const {
  std::vector<OnboardMember> members;
  for (std::size_t k = 0; k < ms.size(); ++k) {
    const std::size_t i = ms[k];
    const auto& dl = links_[i];
    OnboardMember m;
    m.drone = i;
    m.member = k;
    m.name = dl.name;
    m.link = dl.link;
    m.protocol_version = dl.protocol_version;
    m.firmware_version = dl.firmware_version;
    members.push_back(std::move(m));
  }
  return members;
}

Result<json, CommandError> Station::onboard_go(double t,
                                               std::optional<formation::VcTrajectory> traj,
                                               const CommandOrigin& origin) {
  const double t0 = t + config_.stream.onboard_lead_s;
  // The mission as it will be after go at t0: refused now if it would be refused then.
  Mission future = mission_;
  auto r = traj ? future.go(t0, *traj) : future.go(t0);
  if (!r) return unexpected(r.error());
  onboard_->prepare(t, t0, future, onboard_members(future.members()));
  pending_go_ = PendingGo{t0, std::move(traj)};
  for (auto& e : onboard_->take_events()) emit(std::move(e));
  char msg[160];
  std::snprintf(msg, sizeof msg,
                "onboard: compiling and uploading; the VC starts at t = %.2f s (in %.1f s)", t0,
                t0 - t);
  spdlog::info("ctl: go by {}: {}", origin.who, msg);
  return json{{"message", msg}, {"state", to_string(mission_.state())}, {"start_t", t0}};
}

void Station::tick_onboard(double t, Nanos now) {
  onboard_->tick(t, now);
  // A loss keeps out of where a drone's own planner takes it (Mission::onboard_keep_out).
  for (std::size_t i = 0; i < links_.size(); ++i) mission_.set_onboard(i, !onboard_->streamed(i));
  // The tick at t0: a microsecond short of it is rounding, not a tick early.
  if (pending_go_ && t >= pending_go_->t0 - 1e-6) {
    // The start: the VC from now, as the trajectories (compiled for a VC started at t0, a
    // function of the time since it started) from the broadcast.
    PendingGo go = std::move(*pending_go_);
    pending_go_.reset();
    auto r = go.trajectory ? mission_.go(t, std::move(*go.trajectory)) : mission_.go(t);
    if (!r) {
      onboard_->cancel(t, "go at the start was refused: " + r.error().message);
    } else {
      spdlog::info("onboard: the VC starts ({})", *r);
      onboard_->start(t, radio_list_);
    }
  }
  reenter_onboard(t);
  for (auto& e : onboard_->take_events()) emit(std::move(e));
}

void Station::reenter_onboard(double t) {
  if (pending_reentry_) {
    const bool same = mission_.state() == MissionState::flying && !mission_.reshaping(t) &&
                      mission_.members() == pending_reentry_->members;
    if (!same) {
      // A reshape, a pause or the landing came first: what was compiled is not the plan.
      onboard_->cancel(t, "the plan changed before the onboard restart");
      pending_reentry_.reset();
      reentry_wanted_ = mission_.state() == MissionState::flying;
    } else if (t >= pending_reentry_->t0 - 1e-6) {
      pending_reentry_.reset();
      spdlog::info("onboard: the members go back onboard");
      onboard_->start(t, radio_list_);
    }
    return;
  }
  if (!reentry_wanted_ || pending_go_ || onboard_->active()) return;
  if (mission_.state() != MissionState::flying) {
    reentry_wanted_ = false;
    return;
  }
  if (mission_.reshaping(t)) return;
  reentry_wanted_ = false;
  const double t0 = t + config_.stream.onboard_lead_s;
  const auto& clock = mission_.vc_clock();
  const double left = clock.trajectory().duration() - clock.tau(t0);
  if (left < kMinReentry_s) return;  // too little flight left to be worth an upload
  onboard_->prepare(t, t0, mission_, onboard_members(mission_.members()));
  pending_reentry_ = PendingReentry{t0, mission_.members()};
}

json Station::stream_json() const {
  return {{"rate_hz", config_.stream.rate_hz},
          {"setpoint", config::to_string(config_.stream.setpoint)},
          {"mode", onboard_mode_ ? "onboard" : "streaming"},
          {"onboard", onboard_->status_json()},
          {"ticks", ticks_},
          {"late_ticks", late_ticks_},
          {"lateness_ms",
           {{"p50", ms(lateness_.percentile(0.5))},
            {"p99", ms(lateness_.percentile(0.99))},
            {"max", ms(lateness_.max())}}},
          // What a tick costs in wall time (in real time reshapes are planned elsewhere).
          {"tick_cost_ms",
           {{"p50", ms(tick_cost_.percentile(0.5))},
            {"p99", ms(tick_cost_.percentile(0.99))},
            {"max", ms(tick_cost_.max())}}}};
}

json Station::status() const {
  const double t = mission_time(clock_->now());
  const auto vcs = mission_.vc(t);
  json s;
  s["state"] = to_string(mission_.state());
  s["t"] = round4(t);
  s["simulated"] = sim_ != nullptr;
  s["positioning"] = to_string(config_.positioning.source);
  if (poses_) s["mocap"] = mocap_json();
  s["vc"] = {{"position", rvec(vcs.position)},
             {"yaw_deg", round4(formation::rad2deg(vcs.yaw))},
             {"velocity", rvec(vcs.velocity)},
             {"progress", round4(mission_.trajectory_progress(t))}};
  s["formation"] = {{"shape", formation::to_string(mission_.shape().kind)},
                    {"slots", mission_.members().size()},
                    {"reshaping", mission_.reshaping(t)}};
  s["stream"] = stream_json();
  json drones = json::array();
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const auto& dl = links_[i];
    const auto st = dl.link->stats();
    json d{{"name", dl.name},
           {"link", link_health_name(st.health)},
           {"attached", mission_.role(i) == DroneRole::member},
           {"role", to_string(mission_.role(i))},
           {"left_arena", mission_.left_arena(i)},
           {"radio", dl.radio},
           {"link_id", dl.link->id()},
           {"reference", rvec(outputs_[i].reference.position)},
           {"ack_rate", round4(st.window.ack_rate)},
           {"latency_ms", st.latency.samples ? json(round4(ms(st.latency.p50))) : json(nullptr)},
           {"rssi_dbm", st.window.rssi_dbm ? json(round4(*st.window.rssi_dbm)) : json(nullptr)},
           {"power_detector_rate", st.window.power_detector_rate
                                       ? json(round4(*st.window.power_detector_rate))
                                       : json(nullptr)}};
    if (auto p = known_position(i)) {
      d["position"] = rvec(*p);
    } else {
      d["position"] = nullptr;
    }
    if (dl.telemetry) d["telemetry"] = crtp::to_string(dl.telemetry->state());
    if (dl.battery) {
      const auto v = dl.battery->volts();
      d["battery"] = {{"volts", v && std::isfinite(*v) ? json(round4(*v)) : json(nullptr)},
                      {"level", std::string(to_string(dl.battery->level()))},
                      {"pm_state", dl.pm_state ? json(*dl.pm_state) : json(nullptr)},
                      {"log", std::string(crtp::to_string(dl.power->state()))}};
      if (!dl.power->last_error().empty()) d["battery"]["log_error"] = dl.power->last_error();
    }
    d["firmware"] = {{"protocol", dl.protocol_version ? json(*dl.protocol_version) : json(nullptr)},
                     {"version", dl.firmware_version ? json(*dl.firmware_version) : json(nullptr)}};
    if (dl.supervisor) {
      const auto sv = dl.supervisor->latest();
      d["supervisor"] = {{"info", sv && !sv->values.empty() ? json(static_cast<int>(sv->values[0]))
                                                            : json(nullptr)},
                         {"log", std::string(crtp::to_string(dl.supervisor->state()))}};
    }
    d["params"] = dl.params ? json(crtp::to_string(dl.params->state())) : json("none");
    if (!dl.refusal.empty()) d["refusal"] = dl.refusal;
    d["warnings"] = dl.warnings;
    drones.push_back(std::move(d));
  }
  s["drones"] = std::move(drones);
  json radios = json::array();
  for (const auto& [id, r] : radios_) {
    const auto st = r->stats();
    json air = nullptr;
    if (const auto a = air_.find(id); a != air_.end()) {
      const DongleKind kind = dongle_kind(st.inline_mode);
      const bool open = st.firmware.has_value();
      air = {{"kind", open ? json(std::string(to_string(kind))) : json(nullptr)},
             {"demand", open ? json(round4(a->second.demand.share(kind))) : json(nullptr)},
             {"used", a->second.used ? json(round4(*a->second.used)) : json(nullptr)}};
    }
    radios.push_back({{"id", id},
                      {"state", crtp::to_string(st.state)},
                      {"serial", r->config().serial},
                      {"exchanges", st.exchanges},
                      {"faults", st.faults},
                      {"air", std::move(air)}});
  }
  s["radios"] = std::move(radios);
  s["min_separation"] = min_separation_json();
  // The last reshape after a loss, with its settle times as they are reached.
  if (reshapes_.empty()) {
    s["reshape"] = nullptr;
  } else {
    const ReshapeRecord& rs = reshapes_.back();
    json r{{"drone", rs.drone},
           {"fault_t", rs.fault_t >= 0.0 ? json(rs.fault_t) : json(nullptr)},
           {"detected_t", rs.detected_t},
           {"planned_s", rs.planned_s},
           {"completed_t", rs.completed_t >= 0.0 ? json(rs.completed_t) : json(nullptr)}};
    r.update(settle_json(rs, true));
    s["reshape"] = std::move(r);
  }
  return s;
}

json Station::min_separation_json() const {
  const auto& a = airborne_.summary();
  json out;
  if (a.min_pair_i >= 0) {
    out = {{"distance", a.min_separation},
           {"t", a.min_separation_t},
           {"uncertainty", min_separation_uncertainty_},
           {"source", position_source()},
           {"pair",
            {links_[static_cast<std::size_t>(a.min_pair_i)].name,
             links_[static_cast<std::size_t>(a.min_pair_j)].name}}};
  } else {
    out = nullptr;
  }
  return out;
}

json Station::metrics() const {
  const auto& m = steady_.summary();
  json drones = json::array();
  for (std::size_t i = 0; i < links_.size(); ++i) {
    json sep = json::object();
    for (std::size_t j = 0; j < links_.size(); ++j) {
      if (j != i && m.separation[i][j].count() > 0)
        sep[links_[j].name] = stat_json(m.separation[i][j]);
    }
    drones.push_back({{"name", links_[i].name},
                      {"cohesion", stat_json(m.cohesion[i])},
                      {"reference_error", stat_json(m.reference_error[i])},
                      {"alignment", stat_json(m.alignment[i])},
                      {"separation", sep}});
  }
  json out{{"window", {{"from", steady_from_}, {"to", steady_to_}}},
           {"drones", drones},
           {"max_reference_error", max_reference_error_}};
  out["min_separation"] = min_separation_json();
  return out;
}

json Station::report() const {
  json r;
  r["onboard"] = onboard_mode_ ? onboard_->status_json() : json(nullptr);
  r["config"] = config_.source;
  r["seed"] = config_.simulation.seed;
  r["simulated"] = sim_ != nullptr;
  r["simulated_clock"] = options_.simulated_clock;
  r["setpoint"] = config::to_string(config_.stream.setpoint);
  r["positioning"] = to_string(config_.positioning.source);
  if (poses_) r["mocap"] = mocap_json();
  r["d_min"] = config_.formation.limits.d_min;
  {
    // For the plots (scripts/plot_flight.py draws it).
    const auto& a = config_.arena;
    json obstacles = json::array();
    for (const auto& o : a.obstacles) {
      obstacles.push_back({{"name", o.name},
                           {"kind", formation::to_string(o.kind)},
                           {"min", {o.min.x(), o.min.y(), o.min.z()}},
                           {"max", {o.max.x(), o.max.y(), o.max.z()}},
                           {"center", {o.center.x(), o.center.y()}},
                           {"radius", o.radius}});
    }
    json polygon = json::array();
    for (const auto& p : a.polygon) polygon.push_back({p.x(), p.y()});
    r["arena"] = {{"min", {a.min.x(), a.min.y(), a.min.z()}},
                  {"max", {a.max.x(), a.max.y(), a.max.z()}},
                  {"margin", a.margin},
                  {"polygon", polygon},
                  {"obstacles", obstacles},
                  {"default", a.is_default}};
  }
  r["completed"] = flight_completed();
  r["final_state"] = to_string(mission_.state());
  r["duration_s"] = mission_time(clock_->now());
  r["metrics"] = metrics();
  json reshapes = json::array();
  for (const auto& rs : reshapes_) {
    json j{{"drone", rs.drone}, {"detected_t", rs.detected_t}, {"planned_s", rs.planned_s}};
    j["fault_t"] = rs.fault_t >= 0.0 ? json(rs.fault_t) : json(nullptr);
    j["completed_t"] = rs.completed_t >= 0.0 ? json(rs.completed_t) : json(nullptr);
    if (rs.completed_t >= 0.0) {
      j["detection_s"] = rs.fault_t >= 0.0 ? json(rs.detected_t - rs.fault_t) : json(nullptr);
      j["since_fault_s"] = rs.fault_t >= 0.0 ? json(rs.completed_t - rs.fault_t)
                                             : json(rs.completed_t - rs.detected_t);
    }
    j.update(settle_json(rs, false));
    reshapes.push_back(std::move(j));
  }
  r["reshapes"] = std::move(reshapes);
  r["stream"] = stream_json();
  json links = json::array();
  for (const auto& dl : links_) {
    const auto st = dl.link->stats();
    const auto& c = st.counters;
    links.push_back(
        {{"drone", dl.name},
         {"radio", dl.radio},
         {"link_id", dl.link->id()},
         {"sent", c.sent},
         {"acked", c.acked},
         {"ack_rate", c.sent ? static_cast<double>(c.acked) / static_cast<double>(c.sent) : 0.0},
         {"setpoints_acked", c.setpoints_acked},
         {"setpoints_stale", c.setpoints_stale},
         {"latency_p50_ms", ms(st.latency.p50)},
         {"latency_p95_ms", ms(st.latency.p95)},
         {"dongle_faults", c.dongle_faults}});
  }
  r["links"] = std::move(links);
  json params = json::array();
  for (const auto& dl : links_) params.push_back(params_json(dl));
  r["firmware_params"] = std::move(params);
  r["events"] = events_;
  r["events_dropped"] = events_dropped_;
  if (recorder_) r["recording"] = {{"path", recorder_->path()}, {"rows", recorder_->rows()}};
  if (final_stop_) {
    r["final_stop"] = {{"kind", final_stop_->kind},
                       {"acked", final_stop_->acked},
                       {"not_acked", final_stop_->not_acked},
                       {"waited_s", final_stop_->waited_s}};
  } else {
    r["final_stop"] = nullptr;
  }
  return r;
}

json Station::params_json(const DroneLink& dl) const {
  json list = json::array();
  for (std::size_t k = 0; k < dl.wanted_params.size(); ++k) {
    const auto& want = dl.wanted_params[k];
    json p{{"name", want.name}, {"value", want.value}, {"source", config::to_string(want.source)}};
    const crtp::ParamCheck* c = dl.params ? &dl.params->checks()[k] : nullptr;
    p["type"] = c && c->type ? json(crtp::to_string(*c->type)) : json(nullptr);
    p["written"] = c && c->written ? json(crtp::to_double(*c->written)) : json(nullptr);
    p["read_back"] = c && c->read_back ? json(crtp::to_double(*c->read_back)) : json(nullptr);
    p["verified"] = c && c->verified;
    list.push_back(std::move(p));
  }
  json out{{"drone", dl.name},
           {"state", dl.params ? json(crtp::to_string(dl.params->state())) : json("none")},
           {"params", std::move(list)},
           {"warnings", dl.warnings}};
  out["refusal"] = dl.refusal.empty() ? json(nullptr) : json(dl.refusal);
  return out;
}

const char* link_health_name(crtp::LinkHealth h) {
  switch (h) {
    case crtp::LinkHealth::ok:
      return "ok";
    case crtp::LinkHealth::degraded:
      return "degraded";
    case crtp::LinkHealth::lost:
      return "lost";
  }
  return "?";
}

}  // namespace flockd::daemon
