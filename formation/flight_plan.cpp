#include "formation/flight_plan.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "formation/hermite.hpp"

namespace flockd::formation {

std::string_view to_string(FlightPhase p) {
  switch (p) {
    case FlightPhase::takeoff:
      return "takeoff";
    case FlightPhase::assemble:
      return "assemble";
    case FlightPhase::fly:
      return "fly";
    case FlightPhase::land:
      return "land";
    case FlightPhase::done:
      return "done";
  }
  return "?";
}

namespace {

// A rest-to-rest vertical move of `height` whose peak speed is `speed`.
double vertical_duration(double height, double speed) {
  return std::max(0.5, kQuinticPeakSpeed * std::abs(height) / speed);
}

void vertical(double t, double duration, double z0, double z1, double& z, double& vz, double& az,
              double& jz) {
  const double u = std::clamp(t / duration, 0.0, 1.0);
  Hermite5(u).eval(z0, 0.0, 0.0, z1, 0.0, 0.0, duration, z, vz, az, jz);
  if (t <= 0.0 || t >= duration) jz = 0.0;  // at rest outside the move
}

std::string format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

double horizontal_distance(const Vec3& a, const Vec3& b) {
  return (a.head<2>() - b.head<2>()).norm();
}

// Distance from q to the segment [a, b].
double distance_to_segment(const Vec3& q, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double h = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (q - a - h * ab).norm();
}

// The closest pair of points horizontally; the error when it is closer than d_min.
Result<double> check_footprints(const std::vector<Vec3>& p, double d_min, const char* what) {
  double closest = std::numeric_limits<double>::infinity();
  std::size_t ci = 0, cj = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const double d = horizontal_distance(p[i], p[j]);
      if (d < closest) {
        closest = d;
        ci = i;
        cj = j;
      }
    }
  }
  if (closest < d_min - 1e-9) {
    return unexpected(
        format("%s of drones %zu and %zu are %.3f m apart horizontally, below d_min "
               "%.3f m",
               what, ci, cj, closest, d_min));
  }
  return closest;
}

// Every descent (of the drones that land) against the keep-outs still in force when it
// begins; `holding` are the drones that do not land, where they wait.
Result<void> check_descents(const std::vector<LandingDescent>& descents,
                            const std::vector<bool>& lands, const std::vector<KeepOut>& keep_outs,
                            const std::vector<std::pair<std::size_t, Vec3>>& holding,
                            double d_min) {
  for (std::size_t i = 0; i < descents.size(); ++i) {
    if (!lands[i]) continue;
    const LandingDescent& d = descents[i];
    for (const auto& [j, p] : holding) {
      const double apart = distance_to_segment(p, d.top, d.pad);
      if (apart < d_min - 1e-9) {
        return unexpected(
            format("drone %zu would descend %.3f m from drone %zu, which waits "
                   "there (d_min %.3f m)",
                   i, apart, j, d_min));
      }
    }
    for (std::size_t k = 0; k < keep_outs.size(); ++k) {
      const KeepOut& ko = keep_outs[k];
      if (ko.until <= d.t0) continue;
      double clearance = distance_to_segment(ko.center, d.top, d.pad) - ko.radius;
      if (ko.shaped()) {
        // Straight down: the column's closest point to the obstacle, every centimetre.
        clearance = std::numeric_limits<double>::infinity();
        const double h = d.top.z() - d.pad.z();
        const int steps = std::max(1, static_cast<int>(std::ceil(std::abs(h) / 0.01)));
        for (int s = 0; s <= steps; ++s) {
          const Vec3 p = d.pad + (d.top - d.pad) * (static_cast<double>(s) / steps);
          clearance = std::min(clearance, ko.clearance(p, d.t0));
        }
      } else if (ko.drifts()) {
        // A drift moves: where the descent is at each instant (every 20 ms).
        clearance = std::numeric_limits<double>::infinity();
        for (double t = d.t0; t <= std::min(ko.until, d.t0 + d.duration) + 0.02; t += 0.02) {
          double z = 0.0, vz = 0.0, az = 0.0, jz = 0.0;
          vertical(t - d.t0, d.duration, d.top.z(), d.pad.z(), z, vz, az, jz);
          clearance = std::min(clearance, ko.clearance(Vec3(d.top.x(), d.top.y(), z), t));
        }
      }
      if (clearance < 0.0) {
        return unexpected(
            format("drone %zu would descend %.3f m inside keep-out %zu at (%.2f, "
                   "%.2f, %.2f)",
                   i, -clearance, k, ko.center.x(), ko.center.y(), ko.center.z()));
      }
    }
  }
  return {};
}

