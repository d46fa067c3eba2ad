#include "daemon/sim_flight.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>

#include "base/clock.hpp"
#include "crtp/capture.hpp"
#include "crtp/link.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/uri.hpp"
#include "daemon/mock_swarm.hpp"
#include "daemon/reference_setpoint.hpp"
#include "sim/mock_crazyradio.hpp"
#include "sim/radio_medium.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace flockd::daemon {

using namespace std::chrono_literals;

namespace {

// Metrics start this long after the flight phase begins, as the paper prunes transients.
constexpr double kSettle_s = 1.0;

std::string fmt(const char* f, double a, double b) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a, b);
  return buf;
}

}  // namespace

Result<SimFlightResult> fly_on_mock(const config::FlightConfig& cfg,
                                    const formation::FlightPlan& plan,
                                    const std::string& capture_path) {
  SimulatedClock clock;
  std::unique_ptr<crtp::CaptureWriter> capture;
  if (!capture_path.empty()) {
    auto opened = crtp::CaptureWriter::open(capture_path, clock.now());
    if (!opened) return unexpected("capture: " + opened.error());
    capture = std::move(*opened);
  }
  sim::RadioMedium medium(clock);
  // Each dongle on its own lane of the clock: they work side by side (crtp::run_until).
  std::vector<std::unique_ptr<LaneClock>> lanes;
  sim::MockUsbBackend backend;
  std::map<int, std::unique_ptr<crtp::RadioScheduler>> radios;
  std::vector<std::shared_ptr<sim::MockCrazyradio>> dongles;
  for (const auto& r : cfg.radios) {
    const std::string serial = "MOCK" + std::to_string(r.id);
    lanes.push_back(std::make_unique<LaneClock>(clock));
    LaneClock& lane = *lanes.back();
    auto dongle = std::make_shared<sim::MockCrazyradio>(mock_dongle_bcd(r.mock_dongle), serial,
                                                        &medium, lane);
    backend.add(dongle);
    dongles.push_back(dongle);
    crtp::RadioSchedulerConfig rc;
    rc.serial = serial;
    rc.radio_index = r.id;
    radios[r.id] = std::make_unique<crtp::RadioScheduler>(backend, lane, rc, capture.get());
  }

  const std::size_t n = cfg.drones.size();
  std::vector<sim::SimulatedCrazyflie*> cfs;
  std::vector<std::shared_ptr<crtp::CrazyflieLink>> links;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& d = cfg.drones[i];
    auto uri = crtp::parse_uri(d.uri);
    if (!uri) return unexpected(d.name + ": " + uri.error());
    const int* index = std::get_if<int>(&uri->dongle);
    if (!index || radios.count(*index) == 0) {
      return unexpected(d.name + ": the simulation needs a dongle index declared in radios");
    }
    cfs.push_back(&medium.add(simulated_crazyflie_config(cfg, i, *uri)));
    // What the station writes at connect (firmware_params), so that the dry run flies the
    // controller a real flight would (Mellinger for full state unless configured).
    for (const auto& p : config::effective_firmware_params(cfg, i)) {
      if (!cfs.back()->write_param(p.name, p.value)) {
        return unexpected(d.name + ": the simulated firmware has no writable parameter " + p.name);
      }
    }
    auto link = radios[*index]->add_link(crtp::link_config_from_uri(*uri, d.name));
    if (!link) return unexpected(d.name + ": " + link.error());
    links.push_back(*link);
  }

  std::vector<crtp::RadioScheduler*> all;
  for (auto& [id, r] : radios) all.push_back(r.get());
  // Open the dongles and finish every safelink handshake before the first setpoint.
  const Nanos connect_deadline = clock.now() + 1s;
  for (bool ready = false; !ready && clock.now() < connect_deadline;) {
    crtp::run_until(all, clock.now() + 1ms);
    ready = true;
    for (auto& l : links) ready = ready && l->safelink() != crtp::SafelinkState::pending;
  }

  SimFlightResult out;
  out.metrics_from = plan.t_fly() + kSettle_s;
  out.metrics_to = plan.t_land();
  formation::ReynoldsMetrics metrics(n, {out.metrics_from, out.metrics_to});
  std::vector<formation::Reference> refs(n);
  std::vector<formation::DroneSample> samples(n);
  const double dt = 1.0 / cfg.stream.rate_hz;
  const Nanos t0 = clock.now();
  const auto ticks = static_cast<std::size_t>(std::ceil(plan.duration() / dt));
  for (std::size_t k = 0; k <= ticks; ++k) {
    const double t = std::min(plan.duration(), static_cast<double>(k) * dt);
    crtp::run_until(all, t0 + from_seconds(t));
    plan.sample(t, refs);
    for (std::size_t i = 0; i < n; ++i) {
      auto packet = encode_streamed(refs[i], cfg.stream);
      if (!packet) return unexpected(cfg.drones[i].name + ": " + packet.error());
      links[i]->post_setpoint(*packet, clock.now());
      const auto snap = cfs[i]->snapshot();
      samples[i] = {snap.vehicle.position, snap.vehicle.velocity, refs[i].position, true};
      if (t >= plan.t_assemble()) {
        out.max_reference_error =
            std::max(out.max_reference_error, (snap.vehicle.position - refs[i].position).norm());
      }
    }
    metrics.add(t, plan.vc_at(t), samples);
  }
  for (auto& l : links) l->post_setpoint(crtp::encode_stop_setpoint(), clock.now());
  crtp::run_until(all, clock.now() + 100ms);

  out.metrics = metrics.summary();
  if (capture) {
    capture->flush();
    if (capture->write_errors() > 0) return unexpected("capture: write errors in " + capture_path);
    out.capture_lines = capture->lines();
  }
  out.simulated_s = to_seconds(clock.now() - t0);
  for (auto& l : links) {
    const auto c = l->stats().counters;
    out.ack_rate.push_back(c.sent > 0 ? static_cast<double>(c.acked) / static_cast<double>(c.sent)
                                      : 0.0);
    out.setpoints_sent.push_back(c.setpoints_acked);
  }
  return out;
}

