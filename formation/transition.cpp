#include "formation/transition.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <set>

#include "formation/assignment.hpp"
#include "formation/hermite.hpp"

namespace flockd::formation {

std::string_view to_string(TransitionStrategy s) {
  switch (s) {
    case TransitionStrategy::direct:
      return "direct";
    case TransitionStrategy::lengthened:
      return "lengthened";
    case TransitionStrategy::vertical_staged:
      return "vertical_staged";
    case TransitionStrategy::lateral_staged:
      return "lateral_staged";
    case TransitionStrategy::make_way:
      return "make_way";
    case TransitionStrategy::sequential:
      return "sequential";
  }
  return "?";
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTol = 1e-9;
constexpr double kGravity = 9.81;            // m/s^2
constexpr double kMakeWayPairMargin = 0.05;  // m over d_min

std::string format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

SlotState blend(const SlotState& from, const Slot& to, double duration, double u) {
  SlotState out;
  if (duration <= 0.0 || u >= 1.0) {
    out = SlotState::at_rest(to);
    return out;
  }
  u = std::max(0.0, u);
  const Hermite5 h(u);
  const Vec3 zero = Vec3::Zero();
  h.eval(from.offset, from.velocity, from.acceleration, to.offset, zero, zero, duration, out.offset,
         out.velocity, out.acceleration, out.jerk);
  if (u <= 0.0) out.jerk.setZero();  // not started: the jerk begins with the move
  double yaw_acc = 0.0;
  const double yaw_to = from.yaw + wrap_angle(to.yaw - from.yaw);
  h.eval(from.yaw, from.yaw_rate, 0.0, yaw_to, 0.0, 0.0, duration, out.yaw, out.yaw_rate, yaw_acc);
  return out;
}

SlotState stage_sample(const TransitionStage& st, std::size_t i, double t) {
  const double d = st.t_end - st.t_begin;
  return blend(st.from[i], st.to[i], d, d > 0.0 ? (t - st.t_begin) / d : 1.0);
}

bool at_rest(const SlotState& s) {
  return s.velocity.squaredNorm() < 1e-12 && s.acceleration.squaredNorm() < 1e-12;
}

// Shortest duration for which every blend keeps within the relative speed and acceleration.
double stage_duration(const std::vector<SlotState>& from, const std::vector<Slot>& to,
                      const TransitionLimits& lim) {
  double dmax = 0.0;
  bool moving_start = false;
  for (std::size_t i = 0; i < from.size(); ++i) {
    dmax = std::max(dmax, (to[i].offset - from[i].offset).norm());
    moving_start = moving_start || !at_rest(from[i]);
  }
  double T = std::max({lim.min_duration, kQuinticPeakSpeed * dmax / lim.max_relative_speed,
                       std::sqrt(kQuinticPeakAccel * dmax / lim.max_relative_accel)});
  if (!moving_start) return T;
  for (; T < lim.max_duration; T *= 1.05) {
    bool ok = true;
    for (std::size_t i = 0; i < from.size() && ok; ++i) {
      for (int k = 0; k <= 64 && ok; ++k) {
        const SlotState s = blend(from[i], to[i], T, k / 64.0);
        ok = s.velocity.norm() <= lim.max_relative_speed * 1.001 &&
             s.acceleration.norm() <= lim.max_relative_accel * 1.001;
      }
    }
    if (ok) break;
  }
  return T;
}

// Closest distance of a relative vector moving on a straight line from d0 to d1; `at` gets
// the fraction of the way where it happens.
double closest_approach(const Vec3& d0, const Vec3& d1, double* at = nullptr) {
  const Vec3 delta = d1 - d0;
  const double dd = delta.squaredNorm();
  const double h = dd > 0.0 ? std::clamp(-d0.dot(delta) / dd, 0.0, 1.0) : 0.0;
  if (at) *at = h;
  return (d0 + h * delta).norm();
}

struct Violation {
  int i = -1, j = -1;  // drones (j = -1: keep-out k)
  int keep_out = -1;
  double distance = kInf;
  double t = 0.0;
};

// The safety of a plan: closest pair, closest approach to a keep-out, and which drones
// take part in any violation.
struct Safety {
  double min_separation = kInf;
  double min_clearance = kInf;
  // The closest any drone comes to a wall, the ceiling or an obstacle itself (not its
  // margin): below 0, through it.
  double min_surface = kInf;
  Violation worst_pair, worst_keep_out;
  Violation worst_ground{-1, -1, -1, kInf, 0.0};  // how far above req.ground, at worst
  std::set<std::size_t> offenders;
  bool ok() const { return offenders.empty(); }
};

void check_pairs(const TransitionStage& st, const TransitionRequest& req,
                 const TransitionLimits& lim, Safety& out) {
  const std::size_t n = st.from.size();
  // A pair that starts closer than d_min may not get closer still.
  auto bound = [&](std::size_t i, std::size_t j) {
    return std::min(req.d_min, (st.from[i].offset - st.from[j].offset).norm()) - 1e-6;
  };
  auto record = [&](std::size_t i, std::size_t j, double d, double t) {
    if (d < out.min_separation) {
      out.min_separation = d;
      out.worst_pair = {static_cast<int>(i), static_cast<int>(j), -1, d, t};
    }
    if (d < bound(i, j)) {
      out.offenders.insert(i);
      out.offenders.insert(j);
    }
  };
  const bool rest = std::all_of(st.from.begin(), st.from.end(), at_rest);
  if (rest) {
    // Every drone follows the same time law along a straight line, so each pair's relative
    // vector moves along a straight line too: the closest approach is exact.
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) {
        const Vec3 d0 = st.from[i].offset - st.from[j].offset;
        const Vec3 d1 = st.to[i].offset - st.to[j].offset;
        double h = 0.0;
        const double d = closest_approach(d0, d1, &h);
        // The time reported is where h would be under a linear time law: for reports only.
        record(i, j, d, st.t_begin + h * (st.t_end - st.t_begin));
      }
    }
    return;
  }
  const double T = st.t_end - st.t_begin;
  const auto steps =
      std::max<std::size_t>(8, static_cast<std::size_t>(std::ceil(T / lim.check_step)));
  std::vector<Vec3> pos(n);
  for (std::size_t k = 0; k <= steps; ++k) {
    const double t = st.t_begin + T * static_cast<double>(k) / static_cast<double>(steps);
    for (std::size_t i = 0; i < n; ++i) pos[i] = stage_sample(st, i, t).offset;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) record(i, j, (pos[i] - pos[j]).norm(), t);
    }
  }
}

