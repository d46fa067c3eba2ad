#include "daemon/live_view.hpp"

#include <cmath>

#include "daemon/station.hpp"

namespace flockd::daemon {

using json = nlohmann::json;

namespace {

double round4(double x) {
  return std::round(x * 1e4) / 1e4;
}

json finite_vec(const formation::Vec3& v) {
  if (!v.allFinite()) return nullptr;
  return json::array({round4(v.x()), round4(v.y()), round4(v.z())});
}

json vec(const std::array<double, 3>& v) {
  return json::array({v[0], v[1], v[2]});
}

double ms(Nanos n) {
  return std::chrono::duration<double, std::milli>(n).count();
}

// At most kViewPathPoints points of the VC's path, evenly over its duration.
json vc_path(const formation::VcTrajectory& trajectory) {
  json path = json::array();
  const double d = trajectory.duration();
  const std::size_t n = d > 0.0 ? kViewPathPoints : 1;
  for (std::size_t k = 0; k < n; ++k) {
    const double tau = n > 1 ? d * static_cast<double>(k) / static_cast<double>(n - 1) : 0.0;
    path.push_back(finite_vec(trajectory.sample(tau).position));
  }
  return path;
}

json pad_json(const config::DroneConfig& d) {
  return d.landing_pad ? finite_vec(*d.landing_pad) : json(nullptr);
}

}  // namespace

json arena_json(const formation::ArenaSpec& arena) {
  json obstacles = json::array();
  for (const auto& o : arena.obstacles) {
    json j{{"name", o.name},
           {"kind", std::string(formation::to_string(o.kind))},
           {"min", finite_vec(o.min)},
           {"max", finite_vec(o.max)}};
    if (o.kind == formation::ObstacleKind::cylinder) {
      j["center"] = {round4(o.center.x()), round4(o.center.y())};
      j["radius"] = round4(o.radius);
    }
    obstacles.push_back(std::move(j));
  }
  json polygon = json::array();
  for (const auto& p : arena.polygon) polygon.push_back({round4(p.x()), round4(p.y())});
  return {{"min", finite_vec(arena.min)},  {"max", finite_vec(arena.max)},
          {"polygon", std::move(polygon)}, {"margin", arena.margin},
          {"default", arena.is_default},   {"obstacles", std::move(obstacles)}};
}

json Station::view_scene() const {
  json drones = json::array();
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const auto& d = config_.drones[i];
    drones.push_back({{"name", links_[i].name},
                      {"radio", links_[i].radio},
                      {"pad", pad_json(d)},
                      {"home", finite_vec(d.initial_position)}});
  }
  const auto& trajectory = mission_.vc_clock().trajectory();
  return {{"drones", std::move(drones)},
          {"arena", arena_json(config_.arena)},
          {"vc_path", vc_path(trajectory)},
          {"d_min", config_.formation.limits.d_min},
          {"duration", trajectory.duration()}};
}