void print_metrics_table(std::ostream& out, const config::FlightConfig& cfg,
                         const SimFlightResult& r) {
  const auto& m = r.metrics;
  const std::size_t n = cfg.drones.size();
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "simulated flight on the mock radio (%s setpoints, steady state %.1f-%.1f s):\n",
                std::string(config::to_string(cfg.stream.setpoint)).c_str(), r.metrics_from,
                r.metrics_to);
  out << buf;
  std::snprintf(buf, sizeof buf, "  %-8s %-16s %-16s %-16s %s\n", "drone", "cohesion [m]",
                "ref. error [m]", "alignment [m/s]", "separation [m]");
  out << buf;
  for (std::size_t i = 0; i < n; ++i) {
    std::string sep;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      sep += " " + cfg.drones[j].name + " " +
             fmt("%.3f ± %.3f", m.separation[i][j].mean(), m.separation[i][j].stddev());
    }
    std::snprintf(
        buf, sizeof buf, "  %-8s %-16s %-16s %-16s%s\n", cfg.drones[i].name.c_str(),
        fmt("%.3f ± %.3f", m.cohesion[i].mean(), m.cohesion[i].stddev()).c_str(),
        fmt("%.3f ± %.3f", m.reference_error[i].mean(), m.reference_error[i].stddev()).c_str(),
        fmt("%.3f ± %.3f", m.alignment[i].mean(), m.alignment[i].stddev()).c_str(), sep.c_str());
    out << buf;
  }
  std::snprintf(buf, sizeof buf,
                "  minimum separation over the flight %.3f m; largest reference error %.3f m\n",
                m.min_separation, r.max_reference_error);
  out << buf;
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "  %-8s ack rate %.3f, %llu setpoints on air\n",
                  cfg.drones[i].name.c_str(), r.ack_rate[i],
                  static_cast<unsigned long long>(r.setpoints_sent[i]));
    out << buf;
  }
}

}  // namespace flockd::daemon