// Distance from q to the segment [a, b].
double distance_to_segment(const Vec3& q, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double h = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (q - a - h * ab).norm();
}

// How far p is from the wall, the ceiling, the floor or the obstacle itself of a shaped
// keep-out (its margin not counted): below 0, through it.
double surface_clearance(const KeepOut& ko, const Vec3& p) {
  if (ko.solid) return obstacle_distance(*ko.solid, p);
  ArenaSpec bare = *ko.room;
  bare.margin = 0.0;
  return arena_clearance(bare, p).clearance;
}

// Where drone i is at the start of the request, in the world.
Vec3 start_point(const TransitionRequest& req, std::size_t i) {
  return req.vc_at(req.t_start).pose() * req.from[i].offset;
}

void check_keep_outs(const TransitionStage& st, bool last, const TransitionRequest& req,
                     const TransitionLimits& lim, Safety& out) {
  if (req.keep_outs.empty()) return;
  double until = st.t_end;
  if (last) {
    for (const auto& k : req.keep_outs)
      until = std::max(until, std::isfinite(k.until) ? k.until : st.t_end);
  }
  // A drone that starts inside a keep-out (a drift that reached it before the plan could
  // begin) may not go deeper: the plan is how it gets out. Elsewhere the bound is 0.
  std::vector<double> bound(req.keep_outs.size() * st.from.size(), 0.0);
  for (std::size_t k = 0; k < req.keep_outs.size(); ++k) {
    for (std::size_t i = 0; i < st.from.size(); ++i) {
      const double c0 = req.keep_outs[k].clearance(start_point(req, i), req.t_start);
      bound[k * st.from.size() + i] = std::min(0.0, c0) - 1e-6;
    }
  }
  // From rest, a slot moves on the straight segment from its start to its target, so the
  // distance from a fixed keep-out to that segment (in the VC frame) bounds it from below:
  // only slots the bound cannot clear are sampled.
  const bool rest = std::all_of(st.from.begin(), st.from.end(), at_rest);
  for (double t = st.t_begin; t <= until + kTol; t += lim.check_step) {
    const VcState vc = req.vc_at(t);
    const Pose pose = vc.pose();
    const Pose to_vc = pose.inverse();
    for (std::size_t k = 0; k < req.keep_outs.size(); ++k) {
      const auto& ko = req.keep_outs[k];
      if (t > ko.until) continue;
      // A fixed sphere is checked in the VC frame; an obstacle in the world.
      const bool fixed = !ko.drifts() && !ko.shaped();
      const Vec3 centre_vc = to_vc * ko.center;
      for (std::size_t i = 0; i < st.from.size(); ++i) {
        if (rest && fixed) {
          const double lower =
              distance_to_segment(centre_vc, st.from[i].offset, st.to[i].offset) - ko.radius;
          if (lower > 0.0 && lower >= out.min_clearance) continue;
        }
        const Vec3 offset = stage_sample(st, i, std::min(t, st.t_end)).offset;
        const double clearance =
            fixed ? (offset - centre_vc).norm() - ko.radius : ko.clearance(pose * offset, t);
        if (ko.shaped() && clearance < 0.0) {
          out.min_surface = std::min(out.min_surface, surface_clearance(ko, pose * offset));
        }
        if (clearance < out.min_clearance) {
          out.min_clearance = clearance;
          out.worst_keep_out = {static_cast<int>(i), -1, static_cast<int>(k), clearance, t};
        }
        // The radius grows after the plan's start, the plan is held to it as it was then:
        // its growth (what the lost drone's last estimate does not say) sizes the staging and
        // ranks best-effort plans, but enforced it would stage nearly every reshape near a
        // lost drone for an uncertainty the simulated drones never show (docs/formation.md).
        const double b = bound[k * st.from.size() + i];
        const double grown = std::min(t, std::max(req.t_start, ko.down_at())) - req.t_start;
        const double allowed = b - ko.growth * std::max(0.0, grown);
        if (clearance < allowed) out.offenders.insert(i);
      }
    }
  }
}