LandingDescent descent(double t0, const Vec3& top, const Vec3& pad, double yaw, double speed) {
  LandingDescent d;
  d.t0 = t0;
  d.top = top;
  d.pad = pad;
  d.yaw = yaw;
  d.duration = vertical_duration(top.z() - pad.z(), speed);
  return d;
}

bool at_rest(const SlotState& s) {
  return s.velocity.squaredNorm() < 1e-12 && s.acceleration.squaredNorm() < 1e-12;
}

}  // namespace

std::string_view to_string(LandingMode m) {
  switch (m) {
    case LandingMode::home:
      return "home";
    case LandingMode::in_place:
      return "in_place";
    case LandingMode::pads:
      return "pads";
  }
  return "?";
}

std::optional<LandingMode> landing_mode_from_string(std::string_view s) {
  for (auto m : {LandingMode::home, LandingMode::in_place, LandingMode::pads}) {
    if (to_string(m) == s) return m;
  }
  return std::nullopt;
}

std::string LandingPlan::summary() const {
  double longest = 0.0;
  std::size_t landing = 0;
  for (std::size_t i = 0; i < descents_.size(); ++i) {
    if (!lands_[i]) continue;
    longest = std::max(longest, descents_[i].duration);
    ++landing;
  }
  std::string s(to_string(mode_));
  if (!complete()) s += format(", %zu of %zu drones (%s)", landing, lands_.size(), how_.c_str());
  if (has_transfer_) {
    s += format(": to the pads in %.2f s (%s%s%s), then down in %.2f s", t_descent_ - t_start_,
                complete() && !how_.empty() ? how_.c_str() : "",
                complete() && !how_.empty() ? ", " : "",
                std::string(to_string(transfer_.strategy())).c_str(), longest);
  } else {
    s += format(": straight down in %.2f s", longest);
  }
  return s;
}

Reference LandingPlan::sample(std::size_t i, double t) const {
  if (has_transfer_ && (t < t_descent_ || !lands_[i])) {
    return reference_for(vc_, transfer_.sample(i, t));
  }
  const LandingDescent& d = descents_[i];
  Reference r;
  r.position = d.top;
  r.yaw = d.yaw;
  if (!lands_[i]) return r;  // in place, waiting for a later plan
  const double u = std::clamp((t - d.t0) / d.duration, 0.0, 1.0);
  Hermite5(u).eval(d.top.z(), 0.0, 0.0, d.pad.z(), 0.0, 0.0, d.duration, r.position.z(),
                   r.velocity.z(), r.acceleration.z(), r.jerk.z());
  if (u <= 0.0 || u >= 1.0) r.jerk.z() = 0.0;  // at rest outside the move
  return r;
}