json Station::view_frame(std::uint64_t missed_ticks) const {
  const Nanos now = clock_->now();
  const double t = mission_time(now);
  const auto vc = mission_.vc(t);
  json drones = json::array();
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const auto& dl = links_[i];
    const auto st = dl.link->stats();
    json d{{"name", dl.name},
           {"ref", finite_vec(outputs_[i].reference.position)},
           {"role", to_string(mission_.role(i))},
           {"link", link_health_name(st.health)},
           {"radio", dl.radio},
           {"ack", round4(st.window.ack_rate)},
           {"lat_ms", st.latency.samples ? json(round4(ms(st.latency.p50))) : json(nullptr)}};
    const auto p = known_position(i);
    d["p"] = p ? finite_vec(*p) : json(nullptr);
    const auto v = dl.battery ? dl.battery->volts() : std::nullopt;
    d["vbat"] = v && std::isfinite(*v) ? json(round4(*v)) : json(nullptr);
    d["track"] =
        poses_ ? json(std::string(mocap::to_string(poses_->state(i, now)))) : json(nullptr);
    drones.push_back(std::move(d));
  }
  json keep_outs = json::array();
  for (const auto& k : mission_.active_keep_outs(t)) {
    if (k.shaped()) continue;  // walls and obstacles are in the scene
    const auto [a, b] = k.ends_at(t);
    keep_outs.push_back(
        {{"c", finite_vec((a + b) / 2.0)}, {"r", round4(k.radius_at(t) + (b - a).norm() / 2.0)}});
  }
  json radios = json::array();
  for (const auto& [id, r] : radios_) {
    const auto a = air_.find(id);
    radios.push_back({{"id", id},
                      {"state", crtp::to_string(r->stats().state)},
                      {"air", a != air_.end() && a->second.used ? json(round4(*a->second.used))
                                                                : json(nullptr)}});
  }
  json tick = nullptr;
  if (lateness_.count() > 0) {
    tick = {{"p50_ms", round4(ms(lateness_.percentile(0.5)))},
            {"p99_ms", round4(ms(lateness_.percentile(0.99)))},
            {"max_ms", round4(ms(lateness_.max()))},
            {"missed", missed_ticks}};
  }
  return {{"t", round4(t)},
          {"state", to_string(mission_.state())},
          {"vc", {{"p", finite_vec(vc.position)}, {"yaw", round4(formation::rad2deg(vc.yaw))}}},
          {"drones", std::move(drones)},
          {"keep_outs", std::move(keep_outs)},
          {"tick", std::move(tick)},
          {"radios", std::move(radios)},
          {"min_sep", min_separation_json()},
          {"replay", nullptr}};
}

json replay_scene(const Recording& recording, const config::FlightConfig* config) {
  json drones = json::array();
  for (const auto& name : recording.drones) {
    json d{{"name", name}, {"radio", nullptr}, {"pad", nullptr}, {"home", nullptr}};
    if (config) {
      for (const auto& c : config->drones) {
        if (c.name != name) continue;
        d["pad"] = pad_json(c);
        d["home"] = finite_vec(c.initial_position);
      }
    }
    drones.push_back(std::move(d));
  }
  json path = json::array();
  const std::size_t n = recording.ticks.size();
  const std::size_t step = n > kViewPathPoints ? (n + kViewPathPoints - 1) / kViewPathPoints : 1;
  for (std::size_t k = 0; k < n; k += step) path.push_back(vec(recording.ticks[k].vc));
  return {{"drones", std::move(drones)},
          {"arena", config ? arena_json(config->arena) : json(nullptr)},
          {"vc_path", std::move(path)},
          {"d_min", config ? json(config->formation.limits.d_min) : json(nullptr)},
          {"duration", recording.duration()}};
}

json replay_frame(const Recording& recording, const RecordedTick& tick) {
  json drones = json::array();
  for (const auto& d : tick.drones) {
    drones.push_back({{"name", recording.drones[d.drone]},
                      {"p", d.position ? vec(*d.position) : json(nullptr)},
                      {"ref", vec(d.reference)},
                      {"role", recording.labels[d.role]},
                      {"link", recording.labels[d.link]},
                      {"radio", nullptr},
                      {"ack", nullptr},
                      {"lat_ms", nullptr},
                      {"vbat", d.vbat ? json(*d.vbat) : json(nullptr)},
                      {"track", nullptr}});
  }
  return {{"t", tick.t},
          {"state", recording.labels[tick.state]},
          {"vc", {{"p", vec(tick.vc)}, {"yaw", tick.vc_yaw * 180.0 / M_PI}}},
          {"drones", std::move(drones)},
          {"keep_outs", json::array()},
          {"tick", nullptr},
          {"radios", json::array()},
          {"min_sep", nullptr},
          {"replay", nullptr}};
}

}  // namespace flockd::daemon