// The ground (req.ground): no drone below it at any check, in the world frame, unless it
// started below it, and then no lower. Counted as a surface: a best-effort plan may not
// pass it either.
void check_ground(const TransitionStage& st, const TransitionRequest& req,
                  const TransitionLimits& lim, Safety& out) {
  if (!std::isfinite(req.ground) || !req.vc_at) return;
  const std::size_t n = st.from.size();
  // How low each may go: the ground, or where it started when that was lower.
  std::vector<double> bound(n);
  for (std::size_t i = 0; i < n; ++i) {
    bound[i] = std::min(0.0, start_point(req, i).z() - req.ground) - 1e-6;
  }
  const double T = st.t_end - st.t_begin;
  const auto steps =
      std::max<std::size_t>(8, static_cast<std::size_t>(std::ceil(T / lim.check_step)));
  for (std::size_t k = 0; k <= steps; ++k) {
    const double t = st.t_begin + T * static_cast<double>(k) / static_cast<double>(steps);
    const Pose pose = req.vc_at(t).pose();
    for (std::size_t i = 0; i < n; ++i) {
      const double above = (pose * stage_sample(st, i, t).offset).z() - req.ground;
      if (above >= bound[i]) continue;
      out.min_surface = std::min(out.min_surface, above);
      if (above < out.worst_ground.distance)
        out.worst_ground = {static_cast<int>(i), -1, -1, above, t};
      out.offenders.insert(i);
    }
  }
}

// Stages [first, end) on top of `s`, what stages [0, first) gave (none of them the last):
// the checks only accumulate (minima, offenders), so a plan that varies only its tail
// need not check its head again. `ends_plan`: the last of `stages` is the plan's last (its
// keep-outs are checked on, the drones held at its end, until they expire); false for a
// head whose tail is still to come.
Safety check_from(const std::vector<TransitionStage>& stages, std::size_t first, Safety s,
                  const TransitionRequest& req, const TransitionLimits& lim,
                  bool ends_plan = true) {
  for (std::size_t k = first; k < stages.size(); ++k) {
    check_pairs(stages[k], req, lim, s);
    check_keep_outs(stages[k], ends_plan && k + 1 == stages.size(), req, lim, s);
    check_ground(stages[k], req, lim, s);
  }
  return s;
}

Safety check(const std::vector<TransitionStage>& stages, const TransitionRequest& req,
             const TransitionLimits& lim) {
  return check_from(stages, 0, Safety{}, req, lim);
}

std::vector<Slot> rest_slots(const std::vector<SlotState>& s) {
  std::vector<Slot> out(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) out[i] = {s[i].offset, s[i].yaw};
  return out;
}

std::vector<SlotState> at_rest_states(const std::vector<Slot>& s) {
  std::vector<SlotState> out(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) out[i] = SlotState::at_rest(s[i]);
  return out;
}

// Appends a stage from where the last one ended (or the request's start) to `to`.
void push_stage(std::vector<TransitionStage>& stages, const TransitionRequest& req,
                const std::vector<Slot>& to, const TransitionLimits& lim, double scale = 1.0) {
  TransitionStage st;
  st.t_begin = stages.empty() ? req.t_start : stages.back().t_end;
  st.from = stages.empty() ? req.from : at_rest_states(stages.back().to);
  st.to = to;
  st.t_end = st.t_begin + stage_duration(st.from, st.to, lim) * scale;
  stages.push_back(std::move(st));
}

// Appends a stage that holds the drones at `at` (where the last stage left them) for `wait`
// seconds; nothing for no wait.
void push_hold(std::vector<TransitionStage>& stages, const std::vector<Slot>& at, double wait) {
  if (wait <= 0.0) return;
  TransitionStage hold;
  hold.t_begin = stages.back().t_end;
  hold.t_end = hold.t_begin + wait;
  hold.from = at_rest_states(at);
  hold.to = at;
  stages.push_back(std::move(hold));
}