Result<LandingPlan> plan_landing(const LandingRequest& req) {
  const std::size_t n = req.from.size();
  if (req.pads.size() != n) {
    return unexpected(format("%zu drones but %zu pads", n, req.pads.size()));
  }
  if (!req.ground_z.empty() && req.ground_z.size() != n) {
    return unexpected(format("%zu drones but %zu ground heights", n, req.ground_z.size()));
  }
  if (!(req.land_speed > 0.0)) return unexpected(std::string("the landing speed must be > 0"));
  const Pose vc = req.vc.pose();
  const Pose to_vc = vc.inverse();
  const auto yaw_of = [&](std::size_t i) { return wrap_angle(req.vc.yaw + req.from[i].yaw); };
  std::vector<Vec3> where(n);  // world, now
  for (std::size_t i = 0; i < n; ++i) where[i] = vc * req.from[i].offset;

  LandingPlan base;
  base.vc_ = req.vc;
  base.vc_.velocity.setZero();
  base.vc_.acceleration.setZero();
  base.vc_.yaw_rate = 0.0;
  base.vc_.yaw_accel = 0.0;
  base.t_start_ = base.t_descent_ = base.t_end_ = req.t_start;
  base.lands_.assign(n, true);
  // The pads the drones go to. When no landing is safe otherwise, a pad that is taken (a
  // lost drone fell there) is moved to the nearest free spot (to_pads with free_spots).
  std::vector<Vec3> pads = req.pads;
  bool free_spots = false;

  // Straight down from where every drone is.
  const auto in_place = [&]() -> Result<LandingPlan> {
    LandingPlan plan = base;
    plan.mode_ = LandingMode::in_place;
    for (std::size_t i = 0; i < n; ++i) {
      if (!at_rest(req.from[i])) return unexpected(format("drone %zu is still moving", i));
    }
    auto closest = check_footprints(where, req.d_min, "the footprints");
    if (!closest) return unexpected(closest.error());
    for (std::size_t i = 0; i < n; ++i) {
      const double ground = req.ground_z.empty() ? req.pads[i].z() : req.ground_z[i];
      const Vec3 pad(where[i].x(), where[i].y(), ground);
      plan.descents_.push_back(descent(req.t_start, where[i], pad, yaw_of(i), req.land_speed));
      plan.t_end_ = std::max(plan.t_end_, req.t_start + plan.descents_.back().duration);
    }
    if (auto ok = check_descents(plan.descents_, plan.lands_, req.keep_outs, {}, req.d_min); !ok) {
      return unexpected(ok.error());
    }
    plan.min_separation_ = n < 2 ? 0.0 : *closest;
    return plan;
  };

  // A transition of every drone to its own point (world frame), from `from` at t0.
  const auto leg = [&](const std::vector<SlotState>& from, const std::vector<Vec3>& to,
                       double t0) -> Result<Transition> {
    TransitionRequest tr;
    tr.from = from;
    tr.d_min = req.d_min;
    tr.keep_outs = req.keep_outs;
    tr.t_start = t0;
    tr.keep_assignment = true;
    tr.vc_at_rest = true;
    tr.vc_at = [v = base.vc_](double) { return v; };
    tr.floor = std::numeric_limits<double>::infinity();
    double farthest = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      Slot sl;
      sl.offset = to_vc * to[i];
      sl.yaw = from[i].yaw;  // lands facing the way it flew
      tr.to.push_back(sl);
      tr.floor = std::min(tr.floor, sl.offset.z());
      farthest = std::max(farthest, (sl.offset - from[i].offset).norm());
    }
    if (n == 0) tr.floor = -std::numeric_limits<double>::infinity();
    // A landing has nothing better to do than take as long as it needs: room for moving
    // the drones one at a time.
    TransitionLimits lim = req.limits;
    const double one =
        std::max({lim.min_duration, kQuinticPeakSpeed * farthest / lim.max_relative_speed,
                  std::sqrt(kQuinticPeakAccel * farthest / lim.max_relative_accel)});
    lim.max_duration =
        std::max(lim.max_duration, static_cast<double>(n + 1) * (one + lim.min_duration) + 1.0);
    return plan_transition(tr, lim);
  };

  // The transfer's plan: `tops` (world) where the descents of the drones in `lands` begin.
  const auto finish = [&](LandingMode mode, Transition transfer, const std::vector<Vec3>& tops,
                          const std::vector<bool>& lands, std::string how,
                          double pads_apart) -> Result<LandingPlan> {
    LandingPlan plan = base;
    plan.mode_ = mode;
    plan.how_ = std::move(how);
    plan.lands_ = lands;
    plan.has_transfer_ = true;
    plan.transfer_ = std::move(transfer);
    plan.t_descent_ = plan.t_end_ = plan.transfer_.t_end();
    std::vector<std::pair<std::size_t, Vec3>> holding;
    for (std::size_t i = 0; i < n; ++i) {
      if (!lands[i]) {
        LandingDescent hold;
        hold.t0 = plan.t_descent_;
        hold.top = hold.pad = vc * plan.transfer_.targets()[i].offset;
        hold.yaw = yaw_of(i);
        plan.descents_.push_back(hold);
        holding.emplace_back(i, hold.top);
        continue;
      }
      plan.descents_.push_back(
          descent(plan.t_descent_, tops[i], pads[i], yaw_of(i), req.land_speed));
      plan.t_end_ = std::max(plan.t_end_, plan.t_descent_ + plan.descents_.back().duration);
    }
    if (auto ok = check_descents(plan.descents_, lands, req.keep_outs, holding, req.d_min); !ok) {
      return unexpected(ok.error());
    }
    plan.min_separation_ = n < 2 ? 0.0 : std::min(plan.transfer_.min_separation(), pads_apart);
    return plan;
  };

  // To the pads: all at once straight to approach_height above them; else level with
  // where they fly (over the keep-outs, if any) and then down; else the lowest layer
  // first; else one at a time; the others holding (a later plan lands them). A drone whose
  // pad is taken (a drone on the ground there, a fall) holds too: a later plan lands it
  // elsewhere (in place) once the others are down.
  const auto to_pads = [&](LandingMode mode) -> Result<LandingPlan> {
    auto closest = check_footprints(pads, req.d_min, "the pads");
    if (!closest) return unexpected(closest.error());
    std::vector<std::string> why;
    std::vector<Vec3> tops(n);
    for (std::size_t i = 0; i < n; ++i) tops[i] = pads[i] + Vec3(0.0, 0.0, req.approach_height);

    std::vector<bool> movable(n, true);
    std::size_t movers = n;
    std::string taken, moved;
    const auto clear_descent = [&](const Vec3& pad) {
      const LandingDescent d =
          descent(0.0, pad + Vec3(0.0, 0.0, req.approach_height), pad, 0.0, req.land_speed);
      return check_descents({d}, {true}, req.keep_outs, {}, req.d_min);
    };
    // The nearest spot on drone i's pad's ground, every d_min / 2 out to 5 m on 16
    // bearings, whose descent is clear and that is 1.5 d_min from every other pad (d_min is
    // the plan's floor, not what drones tracking it keep): were it left holding, a stacked
    // formation (whose footprints coincide) could never land in place, and would hover
    // until its batteries die.
    const auto free_spot = [&](std::size_t i) -> std::optional<Vec3> {
      for (double r = 0.5 * req.d_min; r <= 5.0; r += 0.5 * req.d_min) {
        for (int b = 0; b < 16; ++b) {
          const double a = 2.0 * kPi * b / 16.0;
          const Vec3 c = pads[i] + r * Vec3(std::cos(a), std::sin(a), 0.0);
          bool apart = true;
          for (std::size_t k = 0; k < n && apart; ++k) {
            apart = k == i || (c - pads[k]).head<2>().norm() >= 1.5 * req.d_min;
          }
          if (apart && clear_descent(c)) return c;
        }
      }
      return std::nullopt;
    };
    for (std::size_t i = 0; i < n; ++i) {
      auto ok = clear_descent(pads[i]);
      if (ok) continue;
      if (const auto spot = free_spots ? free_spot(i) : std::nullopt) {
        // (the check saw one descent: its "drone 0" is drone i)
        std::string reason = ok.error();
        if (reason.starts_with("drone 0 ")) reason.erase(0, 8);
        moved += format("%sdrone %zu's pad is taken (it %s): it lands at (%.2f, %.2f) instead",
                        moved.empty() ? "" : "; ", i, reason.c_str(), spot->x(), spot->y());
        pads[i] = *spot;
        tops[i] = pads[i] + Vec3(0.0, 0.0, req.approach_height);
        continue;
      }
      movable[i] = false;
      --movers;
      if (taken.empty()) taken = format("the pad of drone %zu is taken: ", i) + ok.error();
    }
    if (!moved.empty()) closest = check_footprints(pads, req.d_min, "the pads");
    if (movers == 0) return unexpected(taken);
    const bool some = movers < n;
    const auto named = [&](const std::string& how) {
      std::string out = some ? (how.empty() ? std::string("the others: their pads are taken")
                                            : how + "; the others: their pads are taken")
                             : how;
      if (!moved.empty()) out += (out.empty() ? "" : "; ") + moved;
      return out;
    };
    // `to` for the movers, where they are for the others.
    const auto only_movers = [&](const std::vector<Vec3>& to) {
      std::vector<Vec3> out = where;
      for (std::size_t i = 0; i < n; ++i) {
        if (movable[i]) out[i] = to[i];
      }
      return out;
    };
    // Two legs, the second from where the first ends.
    const auto two_legs = [&](const std::vector<Vec3>& a,
                              const std::vector<Vec3>& b) -> Result<Transition> {
      auto first_leg = leg(req.from, a, req.t_start);
      if (!first_leg) return unexpected(first_leg.error());
      std::vector<SlotState> at(n);
      for (std::size_t i = 0; i < n; ++i) at[i] = SlotState::at_rest(first_leg->targets()[i]);
      auto second_leg = leg(at, b, first_leg->t_end());
      if (!second_leg) return unexpected(second_leg.error());
      return chain(std::move(*first_leg), *second_leg);
    };
    const auto attempt = [&](Result<Transition> transfer, const std::vector<Vec3>& top,
                             const std::vector<bool>& lands,
                             const std::string& how) -> std::optional<LandingPlan> {
      if (transfer) {
        auto plan = finish(mode, std::move(*transfer), top, lands, named(how), *closest);
        if (plan) return std::move(*plan);
        why.push_back((how.empty() ? std::string("at once") : how) + ": " + plan.error());
      } else {
        why.push_back((how.empty() ? std::string("at once") : how) + ": " + transfer.error());
      }
      return std::nullopt;
    };

    // At once.
    if (auto plan = attempt(leg(req.from, only_movers(tops), req.t_start), tops, movable, "")) {
      return std::move(*plan);
    }

    // Level: every drone keeps its height (layers stay apart), lifted as one above every
    // keep-out, crosses to above its pad and descends from there.
    {
      double clear = -std::numeric_limits<double>::infinity();
      for (const auto& k : req.keep_outs) {
        // Obstacles are not flown over (a pillar reaches the ceiling): the checks keep clear.
        if (!k.shaped()) clear = std::max(clear, k.center.z() + k.radius + 0.05);
      }
      double lowest = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < n; ++i) {
        if (movable[i]) lowest = std::min(lowest, where[i].z());
      }
      const double lift = std::max(0.0, clear - lowest);
      std::vector<Vec3> up = where, level = tops;
      for (std::size_t i = 0; i < n; ++i) {
        up[i].z() += lift;
        level[i] = Vec3(pads[i].x(), pads[i].y(), up[i].z());
      }
      const std::string how = lift > 0.0 ? format("over the keep-outs, %.2f m up", lift) : "level";
      auto transfer = lift > 0.0 ? two_legs(only_movers(up), only_movers(level))
                                 : leg(req.from, only_movers(level), req.t_start);
      if (auto plan = attempt(std::move(transfer), level, movable, how)) return std::move(*plan);
    }

    // The lowest layer first: its drones (down to approach_height as they are, away from
    // the layers above, then across: their crossings the planner's in a plane of their
    // own; else straight), the others holding still where they are.
    double lowest = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < n; ++i) {
      if (movable[i]) lowest = std::min(lowest, where[i].z());
    }
    std::vector<bool> first(n, false);
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      first[i] = movable[i] && where[i].z() < lowest + 0.5 * req.d_min;
      count += first[i];
    }
    if (count > 0 && count < movers) {
      std::vector<Vec3> down = where, to = where;
      for (std::size_t i = 0; i < n; ++i) {
        if (!first[i]) continue;
        down[i].z() = tops[i].z();
        to[i] = tops[i];
      }
      auto transfer = two_legs(down, to);
      if (!transfer) {
        const std::string low_why = transfer.error();
        transfer = leg(req.from, to, req.t_start);
        if (!transfer) {
          transfer =
              unexpected("down, then across: " + low_why + "; straight: " + transfer.error());
        }
      }
      if (auto plan = attempt(std::move(transfer), tops, first, "the lowest layer first")) {
        return std::move(*plan);
      }
    }

    // One at a time, the lowest first (the first with a clear way): down (or up) to
    // approach_height where it is, across to above its pad, down; else up over everybody,
    // across, down. The others hold still.
    if (movers > 1) {
      std::vector<std::size_t> order;
      for (std::size_t i = 0; i < n; ++i) {
        if (movable[i]) order.push_back(i);
      }
      std::stable_sort(order.begin(), order.end(),
                       [&](std::size_t a, std::size_t b) { return where[a].z() < where[b].z(); });
      double over = -std::numeric_limits<double>::infinity();
      for (const auto& w : where) over = std::max(over, w.z() + req.d_min + 0.05);
      for (const auto& k : req.keep_outs) {
        if (!k.shaped()) over = std::max(over, k.center.z() + k.radius + 0.05);
      }
      const std::size_t tried = why.size();
      for (const std::size_t c : order) {
        std::vector<bool> only(n, false);
        only[c] = true;
        for (const double z : {tops[c].z(), over}) {
          std::vector<Vec3> lane = where, across = where, top = tops;
          lane[c].z() = z;
          across[c] = Vec3(pads[c].x(), pads[c].y(), z);
          top[c] = across[c];
          if (auto plan = attempt(two_legs(lane, across), top, only, "one at a time")) {
            return std::move(*plan);
          }
        }
      }
      why.resize(tried + 1);  // the first drone's reason says enough
    }
    std::string all_why = some ? taken + "; " : std::string();
    for (std::size_t k = 0; k < why.size(); ++k) all_why += (k ? "; " : "") + why[k];
    return unexpected(all_why);
  };

  std::vector<LandingMode> order;
  switch (req.mode) {
    case LandingMode::in_place:
      order = {LandingMode::in_place, LandingMode::home};
      break;
    case LandingMode::home:
    case LandingMode::pads:
      order = {req.mode, LandingMode::in_place};
      break;
  }
  std::vector<std::string> notes;
  for (const LandingMode m : order) {
    auto plan = m == LandingMode::in_place ? in_place() : to_pads(m);
    if (plan) {
      plan->notes_ = std::move(notes);
      return plan;
    }
    notes.push_back(std::string(to_string(m)) + ": " + plan.error());
  }
  // Last: to pads moved off the ones that are taken.
  free_spots = true;
  const LandingMode last = req.mode == LandingMode::in_place ? LandingMode::home : req.mode;
  if (auto plan = to_pads(last)) {
    plan->notes_ = std::move(notes);
    return plan;
  } else {
    notes.push_back(std::string(to_string(last)) + " beside the taken pads: " + plan.error());
  }
  std::string why;
  for (const auto& note : notes) why += (why.empty() ? "" : "; ") + note;
  return unexpected("no safe landing: " + why);
}

