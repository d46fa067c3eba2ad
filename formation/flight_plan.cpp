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

void vertical(double t, double duration, double z0, double z1, double& z, double& vz, double& az) {
  const double u = std::clamp(t / duration, 0.0, 1.0);
  Hermite5(u).eval(z0, 0.0, 0.0, z1, 0.0, 0.0, duration, z, vz, az);
}

std::string format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

}  // namespace

Result<FlightPlan> FlightPlan::build(const FlightPlanSpec& spec) {
  const std::size_t n = spec.initial_positions.size();
  if (n == 0) return unexpected(std::string("no drones"));
  if (!(spec.takeoff_speed > 0.0) || !(spec.land_speed > 0.0)) {
    return unexpected(std::string("take-off and landing speeds must be > 0"));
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
  plan.landing_from_.resize(n);
  const VcState end = plan.trajectory_.sample(plan.trajectory_.duration());
  double land_time = 0.5;
  for (std::size_t i = 0; i < n; ++i) {
    plan.landing_from_[i] = reference_for(end, SlotState::at_rest(plan.slots_[i]));
    const double drop = plan.landing_from_[i].position.z() - spec.initial_positions[i].z();
    land_time = std::max(land_time, vertical_duration(drop, spec.land_speed));
  }
  plan.t_end_ = plan.t_land_ + land_time;
  return plan;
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
                 r.velocity.z(), r.acceleration.z());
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
    case FlightPhase::done:
      for (std::size_t i = 0; i < n; ++i) {
        Reference& r = out[i];
        r = landing_from_[i];
        r.velocity.setZero();
        r.acceleration.setZero();
        r.yaw_rate = 0.0;
        vertical(t - t_land_, t_end_ - t_land_, landing_from_[i].position.z(), initial_[i].z(),
                 r.position.z(), r.velocity.z(), r.acceleration.z());
      }
      return;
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

}  // namespace flockd::formation
