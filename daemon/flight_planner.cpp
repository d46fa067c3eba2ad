#include "daemon/flight_planner.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

namespace flockd::daemon {

using formation::Reference;

formation::FlightPlanSpec plan_spec_from(const config::FlightConfig& c) {
  formation::FlightPlanSpec s;
  for (const auto& d : c.drones) {
    s.initial_positions.push_back(d.initial_position);
    s.initial_yaws.push_back(d.initial_yaw);
  }
  s.shape = c.formation.shape;
  s.limits = c.formation.limits;
  s.trajectory = c.trajectory;
  s.transition = c.mission.transition;
  s.takeoff_height = c.mission.takeoff_height;
  s.takeoff_speed = c.mission.takeoff_speed;
  s.land_speed = c.mission.land_speed;
  s.landing = c.mission.landing;
  for (const auto& o : c.arena.obstacles) {
    s.obstacles.push_back(formation::KeepOut::around(o, c.arena.margin));
  }
  if (!c.arena.is_default) s.obstacles.push_back(formation::KeepOut::outside(c.arena));
  if (s.landing == formation::LandingMode::pads) {
    for (const auto& d : c.drones)
      s.landing_pads.push_back(d.landing_pad.value_or(d.initial_position));
  }
  return s;
}

Result<PlannedFlight> plan_flight(const config::FlightConfig& config) {
  auto plan = formation::FlightPlan::build(plan_spec_from(config));
  if (!plan) return unexpected(plan.error());
  const double step = 1.0 / config.stream.rate_hz;
  auto report = formation::analyse(*plan, config.formation.limits.d_min, step);
  auto outside = formation::first_arena_violation(*plan, config.arena, step);
  if (outside) {
    report.feasible = false;
    report.reason = "leaves the arena: " + describe_arena_violation(config, *outside);
  }
  auto column = formation::column_exposure(*plan, config.health.lost_after_s,
                                           config.mission.keep_out_radius, 0.05);
  return PlannedFlight{std::move(*plan), std::move(report), std::move(outside), column};
}

std::string describe_column_exposure(const config::FlightConfig& config,
                                     const formation::ColumnExposure& e) {
  const auto name = [&](std::size_t i) {
    return i < config.drones.size() ? config.drones[i].name : std::to_string(i);
  };
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%s trails %s by %.2f m at %.2f m/s (t = %.2f s, %.2f m aside): a loss of %s is "
                "declared after %s has flown %.2f m; trail by more than %.2f m (speed x "
                "health.lost_after_s + mission.keep_out_radius), fly abreast, slower, or detect "
                "sooner",
                name(e.follower).c_str(), name(e.leader).c_str(), e.gap, e.speed, e.t, e.lateral,
                name(e.leader).c_str(), name(e.follower).c_str(),
                e.speed * config.health.lost_after_s, e.needed);
  return buf;
}

std::string describe_arena_violation(const config::FlightConfig& config,
                                     const formation::ArenaViolation& v) {
  const std::string name =
      v.drone < config.drones.size() ? config.drones[v.drone].name : std::to_string(v.drone);
  return formation::describe(v, name, config.arena.margin);
}

std::string describe_arena(const formation::ArenaSpec& a) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "[%g, %g, %g] to [%g, %g, %g], margin %g m", a.min.x(), a.min.y(),
                a.min.z(), a.max.x(), a.max.y(), a.max.z(), a.margin);
  std::string out = std::string("the arena: ") + buf;
  if (!a.polygon.empty()) out += ", a polygon of " + std::to_string(a.polygon.size()) + " corners";
  out += ", " + std::to_string(a.obstacles.size()) + " obstacle" +
         (a.obstacles.size() == 1 ? "" : "s");
  if (a.is_default) out += " (the default, sized from the flight: the config has no arena)";
  return out;
}

namespace {

template <class... Args>
void line(std::ostream& out, const char* fmt, Args... args) {
  if constexpr (sizeof...(Args) == 0) {
    out << fmt << '\n';
  } else {
    char buf[512];
    std::snprintf(buf, sizeof buf, fmt, args...);
    out << buf << '\n';
  }
}

}  // namespace