Result<FlightPlan> FlightPlan::build(const FlightPlanSpec& spec) {
  const std::size_t n = spec.initial_positions.size();
  if (n == 0) return unexpected(std::string("no drones"));
  if (!(spec.takeoff_speed > 0.0) || !(spec.land_speed > 0.0)) {
    return unexpected(std::string("take-off and landing speeds must be > 0"));
  }
  if (spec.landing == LandingMode::pads && spec.landing_pads.size() != n) {
    return unexpected(
        format("landing: %zu drones but %zu landing pads", n, spec.landing_pads.size()));
  }
  FlightPlan plan;
  plan.initial_ = spec.initial_positions;
  plan.initial_yaw_ = spec.initial_yaws;
  plan.initial_yaw_.resize(n, 0.0);
  plan.takeoff_height_ = spec.takeoff_height;

  auto traj = VcTrajectory::build(spec.trajectory);
  if (!traj) return unexpected("trajectory: " + traj.error());
  plan.trajectory_ = std::move(*traj);

  const FormationShape shape(spec.shape, spec.limits);
  auto slots = shape.slots(n);
  if (!slots) return unexpected("formation: " + slots.error().message);

  plan.t_assemble_ = vertical_duration(spec.takeoff_height, spec.takeoff_speed);

  // Setup phase: from the hover points above the initial positions to the slots around the
  // VC's start pose, which waits there.
  const VcState start = plan.trajectory_.sample(0.0);
  const Pose to_vc = start.pose().inverse();
  TransitionRequest req;
  req.d_min = spec.limits.d_min;
  req.t_start = plan.t_assemble_;
  req.to = *slots;
  req.keep_outs = spec.obstacles;
  if (!req.keep_outs.empty()) req.vc_at = [start](double) { return start; };
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 hover = spec.initial_positions[i] + Vec3(0, 0, spec.takeoff_height);
    SlotState s;
    s.offset = to_vc * hover;
    s.yaw = wrap_angle(plan.initial_yaw_[i] - start.yaw);
    req.from.push_back(s);
  }
  // The setup phase is not urgent: it moves no faster than the VC itself may.
  TransitionLimits gentle = spec.transition;
  gentle.max_relative_speed = std::min(gentle.max_relative_speed, spec.trajectory.limits.max_speed);
  gentle.max_relative_accel = std::min(gentle.max_relative_accel, spec.trajectory.limits.max_accel);
  auto assembly = plan_transition(req, gentle);
  if (!assembly) return unexpected("assembly: " + assembly.error());
  plan.assembly_ = std::move(*assembly);
  plan.slots_ = plan.assembly_.targets();
  for (const auto& slot : plan.slots_) plan.slot_states_.push_back(SlotState::at_rest(slot));

  plan.t_fly_ = plan.assembly_.t_end();
  plan.t_land_ = plan.t_fly_ + plan.trajectory_.duration();

  // Landing, as the mission lands (the same planner, the setup phase's limits): the VC at
  // rest at the end of its trajectory, every drone from its slot to its pad. A plan that
  // lands only some (the lowest layer first) is followed by one for the others, from where
  // it left them, the landed ones on the ground in their way.
  const VcState end = plan.trajectory_.sample(plan.trajectory_.duration());
  std::vector<std::size_t> flying(n);
  for (std::size_t i = 0; i < n; ++i) flying[i] = i;
  std::vector<SlotState> from = plan.slot_states_;
  std::vector<KeepOut> landed = spec.obstacles;
  plan.pad_.resize(n);
  plan.pad_yaw_.resize(n);
  double t = plan.t_land_;
  LandingMode mode = spec.landing;  // after a fallback, the rest land as the first did
  while (!flying.empty()) {
    LandingRequest land;
    land.vc = end;
    land.from = from;
    land.mode = mode;
    for (std::size_t i : flying) {
      land.pads.push_back(spec.landing == LandingMode::pads ? spec.landing_pads[i]
                                                            : spec.initial_positions[i]);
      land.ground_z.push_back(spec.initial_positions[i].z());
    }
    land.approach_height = spec.takeoff_height;
    land.land_speed = spec.land_speed;
    land.d_min = spec.limits.d_min;
    land.keep_outs = landed;
    land.t_start = t;
    land.limits = gentle;
    auto landing = plan_landing(land);
    if (!landing) return unexpected("landing: " + landing.error());
    std::vector<int> index(n, -1);
    std::vector<std::size_t> still;
    std::vector<SlotState> still_from;
    for (std::size_t k = 0; k < flying.size(); ++k) {
      const std::size_t i = flying[k];
      index[i] = static_cast<int>(k);
      if (landing->lands()[k]) {
        plan.pad_[i] = landing->descents()[k].pad;
        plan.pad_yaw_[i] = landing->descents()[k].yaw;
        landed.push_back(
            KeepOut{plan.pad_[i], spec.limits.d_min, std::numeric_limits<double>::infinity()});
      } else {
        still.push_back(i);
        still_from.push_back(SlotState::at_rest(landing->transfer().targets()[k]));
      }
    }
    if (still.size() == flying.size()) return unexpected(std::string("landing: no drone lands"));
    t = landing->t_end();
    mode = landing->mode();
    plan.landings_.push_back(std::move(*landing));
    plan.landing_index_.push_back(std::move(index));
    flying = std::move(still);
    from = std::move(still_from);
  }
  plan.t_end_ = t;
  return plan;
}