// Levels by greedy colouring, for the drones in `lifted`: two drones share a level only if
// their straight crossings keep d_min; most conflicts need two levels, one on each side of
// the plane (levels 1, -1, 2, ...). With `floor_below`, no level sinks a drone below
// req.floor.
std::vector<int> assign_levels(const std::set<std::size_t>& lifted, const TransitionRequest& req,
                               const std::vector<Slot>& targets, double dz, bool floor_below) {
  std::vector<int> level_of(req.from.size(), 0);
  for (std::size_t i : lifted) {
    for (int k = 1;; ++k) {
      const int candidate = (k % 2 == 1) ? (k + 1) / 2 : -(k / 2);
      const double sink = dz * candidate;
      if (floor_below && candidate < 0 &&
          (req.from[i].offset.z() + sink < req.floor - kTol ||
           targets[i].offset.z() + sink < req.floor - kTol)) {
        continue;  // below the floor: only the levels above it
      }
      bool clash = false;
      for (std::size_t j : lifted) {
        if (j == i || level_of[j] != candidate) continue;
        const Vec3 d0 = req.from[i].offset - req.from[j].offset;
        const Vec3 d1 = targets[i].offset - targets[j].offset;
        clash = closest_approach(d0, d1) < req.d_min;
        if (clash) break;
      }
      if (!clash) {
        level_of[i] = candidate;
        break;
      }
    }
  }
  return level_of;
}

double total(const std::vector<TransitionStage>& s) {
  return s.back().t_end - s.front().t_begin;
}

}  // namespace

namespace {

// A drift's reach in the VC frame at the request's start: a tube along the VC's motion
// through its forward end (a lost drone that keeps its speed stays with the formation; one
// that slows falls back through it), and below it once it falls.
struct DriftTube {
  Vec3 axis, side, front;  // VC frame: along the motion, to its left, the drift's forward end
  double reach = 0.0;      // its largest radius and 0.1 m
  // Where p (VC frame) is: along the axis from the front, aside, above.
  Vec3 where(const Vec3& p) const {
    const Vec3 rel = p - front;
    return {rel.dot(axis), rel.dot(side), rel.z()};
  }
  // Behind or below the front, within its reach aside and not above it.
  bool in_way(const Vec3& p) const {
    const Vec3 w = where(p);
    return w.x() < reach && std::abs(w.y()) < reach && w.z() < reach;
  }
};

std::vector<DriftTube> drift_tubes(const TransitionRequest& req) {
  std::vector<DriftTube> tubes;
  if (!req.vc_at) return tubes;
  const VcState vc = req.vc_at(req.t_start);
  const Pose to_vc = vc.pose().inverse();
  const Quat to_vc_rot = vc.pose().rotation.conjugate();
  for (const auto& k : req.keep_outs) {
    // A drift that never lands (no motors-off time) has no reach to step out of.
    const double reach = k.max_radius() + 0.1;
    if (!k.drifts() || !std::isfinite(reach)) continue;
    Vec3 axis = to_vc_rot * vc.velocity;
    axis.z() = 0.0;
    if (axis.norm() < 0.05) {
      axis = to_vc_rot * k.velocity;
      axis.z() = 0.0;
    }
    DriftTube t;
    t.axis = axis.norm() < 0.05 ? Vec3(1, 0, 0) : Vec3(axis.normalized());
    t.side = Vec3::UnitZ().cross(t.axis);
    t.front = to_vc * k.ends_at(req.t_start).second;
    t.reach = reach;
    tubes.push_back(t);
  }
  return tubes;
}

}  // namespace