void print_summary(std::ostream& out, const config::FlightConfig& c, const PlannedFlight& f) {
  const auto& p = f.plan;
  const auto& r = f.report;
  line(out, "flight plan: %zu drones, %s formation, %s setpoints at %.0f Hz (%s)", c.drones.size(),
       std::string(to_string(c.formation.shape.kind)).c_str(),
       std::string(config::to_string(c.stream.setpoint)).c_str(), c.stream.rate_hz,
       c.source.c_str());
  line(out, "  take-off   %7.2f s", 0.0);
  line(out, "  assemble   %7.2f s  (%s, %.2f s)", p.t_assemble(),
       std::string(to_string(p.assembly().strategy())).c_str(), p.assembly().duration());
  line(out, "  fly        %7.2f s  (VC trajectory %.2f s, %zu segments)", p.t_fly(),
       p.trajectory().duration(), p.trajectory().segments().size());
  line(out, "  land       %7.2f s  (%s)", p.t_land(), p.landing_summary().c_str());
  for (const auto& l : p.landings()) {
    for (const auto& note : l.notes()) line(out, "    not %s", note.c_str());
  }
  line(out, "  end        %7.2f s", p.duration());
  line(out, "%s", describe_arena(c.arena).c_str());
  line(out, "duration %.2f s", p.duration());
  line(out, "  %-12s %12s %14s %s", "drone", "peak speed", "peak accel", "slot (VC frame)");
  for (std::size_t i = 0; i < c.drones.size(); ++i) {
    const auto& slot = p.slots()[i].offset;
    line(out, "  %-12s %8.3f m/s %9.3f m/s^2 (%.2f, %.2f, %.2f)", c.drones[i].name.c_str(),
         r.peak_speed[i], r.peak_accel[i], slot.x(), slot.y(), slot.z());
  }
  if (c.drones.size() >= 2) {
    line(out, "minimum pair separation %.3f m (%s-%s at t = %.2f s; d_min %.3f m)",
         r.min_separation, c.drones[static_cast<std::size_t>(r.min_pair_i)].name.c_str(),
         c.drones[static_cast<std::size_t>(r.min_pair_j)].name.c_str(), r.min_separation_t,
         c.formation.limits.d_min);
  }
  if (f.column_exposure) {
    line(out, "warning: a loss ahead may not be avoidable: %s",
         describe_column_exposure(c, *f.column_exposure).c_str());
  }
  if (r.feasible) {
    line(out, "feasible: yes");
  } else {
    line(out, "feasible: no: %s", r.reason.c_str());
  }
}

std::size_t write_csv(std::ostream& out, const config::FlightConfig& c,
                      const formation::FlightPlan& plan) {
  out << "t,drone,x,y,z,yaw,vx,vy,vz,ax,ay,az\n";
  const std::size_t n = plan.drones();
  std::vector<Reference> refs(n);
  const double dt = 1.0 / c.stream.rate_hz;
  const auto ticks = static_cast<std::size_t>(std::ceil(plan.duration() / dt - 1e-9));
  std::size_t rows = 0;
  char buf[320];
  for (std::size_t k = 0; k <= ticks; ++k) {
    const double t = std::min(plan.duration(), static_cast<double>(k) * dt);
    plan.sample(t, refs);
    for (std::size_t i = 0; i < n; ++i) {
      const Reference& r = refs[i];
      std::snprintf(buf, sizeof buf, "%.4f,%s,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n",
                    t, c.drones[i].name.c_str(), r.position.x(), r.position.y(), r.position.z(),
                    r.yaw, r.velocity.x(), r.velocity.y(), r.velocity.z(), r.acceleration.x(),
                    r.acceleration.y(), r.acceleration.z());
      out << buf;
      ++rows;
    }
  }
  return rows;
}

}  // namespace flockd::daemon