std::string FlightPlan::landing_summary() const {
  std::string s;
  for (const auto& l : landings_) s += (s.empty() ? "" : "; then ") + l.summary();
  return s;
}

FlightPhase FlightPlan::phase_at(double t) const {
  if (t < t_assemble_) return FlightPhase::takeoff;
  if (t < t_fly_) return FlightPhase::assemble;
  if (t < t_land_) return FlightPhase::fly;
  if (t < t_end_) return FlightPhase::land;
  return FlightPhase::done;
}

VcState FlightPlan::vc_at(double t) const {
  return trajectory_.sample(t - t_fly_);
}

void FlightPlan::sample(double t, std::span<Reference> out) const {
  const std::size_t n = initial_.size();
  switch (phase_at(t)) {
    case FlightPhase::takeoff:
      for (std::size_t i = 0; i < n; ++i) {
        Reference& r = out[i];
        r = {};
        r.position = initial_[i];
        vertical(t, t_assemble_, initial_[i].z(), initial_[i].z() + takeoff_height_, r.position.z(),
                 r.velocity.z(), r.acceleration.z(), r.jerk.z());
        r.yaw = initial_yaw_[i];
      }
      return;
    case FlightPhase::assemble: {
      const VcState vc = vc_at(t);
      for (std::size_t i = 0; i < n; ++i) out[i] = reference_for(vc, assembly_.sample(i, t));
      return;
    }
    case FlightPhase::fly: {
      const VcState vc = vc_at(t);
      // The flight phase is the one that runs every tick: the VC's rotation once per tick.
      compute_references(vc, slot_states_, out);
      return;
    }
    case FlightPhase::land:
    case FlightPhase::done: {
      // The landing plan that runs at t; drones it does not hold landed before.
      std::size_t q = 0;
      while (q + 1 < landings_.size() && t >= landings_[q].t_end()) ++q;
      for (std::size_t i = 0; i < n; ++i) {
        const int k = landing_index_[q][i];
        if (k >= 0) {
          out[i] = landings_[q].sample(static_cast<std::size_t>(k), t);
        } else {
          out[i] = {};
          out[i].position = pad_[i];
          out[i].yaw = pad_yaw_[i];
        }
      }
      return;
    }
  }
}