// Where each drone waits, out of the way of the drifts (make_way), in the VC frame at the
// request's start: none when nothing drifts or a drone would have to go far. A drone in a
// drift's way (DriftTube::in_way) moves sideways to just outside its reach, on its own side
// (on the side away from the formation's middle when right behind it); others it then
// crowds move on out.
std::optional<std::vector<Slot>> make_way_slots(const TransitionRequest& req) {
  const auto tubes = drift_tubes(req);
  if (tubes.empty()) return std::nullopt;
  const Pose pose = req.vc_at(req.t_start).pose();
  const std::size_t n = req.from.size();
  std::vector<Slot> away = rest_slots(req.from);
  bool any = false;
  for (const DriftTube& tube : tubes) {
    const double reach = tube.reach;
    const Vec3& side = tube.side;
    double mean_l = 0.0;
    for (std::size_t i = 0; i < n; ++i) mean_l += tube.where(away[i].offset).y() / n;
    for (std::size_t i = 0; i < n; ++i) {
      if (!tube.in_way(away[i].offset)) continue;
      const double l = tube.where(away[i].offset).y();
      double sign = l > 0.05 ? 1.0 : l < -0.05 ? -1.0 : (l >= mean_l ? 1.0 : -1.0);
      if (std::abs(l) <= 0.05) {
        // Right behind or below it: not towards a wall or an obstacle, if the other side
        // is free of them.
        const auto blocked = [&](double sg) {
          const Vec3 p = pose * (away[i].offset + (sg * reach - l) * side);
          return std::any_of(req.keep_outs.begin(), req.keep_outs.end(), [&](const KeepOut& o) {
            return o.shaped() && o.clearance(p, req.t_start) < 0.0;
          });
        };
        if (blocked(sign) && !blocked(-sign)) sign = -sign;
      }
      away[i].offset += (sign * reach - l) * side;
      any = true;
    }
    // Crowded neighbours move on outwards, the outer of each pair.
    const double spacing = req.d_min + 2.0 * kMakeWayPairMargin;
    for (int pass = 0; pass < 4 * static_cast<int>(n); ++pass) {
      bool moved = false;
      for (std::size_t i = 0; i < n; ++i) {
        for (std::size_t j = 0; j < n; ++j) {
          if (i == j) continue;
          const Vec3 d = away[j].offset - away[i].offset;
          const double dl = d.dot(side);
          if (d.norm() >= spacing - 1e-9 || dl < 0.0 || (dl == 0.0 && j < i)) continue;
          // j is the outer one on i's side of the tube: further out along its own side.
          const double li = tube.where(away[i].offset).y();
          const double out = li >= 0.0 ? 1.0 : -1.0;
          const Vec3 rest = d - dl * side;
          const double need = std::sqrt(std::max(0.0, spacing * spacing - rest.squaredNorm()));
          const std::size_t m = out > 0.0 ? j : i;
          away[m].offset += out * (need - std::abs(dl) + 1e-3) * side;
          moved = true;
        }
      }
      if (!moved) break;
    }
  }
  if (!any) return std::nullopt;
  for (std::size_t i = 0; i < n; ++i) {
    if ((away[i].offset - req.from[i].offset).norm() > 3.0) return std::nullopt;
  }
  return away;
}

std::optional<std::vector<Slot>> rise_slots(const TransitionRequest& req) {
  const auto tubes = drift_tubes(req);
  if (tubes.empty()) return std::nullopt;
  std::vector<Slot> up = rest_slots(req.from);
  bool any = false;
  for (const DriftTube& tube : tubes) {
    for (std::size_t i = 0; i < up.size(); ++i) {
      if (!tube.in_way(up[i].offset)) continue;
      const double h = tube.where(up[i].offset).z();
      // Below it: it may fall on that drone, which climbing towards it cannot avoid.
      if (h < -0.5 * req.d_min) return std::nullopt;
      up[i].offset.z() += tube.reach - h;
      any = true;
    }
  }
  if (!any) return std::nullopt;
  return up;
}

bool KeepOut::drifts() const {
  return !path.empty() || velocity.head<2>().squaredNorm() > 0.0 || growth > 0.0 ||
         std::isfinite(fall_at);
}

namespace {

// Where a path keep-out is at t (clamped to its samples), and its velocity there.
std::pair<Vec3, Vec3> path_at(const std::vector<std::pair<double, Vec3>>& path, double t) {
  if (path.size() == 1 || t <= path.front().first) return {path.front().second, Vec3::Zero()};
  const auto it = std::lower_bound(path.begin(), path.end(), t,
                                   [](const auto& s, double tt) { return s.first < tt; });
  const auto& b = it == path.end() ? path.back() : *it;
  const auto& a = it == path.end() ? path[path.size() - 2] : *(it - 1);
  const double span = b.first - a.first;
  const Vec3 v = span > 0.0 ? Vec3((b.second - a.second) / span) : Vec3::Zero();
  const double u = span > 0.0 ? std::clamp((t - a.first) / span, 0.0, 1.0) : 1.0;
  return {a.second + u * (b.second - a.second), v};
}

}  // namespace

double KeepOut::down_at() const {
  if (!std::isfinite(fall_at)) return drifts() ? kInf : t0;
  const double z = path.empty() ? center.z() : path_at(path, fall_at).first.z();
  const double h = std::max(0.0, z - floor_z);
  return fall_at + std::sqrt(2.0 * h / kGravity);
}

double KeepOut::radius_at(double t) const {
  const double dt = std::clamp(t, t0, std::max(t0, down_at())) - t0;
  return radius + growth * (std::isfinite(dt) ? dt : 0.0);
}

std::pair<Vec3, Vec3> KeepOut::ends_at(double t) const {
  if (!drifts()) return {center, center};
  if (!path.empty()) {
    if (!(t > fall_at)) {
      const Vec3 p = path_at(path, t).first;
      return {p, p};
    }
    // Motors off: it keeps its horizontal velocity while it falls, until it is down.
    const auto [p, v] = path_at(path, fall_at);
    const double f = std::min(t, down_at()) - fall_at;
    Vec3 q = p;
    q.head<2>() += v.head<2>() * f;
    q.z() = std::max(floor_z, p.z() - 0.5 * kGravity * f * f);
    return {q, q};
  }
  const double dt = std::clamp(t, t0, std::max(t0, down_at())) - t0;
  Vec3 fast = center;
  fast.head<2>() += velocity.head<2>() * dt;
  Vec3 slowest = center;
  if (slow) slowest.head<2>() += velocity.head<2>() * dt * std::clamp(slow(dt), 0.0, 1.0);
  double z = center.z();
  if (t > fall_at) {
    const double f = t - fall_at;
    z = std::max(floor_z, center.z() - 0.5 * kGravity * f * f);
  }
  fast.z() = slowest.z() = z;
  return {slowest, fast};
}