FlightPlanReport analyse(const FlightPlan& plan, double d_min, double step) {
  const std::size_t n = plan.drones();
  FlightPlanReport rep;
  rep.peak_speed.assign(n, 0.0);
  rep.peak_accel.assign(n, 0.0);
  rep.min_separation = std::numeric_limits<double>::infinity();
  std::vector<Reference> refs(n);
  plan.sample(0.0, refs);
  rep.min_initial_separation = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      rep.min_initial_separation =
          std::min(rep.min_initial_separation, (refs[i].position - refs[j].position).norm());
    }
  }
  const auto steps = static_cast<std::size_t>(std::ceil(plan.duration() / step));
  for (std::size_t k = 0; k <= steps; ++k) {
    const double t = std::min(plan.duration(), static_cast<double>(k) * step);
    plan.sample(t, refs);
    for (std::size_t i = 0; i < n; ++i) {
      rep.peak_speed[i] = std::max(rep.peak_speed[i], refs[i].velocity.norm());
      rep.peak_accel[i] = std::max(rep.peak_accel[i], refs[i].acceleration.norm());
      for (std::size_t j = i + 1; j < n; ++j) {
        const double d = (refs[i].position - refs[j].position).norm();
        if (d < rep.min_separation) {
          rep.min_separation = d;
          rep.min_pair_i = static_cast<int>(i);
          rep.min_pair_j = static_cast<int>(j);
          rep.min_separation_t = t;
        }
      }
    }
  }
  if (n < 2) rep.min_separation = rep.min_initial_separation = 0.0;
  // Drones placed closer than d_min on the ground cannot be blamed on the plan; the plan
  // must not bring any pair closer than d_min or than where it started.
  const double bound = std::min(d_min, rep.min_initial_separation) - 1e-6;
  rep.feasible = n < 2 || rep.min_separation >= bound;
  if (!rep.feasible) {
    rep.reason =
        format("drones %d and %d come %.3f m apart at t = %.2f s (d_min %.3f m)", rep.min_pair_i,
               rep.min_pair_j, rep.min_separation, rep.min_separation_t, d_min);
  }
  return rep;
}