KeepOut KeepOut::around(const Obstacle& o, double margin) {
  KeepOut k;
  k.solid = o;
  k.center = 0.5 * (o.min + o.max);
  k.radius = margin;
  return k;
}

KeepOut KeepOut::outside(const ArenaSpec& arena) {
  KeepOut k;
  k.room = arena;
  k.room->obstacles.clear();
  k.center = 0.5 * (arena.min + arena.max);
  k.radius = 0.0;  // the margin is the arena's own
  return k;
}

double KeepOut::clearance(const Vec3& p, double t) const {
  if (solid) return obstacle_distance(*solid, p) - radius;
  if (room) return arena_clearance(*room, p).clearance;
  const auto [a, b] = ends_at(t);
  return distance_to_segment(p, a, b) - radius_at(t);
}

double KeepOut::max_radius() const {
  const double end = down_at();
  return std::isfinite(end) ? radius_at(end) : radius + (growth > 0.0 ? kInf : 0.0);
}

SlotState Transition::sample(std::size_t drone, double t) const {
  if (stages_.empty()) return SlotState::at_rest(targets_[drone]);
  if (t <= stages_.front().t_begin) return stages_.front().from[drone];
  for (const auto& st : stages_) {
    if (t < st.t_end) return stage_sample(st, drone, t);
  }
  return SlotState::at_rest(targets_[drone]);
}

void Transition::sample_all(double t, std::span<SlotState> out) const {
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = sample(i, t);
}

Transition chain(Transition first, const Transition& second) {
  if (first.stages_.empty()) return second;
  for (const auto& st : second.stages_) first.stages_.push_back(st);
  if (!second.stages_.empty()) first.targets_ = second.targets_;
  // Drone i of `second` is drone i of `first`: its slot is the one `second` gave it.
  if (!second.assignment_.empty()) first.assignment_ = second.assignment_;
  first.strategy_ = std::max(first.strategy_, second.strategy_);
  first.min_separation_ = std::min(first.min_separation_, second.min_separation_);
  first.min_clearance_ = std::min(first.min_clearance_, second.min_clearance_);
  return first;
}

bool refused_by_arena(std::string_view plan_error) {
  return plan_error.find(kWallsMark) != std::string_view::npos ||
         plan_error.find(kObstacleMark) != std::string_view::npos;
}