Trail trail_of(const Vec3& leader, const Vec3& follower, const Vec3& ahead) {
  const Vec3 r = leader - follower;
  Trail t;
  t.gap = r.dot(ahead);
  t.lateral = (r - t.gap * ahead).norm();
  return t;
}

bool inside_column_rule(const Trail& trail, double speed, double detect_s, double keep_out_radius) {
  return trail.gap > 0.0 && trail.gap < speed * detect_s + keep_out_radius &&
         trail.lateral < keep_out_radius;
}

std::optional<ColumnExposure> column_exposure(const FlightPlan& plan, double detect_s,
                                              double keep_out_radius, double step) {
  // Below this a drone hovers: nothing flies into a lost neighbour.
  constexpr double kMoving = 0.05;  // m/s
  const std::size_t n = plan.drones();
  std::optional<ColumnExposure> worst;
  std::vector<Reference> refs(n);
  const double dt = step > 0.0 ? step : 0.05;
  for (double t = plan.t_fly(); t <= plan.t_land(); t += dt) {
    plan.sample(t, refs);
    for (std::size_t j = 0; j < n; ++j) {
      const double speed = refs[j].velocity.norm();
      if (speed < kMoving) continue;
      const Vec3 ahead = refs[j].velocity / speed;
      const double needed = speed * detect_s + keep_out_radius;
      for (std::size_t i = 0; i < n; ++i) {
        if (i == j) continue;
        const Trail tr = trail_of(refs[i].position, refs[j].position, ahead);
        if (!inside_column_rule(tr, speed, detect_s, keep_out_radius)) continue;
        if (!worst || needed - tr.gap > worst->needed - worst->gap) {
          worst = ColumnExposure{i, j, t, speed, tr.gap, tr.lateral, needed};
        }
      }
    }
  }
  return worst;
}

std::string describe(const ArenaViolation& v, std::string_view drone_name, double margin) {
  char buf[160];
  std::snprintf(buf, sizeof buf, " in %s at t = %.2f s at %s: %.3f m past ", v.phase.c_str(), v.t,
                format_point(v.point).c_str(), v.depth);
  char tail[48];
  std::snprintf(tail, sizeof tail, " (margin %g m)", margin);
  return std::string(drone_name) + buf + v.what + tail;
}

std::optional<ArenaViolation> first_arena_violation(
    const ArenaSpec& arena, std::size_t drones, double t0, double t1, double step,
    std::string_view phase, const std::function<Vec3(std::size_t, double)>& position_at) {
  // A tolerance well below the sampling's own error (3 cm at 3 m/s every 10 ms).
  constexpr double kTolerance = 1e-6;
  const auto at = [&](double t) -> std::optional<ArenaViolation> {
    for (std::size_t i = 0; i < drones; ++i) {
      const Vec3 p = position_at(i, t);
      const ArenaClearance c = arena_clearance(arena, p);
      if (c.clearance < -kTolerance) {
        return ArenaViolation{i, std::string(phase), t, p, c.what, -c.clearance};
      }
    }
    return std::nullopt;
  };
  const double dt = step > 0.0 ? step : 0.01;
  for (double t = t0; t < t1; t += dt) {
    if (auto v = at(t)) return v;
  }
  return at(t1);
}

std::optional<ArenaViolation> first_arena_violation(const FlightPlan& plan, const ArenaSpec& arena,
                                                    double step) {
  std::vector<Reference> refs(plan.drones());
  double sampled_t = -1.0;
  const auto position_at = [&](std::size_t i, double t) {
    if (t != sampled_t) {
      plan.sample(t, refs);
      sampled_t = t;
    }
    return refs[i].position;
  };
  // Phase by phase, so that a violation names the phase it is in.
  const std::pair<FlightPhase, std::pair<double, double>> phases[] = {
      {FlightPhase::takeoff, {0.0, plan.t_assemble()}},
      {FlightPhase::assemble, {plan.t_assemble(), plan.t_fly()}},
      {FlightPhase::fly, {plan.t_fly(), plan.t_land()}},
      {FlightPhase::land, {plan.t_land(), plan.duration()}}};
  for (const auto& [phase, span] : phases) {
    if (auto v = first_arena_violation(arena, plan.drones(), span.first, span.second, step,
                                       to_string(phase), position_at)) {
      return v;
    }
  }
  return std::nullopt;
}

}  // namespace flockd::formation