Result<Transition> plan_transition(const TransitionRequest& req, const TransitionLimits& lim) {
  const std::size_t n = req.from.size();
  if (req.to.size() < n) {
    return unexpected(format("%zu drones but only %zu slots", n, req.to.size()));
  }
  if (!req.keep_outs.empty() && !req.vc_at) {
    return unexpected(std::string("keep-outs need the VC's motion"));
  }
  Transition plan;
  plan.t_start_ = req.t_start;
  if (n == 0) return plan;

  std::vector<Vec3> from_pts(n), to_pts(req.to.size());
  for (std::size_t i = 0; i < n; ++i) from_pts[i] = req.from[i].offset;
  for (std::size_t j = 0; j < req.to.size(); ++j) to_pts[j] = req.to[j].offset;
  if (req.keep_assignment) {
    if (req.to.size() != n) {
      return unexpected(
          format("%zu drones but %zu targets for a kept assignment", n, req.to.size()));
    }
    plan.assignment_.resize(n);
    for (std::size_t i = 0; i < n; ++i) plan.assignment_[i] = static_cast<int>(i);
  } else {
    plan.assignment_ = assign_min_cost(squared_distance_costs(from_pts, to_pts));
  }
  plan.targets_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    plan.targets_[i] = req.to[static_cast<std::size_t>(plan.assignment_[i])];
  }

  auto accept = [&](std::vector<TransitionStage> stages, TransitionStrategy strategy,
                    const Safety& s) -> Result<Transition> {
    if (total(stages) > lim.max_duration + kTol) {
      return unexpected(format("the transition would take %.1f s, more than max_duration %.1f s",
                               total(stages), lim.max_duration));
    }
    plan.stages_ = std::move(stages);
    plan.strategy_ = strategy;
    plan.min_separation_ = s.min_separation;
    plan.min_clearance_ = s.min_clearance;
    return plan;
  };

  // Best effort: of the plans that keep every pair clear but not every keep-out, the one
  // that stays farthest out of them (the least deep), for a request that prefers any way
  // out of a drift to none.
  std::optional<std::pair<std::vector<TransitionStage>, TransitionStrategy>> best;
  Safety best_safety;
  auto consider = [&](const std::vector<TransitionStage>& stages, TransitionStrategy strategy,
                      const Safety& sf) {
    // The margin of a wall or an obstacle may be used to get away from a drift, never more.
    if (!req.best_effort || sf.worst_pair.distance < req.d_min - 1e-6) return;
    if (sf.min_surface < 0.0) return;
    if (total(stages) > lim.max_duration + kTol) return;
    if (!best || sf.min_clearance > best_safety.min_clearance) {
      best.emplace(stages, strategy);
      best_safety = sf;
    }
  };

  // 1. Direct: one blend, as short as the limits allow.
  std::vector<TransitionStage> direct;
  push_stage(direct, req, plan.targets_, lim);
  Safety s = check(direct, req, lim);
  consider(direct, TransitionStrategy::direct, s);
  if (s.ok()) return accept(std::move(direct), TransitionStrategy::direct, s);
  if (req.direct_only) return unexpected(std::string("the direct blend is not clear"));
  const Safety first = s;

  // Waiting (a longer blend, a hold) helps against keep-outs the VC flies away from, or that
  // expire.
  const bool waiting_helps =
      !req.keep_outs.empty() &&
      (!req.vc_at_rest || std::any_of(req.keep_outs.begin(), req.keep_outs.end(),
                                      [](const KeepOut& k) { return std::isfinite(k.until); }));

  // 2. Lengthened: slower blends let a moving VC carry the slots past a keep-out.
  if (waiting_helps) {
    for (double scale : {1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 6.0}) {
      std::vector<TransitionStage> longer;
      push_stage(longer, req, plan.targets_, lim, scale);
      if (total(longer) > lim.max_duration) break;
      s = check(longer, req, lim);
      consider(longer, TransitionStrategy::lengthened, s);
      if (s.ok()) return accept(std::move(longer), TransitionStrategy::lengthened, s);
    }
  }

  // 3. Staged: the drones in conflict climb or sink to layers of their own (or step aside to
  // lanes of their own), cross, and come back, the return waiting until the keep-outs are
  // clear.
  const double dz = [&] {
    double r = req.d_min;
    for (const auto& k : req.keep_outs) r = std::max(r, k.max_radius());
    return r + 0.05;
  }();
  // Vertically, and around a lost drone's drift also sideways (along the VC frame's y, to
  // either side): a drone that can fall through the layers below it is avoided only aside.
  struct StageAxis {
    Vec3 direction;
    TransitionStrategy strategy;
    bool vertical;
  };
  std::vector<StageAxis> axes = {{Vec3(0, 0, 1), TransitionStrategy::vertical_staged, true}};
  // Only where a drifting drone flies above or below one of them (a layered formation:
  // climbing or sinking crosses its height, and it can fall on the drones below): planning
  // time is what a drift leaves least of, and in a flat formation climbing does as well.
  const bool layered_drift = [&] {
    if (!req.vc_at) return false;
    const Pose pose = req.vc_at(req.t_start).pose();
    for (const auto& k : req.keep_outs) {
      if (!k.drifts()) continue;
      for (const auto& f : req.from) {
        if (std::abs((pose * f.offset).z() - k.center.z()) > 0.5 * req.d_min) return true;
      }
    }
    return false;
  }();
  if (layered_drift) {
    axes.push_back({Vec3(0, 1, 0), TransitionStrategy::lateral_staged, false});
    axes.push_back({Vec3(0, -1, 0), TransitionStrategy::lateral_staged, false});
  }
  // Over a VC at rest, waiting past the last keep-out's end changes nothing (one that never
  // ends is fixed there: waiting cannot change it either); nor, over a moving VC, when every
  // keep-out ends (no wall or obstacle to pass).
  double last_until = -kInf;
  bool fixed_keep_outs = false;
  for (const auto& k : req.keep_outs) {
    if (std::isfinite(k.until)) {
      last_until = std::max(last_until, k.until);
    } else {
      fixed_keep_outs = true;
    }
  }
  for (const StageAxis& ax : axes) {
    for (int widen = 0; widen < 2; ++widen) {
      std::set<std::size_t> lifted = first.offenders;
      if (widen == 1) {
        for (std::size_t i = 0; i < n; ++i) {
          if ((plan.targets_[i].offset - req.from[i].offset).norm() > 1e-6) lifted.insert(i);
        }
      }
      const std::vector<int> level_of =
          assign_levels(lifted, req, plan.targets_, dz, /*floor_below=*/ax.vertical);
      std::vector<Vec3> level(n, Vec3::Zero());
      for (std::size_t i = 0; i < n; ++i) level[i] = ax.direction * (dz * level_of[i]);
      std::vector<Slot> up = rest_slots(req.from), across = plan.targets_;
      for (std::size_t i = 0; i < n; ++i) {
        up[i].offset += level[i];
        across[i].offset += level[i];
      }
      std::vector<TransitionStage> staged;
      push_stage(staged, req, up, lim);
      push_stage(staged, req, across, lim);
      const std::size_t before_down = staged.size();
      // The climb and the crossing are the same whatever the wait: checked once.
      const Safety head = check_from(staged, 0, Safety{}, req, lim, /*ends_plan=*/false);
      // Aside, coarser waits: it runs only when no plan is clear, while the drift moves on
      // (a late plan is the danger).
      const double wait_step = ax.vertical ? 0.1 : 0.2;
      for (double wait = 0.0; wait <= lim.max_duration; wait += wait_step) {
        staged.resize(before_down);
        push_hold(staged, across, wait);
        push_stage(staged, req, plan.targets_, lim);
        if (total(staged) > lim.max_duration) break;
        s = check_from(staged, before_down, head, req, lim);
        consider(staged, ax.strategy, s);
        if (s.ok()) return accept(std::move(staged), ax.strategy, s);
        if (!waiting_helps) break;
        if (staged.back().t_begin > last_until && (req.vc_at_rest || !fixed_keep_outs)) break;
      }
    }
  }

  // 4. Making way: around a lost drone's drift, every drone in its way steps aside, away
  // from it, holds there until the drift lies on the floor, then goes to its slot. The plans
  // above cross the drift's line when the new slots are on its other side (a layer's
  // drone behind it, given a slot across): in the VC frame a lost drone that slows down
  // sweeps backwards through the whole formation, then falls through the layers below it.
  // Its pairs keep a margin over d_min: every drone moves, twice, and the drones track
  // their references only to a few millimetres.
  if (const auto away = make_way_slots(req)) {
    TransitionRequest spaced = req;
    spaced.d_min += kMakeWayPairMargin;
    std::vector<TransitionStage> staged;
    push_stage(staged, req, *away, lim);
    const std::size_t before_back = staged.size();
    const Safety head = check_from(staged, 0, Safety{}, spaced, lim, /*ends_plan=*/false);
    for (double wait = 0.0; wait <= lim.max_duration; wait += 0.2) {
      staged.resize(before_back);
      push_hold(staged, *away, wait);
      push_stage(staged, req, plan.targets_, lim);
      if (total(staged) > lim.max_duration) break;
      s = check_from(staged, before_back, head, spaced, lim);
      consider(staged, TransitionStrategy::make_way, s);
      if (s.ok()) return accept(std::move(staged), TransitionStrategy::make_way, s);
      if (staged.back().t_begin > last_until && !fixed_keep_outs) break;
    }
  }

  // 5. Sequential: one drone at a time, the others holding still.
  {
    std::vector<TransitionStage> seq;
    std::vector<Slot> current = rest_slots(req.from);
    push_stage(seq, req, current, lim);  // come to rest first if moving
    for (std::size_t i = 0; i < n; ++i) {
      if ((plan.targets_[i].offset - current[i].offset).norm() < 1e-9) continue;
      current[i] = plan.targets_[i];
      push_stage(seq, req, current, lim);
    }
    s = check(seq, req, lim);
    consider(seq, TransitionStrategy::sequential, s);
    if (s.ok() && total(seq) <= lim.max_duration) {
      return accept(std::move(seq), TransitionStrategy::sequential, s);
    }
  }

  if (best) {
    auto r = accept(std::move(best->first), best->second, best_safety);
    if (r) r->clear_ = false;
    return r;
  }

  std::string why;
  if (first.worst_pair.distance < req.d_min) {
    why = format("drones %d and %d would come %.3f m apart (d_min %.3f m)", first.worst_pair.i,
                 first.worst_pair.j, first.worst_pair.distance, req.d_min);
  }
  if (first.worst_keep_out.distance < 0.0) {
    if (!why.empty()) why += "; ";
    const KeepOut& ko = req.keep_outs[static_cast<std::size_t>(first.worst_keep_out.keep_out)];
    // An obstacle or the walls by name: the operator knows them, not their index.
    const std::string what = ko.solid  ? std::string(kObstacleMark) + ko.solid->name
                             : ko.room ? std::string(kWallsMark)
                                       : std::string();
    why += format("drone %d would enter keep-out %d (%.3f m inside%s)", first.worst_keep_out.i,
                  first.worst_keep_out.keep_out, -first.worst_keep_out.distance, what.c_str());
  }
  if (first.worst_ground.distance < 0.0) {
    if (!why.empty()) why += "; ";
    why += format(
        "drone %d would go %.3f m below the lowest it may fly (the ground and a "
        "clearance, z = %.3f m)",
        first.worst_ground.i, -first.worst_ground.distance, req.ground);
  }
  return unexpected("no safe transition found: " + why);
}

}  // namespace flockd::formation
